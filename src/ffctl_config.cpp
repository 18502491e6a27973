#include "pihyst/runtime/ffctl_config.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <sstream>

#include <toml++/toml.h>

#include "pihyst_embedded_configs.hpp"
#include "pihyst/number_text.hpp"
#include "toml_text.hpp"

namespace pihyst::runtime {
namespace {

struct Ctx {
  std::string source;
  std::string base_dir;
  bool embedded = false;
};

std::string where(const Ctx& c, const toml::node& n) { return io::toml_text::where(c.source, n); }

std::string show(const toml::node& n) { return io::toml_text::show(n, "an array", "a table"); }

const char* type_name(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::string: return "a string";
    case toml::node_type::boolean: return "a boolean";
    case toml::node_type::array: return "an array";
    case toml::node_type::table: return "a table";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a number";
    default: return "a date/time";
  }
}

[[noreturn]] void fail(const Ctx& c, const toml::node& n, const std::string& field, const std::string& why) {
  throw io::InputError(where(c, n) + ": " + field + " = " + show(n) + ": " + why);
}

void refuse_unknown(const Ctx& c, const toml::table& t, const std::string& prefix,
                    std::initializer_list<std::string_view> allowed) {
  io::toml_text::refuse_unknown_keys(t, c.source, prefix, allowed);
}

const toml::table* table(const Ctx& c, const toml::table& root, const char* key, const std::string& field) {
  const toml::node* n = root.get(key);
  if (!n) return nullptr;
  if (!n->is_table()) fail(c, *n, field, "expected a table [" + field + "]");
  return n->as_table();
}

bool get_number(const Ctx& c, const toml::table& t, const std::string& sec, const char* key, double& out) {
  const toml::node* n = t.get(key);
  if (!n) return false;
  const std::string field = sec + "." + key;
  if (auto v = n->value_exact<double>()) out = *v;
  else if (auto i = n->value_exact<int64_t>()) out = static_cast<double>(*i);
  else fail(c, *n, field, std::string("expected a number, got ") + type_name(*n));
  if (!std::isfinite(out)) fail(c, *n, field, "must be a finite number");
  return true;
}

template <class I>
bool get_int(const Ctx& c, const toml::table& t, const std::string& sec, const char* key, I& out, long long lo,
             long long hi) {
  const toml::node* n = t.get(key);
  if (!n) return false;
  const std::string field = sec + "." + key;
  auto i = n->value_exact<int64_t>();
  if (!i) fail(c, *n, field, std::string("expected an integer, got ") + type_name(*n));
  if (*i < lo || *i > hi) fail(c, *n, field, "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  out = static_cast<I>(*i);
  return true;
}

bool get_bool(const Ctx& c, const toml::table& t, const std::string& sec, const char* key, bool& out) {
  const toml::node* n = t.get(key);
  if (!n) return false;
  auto b = n->value_exact<bool>();
  if (!b) fail(c, *n, sec + "." + key, std::string("expected true or false, got ") + type_name(*n));
  out = *b;
  return true;
}

bool get_string(const Ctx& c, const toml::table& t, const std::string& sec, const char* key, std::string& out) {
  const toml::node* n = t.get(key);
  if (!n) return false;
  auto s = n->value_exact<std::string>();
  if (!s) fail(c, *n, sec + "." + key, std::string("expected a string, got ") + type_name(*n));
  out = *s;
  return true;
}

bool get_numbers(const Ctx& c, const toml::table& t, const std::string& sec, const char* key, std::vector<double>& out) {
  const toml::node* n = t.get(key);
  if (!n) return false;
  const std::string field = sec + "." + key;
  const toml::array* a = n->as_array();
  if (!a) fail(c, *n, field, std::string("expected an array of numbers, got ") + type_name(*n));
  out.clear();
  for (std::size_t i = 0; i < a->size(); ++i) {
    const toml::node& e = (*a)[i];
    double v = 0;
    if (auto d = e.value_exact<double>()) v = *d;
    else if (auto k = e.value_exact<int64_t>()) v = static_cast<double>(*k);
    else fail(c, e, field + "[" + std::to_string(i) + "]", std::string("expected a number, got ") + type_name(e));
    if (!std::isfinite(v)) fail(c, e, field + "[" + std::to_string(i) + "]", "must be a finite number");
    out.push_back(v);
  }
  return true;
}

// Runs a validator that throws std::invalid_argument / DriverError and re-throws as
// InputError with the file name (and the section's line).
template <class F>
void checked(const Ctx& c, const toml::node* n, F&& f) {
  try {
    f();
  } catch (const io::InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw io::InputError((n ? where(c, *n) : c.source) + ": " + e.what());
  }
}

std::string resolve(const Ctx& c, const std::string& p) {
  namespace fs = std::filesystem;
  if (p.empty() || fs::path(p).is_absolute() || c.base_dir.empty()) return p;
  return (fs::path(c.base_dir) / p).lexically_normal().string();
}

TrajectorySpec parse_trajectory(const Ctx& c, const toml::table& t) {
  TrajectorySpec s;
  std::string kind;
  const toml::node* kn = t.get("kind");
  if (!get_string(c, t, "trajectory", "kind", kind))
    throw io::InputError(where(c, t) + ": missing trajectory.kind (\"triangle\", \"ramps\", \"sines\" or \"csv\")");
  const std::string sec = "trajectory";
  if (kind == "triangle") {
    s.kind = TrajectoryKind::triangle;
    refuse_unknown(c, t, "trajectory.", {"kind", "frequency_hz", "z_min_um", "z_max_um"});
    get_number(c, t, sec, "frequency_hz", s.triangle.frequency_hz);
    get_number(c, t, sec, "z_min_um", s.triangle.z_min_um);
    get_number(c, t, sec, "z_max_um", s.triangle.z_max_um);
  } else if (kind == "ramps") {
    s.kind = TrajectoryKind::ramps;
    refuse_unknown(c, t, "trajectory.",
                   {"kind", "seed", "z_min_um", "z_max_um", "velocity_min_um_s", "velocity_max_um_s", "min_swing_um"});
    get_int(c, t, sec, "seed", s.ramps.seed, 0, (1ll << 62));
    get_number(c, t, sec, "z_min_um", s.ramps.z_min_um);
    get_number(c, t, sec, "z_max_um", s.ramps.z_max_um);
    get_number(c, t, sec, "velocity_min_um_s", s.ramps.velocity_min_um_s);
    get_number(c, t, sec, "velocity_max_um_s", s.ramps.velocity_max_um_s);
    get_number(c, t, sec, "min_swing_um", s.ramps.min_swing_um);
  } else if (kind == "sines") {
    s.kind = TrajectoryKind::sines;
    refuse_unknown(c, t, "trajectory.", {"kind", "offset_um", "amplitudes_um", "frequencies_hz", "phases_rad"});
    get_number(c, t, sec, "offset_um", s.sines.offset_um);
    get_numbers(c, t, sec, "amplitudes_um", s.sines.amplitudes_um);
    get_numbers(c, t, sec, "frequencies_hz", s.sines.frequencies_hz);
    get_numbers(c, t, sec, "phases_rad", s.sines.phases_rad);
  } else if (kind == "csv") {
    s.kind = TrajectoryKind::csv;
    refuse_unknown(c, t, "trajectory.", {"kind", "file", "repeat"});
    if (!get_string(c, t, sec, "file", s.csv.file))
      throw io::InputError(where(c, t) + ": missing trajectory.file (a CSV with columns t,z) for kind = \"csv\"");
    get_bool(c, t, sec, "repeat", s.csv.repeat);
    s.csv.file = resolve(c, s.csv.file);
    load_csv_trajectory(s.csv);
  } else {
    fail(c, *kn, "trajectory.kind", "must be \"triangle\", \"ramps\", \"sines\" or \"csv\"");
  }
  checked(c, &t, [&] { s.validate(); });
  return s;
}

toml::table parse_toml(std::string_view text, const std::string& source) {
  try {
    return toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    const auto line = e.source().begin.line;
    throw io::InputError(source + (line ? ":" + std::to_string(line) : std::string()) + ": TOML syntax: " +
                         std::string(e.description()));
  }
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw io::InputError(path + ": cannot open the configuration file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

const char* embedded_default_text() noexcept { return embedded::sim_toml; }

FfctlConfig parse_ffctl_config(std::string_view text, const std::string& source, const std::string& base_dir,
                               bool embedded_cfg) {
  const Ctx c{source, base_dir, embedded_cfg};
  const toml::table root = parse_toml(text, source);
  refuse_unknown(c, root, "", {"model", "compensator", "backend", "trajectory", "loop", "lcm", "safety"});
  FfctlConfig cfg;
  cfg.source = source;

  // [model]
  const toml::table* model = table(c, root, "model", "model");
  if (!model) throw io::InputError(source + ": missing section [model] (file = \"MODEL.toml\")");
  refuse_unknown(c, *model, "model.", {"file"});
  std::string mfile;
  if (!get_string(c, *model, "model", "file", mfile))
    throw io::InputError(where(c, *model) + ": missing model.file (a model file, see README \"Model file\")");
  if (embedded_cfg && mfile == embedded::sim_model_path) {
    cfg.model_path = std::string("<embedded configs/") + embedded::sim_model_path + ">";
    cfg.model = io::parse_model(embedded::sim_model_toml, cfg.model_path);
  } else {
    cfg.model_path = resolve(c, mfile);
    cfg.model = io::load_model_file(cfg.model_path);
  }

  // [compensator]
  if (const toml::table* t = table(c, root, "compensator", "compensator")) {
    refuse_unknown(c, *t, "compensator.", {"method", "allow_ill_conditioned"});
    std::string m;
    if (get_string(c, *t, "compensator", "method", m)) {
      if (m == "singularity-free" || m == "singularity_free") cfg.method = Method::singularity_free;
      else if (m == "classical") cfg.method = Method::classical;
      else if (m == "preview") cfg.method = Method::preview;
      else fail(c, *t->get("method"), "compensator.method", "must be \"singularity-free\", \"preview\" or \"classical\"");
    }
    get_bool(c, *t, "compensator", "allow_ill_conditioned", cfg.allow_ill_conditioned);
  }

  // [backend], [backend.sim], [backend.sim.fault]
  if (const toml::table* b = table(c, root, "backend", "backend")) {
    refuse_unknown(c, *b, "backend.", {"kind", "sim", "can"});
    if (get_string(c, *b, "backend", "kind", cfg.backend) && cfg.backend != "sim" && cfg.backend != "can")
      fail(c, *b->get("kind"), "backend.kind",
           "must be \"sim\" (the simulated plant, in process) or \"can\" (SocketCAN, docs/can-protocol.md)");
    if (const toml::table* cn = table(c, *b, "can", "backend.can")) {
      refuse_unknown(c, *cn, "backend.can.",
                     {"transport", "fd", "id_base", "timeout_s", "heartbeat_timeout_s", "connect_timeout_s", "dac_min_v",
                      "dac_max_v"});
      const std::string sec = "backend.can";
      CanDriverConfig& k = cfg.can;
      get_string(c, *cn, sec, "transport", k.transport);
      get_bool(c, *cn, sec, "fd", k.fd);
      if (get_int(c, *cn, sec, "id_base", k.id_base, 0, 0x1FFFFFFF) && k.id_base > can::kMaxIdBase)
        fail(c, *cn->get("id_base"), "backend.can.id_base",
             "must be at most 0x7FC (2044): base + 3 must stay an 11-bit standard identifier (<= 0x7FF)");
      get_number(c, *cn, sec, "timeout_s", k.timeout_s);
      get_number(c, *cn, sec, "heartbeat_timeout_s", k.heartbeat_timeout_s);
      get_number(c, *cn, sec, "connect_timeout_s", k.connect_timeout_s);
      get_number(c, *cn, sec, "dac_min_v", k.dac_min_v);
      get_number(c, *cn, sec, "dac_max_v", k.dac_max_v);
      checked(c, cn, [&] { k.validate(); });
    } else if (cfg.backend == "can") {
      throw io::InputError(where(c, *b) + ": backend.kind = \"can\" needs a [backend.can] section (transport = "
                           "\"unix:PATH\" or \"can:IFNAME\")");
    }
    if (const toml::table* s = table(c, *b, "sim", "backend.sim")) {
      refuse_unknown(c, *s, "backend.sim.",
                     {"seed", "dac_bits", "dac_min_v", "dac_max_v", "amplifier_gain", "amplifier_min_v", "amplifier_max_v",
                      "play_thresholds", "weight_alpha", "weight_beta", "dz_thresholds", "dz_weights",
                      "velocity_filter_s", "dynamics", "natural_frequency_hz", "damping_ratio", "sensor_resolution_um",
                      "sensor_noise_um", "adc_bits", "sensor_min_um", "sensor_max_um", "fault"});
      const std::string sec = "backend.sim";
      SimPlantConfig& p = cfg.sim;
      get_int(c, *s, sec, "seed", p.seed, 0, (1ll << 62));
      get_int(c, *s, sec, "dac_bits", p.dac_bits, 2, 24);
      get_int(c, *s, sec, "adc_bits", p.adc_bits, 2, 24);
      get_number(c, *s, sec, "dac_min_v", p.dac_min_v);
      get_number(c, *s, sec, "dac_max_v", p.dac_max_v);
      get_number(c, *s, sec, "amplifier_gain", p.amplifier_gain);
      get_number(c, *s, sec, "amplifier_min_v", p.amplifier_min_v);
      get_number(c, *s, sec, "amplifier_max_v", p.amplifier_max_v);
      const bool r = get_numbers(c, *s, sec, "play_thresholds", p.play_thresholds);
      const bool a = get_numbers(c, *s, sec, "weight_alpha", p.weight_alpha);
      const bool be = get_numbers(c, *s, sec, "weight_beta", p.weight_beta);
      if ((r || a || be) && !(r && a && be))
        throw io::InputError(where(c, *s) +
                             ": backend.sim.play_thresholds, weight_alpha and weight_beta go together (give all three)");
      const bool d = get_numbers(c, *s, sec, "dz_thresholds", p.dz_thresholds);
      const bool w = get_numbers(c, *s, sec, "dz_weights", p.dz_weights);
      if (d != w) throw io::InputError(where(c, *s) + ": backend.sim.dz_thresholds and dz_weights go together");
      get_number(c, *s, sec, "velocity_filter_s", p.velocity_filter_s);
      get_bool(c, *s, sec, "dynamics", p.dynamics);
      get_number(c, *s, sec, "natural_frequency_hz", p.natural_frequency_hz);
      get_number(c, *s, sec, "damping_ratio", p.damping_ratio);
      get_number(c, *s, sec, "sensor_resolution_um", p.sensor_resolution_um);
      get_number(c, *s, sec, "sensor_noise_um", p.sensor_noise_um);
      get_number(c, *s, sec, "sensor_min_um", p.sensor_min_um);
      get_number(c, *s, sec, "sensor_max_um", p.sensor_max_um);
      if (const toml::table* f = table(c, *s, "fault", "backend.sim.fault")) {
        refuse_unknown(c, *f, "backend.sim.fault.", {"kind", "start_s", "duration_s", "period_s", "late_by_s"});
        std::string k;
        if (get_string(c, *f, "backend.sim.fault", "kind", k)) {
          bool found = false;
          for (FaultKind fk : {FaultKind::none, FaultKind::sensor_dropout, FaultKind::nan_reading, FaultKind::stuck_dac,
                               FaultKind::late_samples, FaultKind::driver_error})
            if (k == fault_kind_name(fk)) {
              p.fault.kind = fk;
              found = true;
            }
          if (!found)
            fail(c, *f->get("kind"), "backend.sim.fault.kind",
                 "must be \"none\", \"sensor_dropout\", \"nan_reading\", \"stuck_dac\", \"late_samples\" or "
                 "\"driver_error\"");
        }
        get_number(c, *f, "backend.sim.fault", "start_s", p.fault.start_s);
        get_number(c, *f, "backend.sim.fault", "duration_s", p.fault.duration_s);
        get_number(c, *f, "backend.sim.fault", "late_by_s", p.fault.late_by_s);
        get_number(c, *f, "backend.sim.fault", "period_s", p.fault.period_s);
      }
      checked(c, s, [&] { p.validate(); });
    }
  }

  // [trajectory]
  const toml::table* tr = table(c, root, "trajectory", "trajectory");
  if (!tr) throw io::InputError(source + ": missing section [trajectory]");
  cfg.trajectory = parse_trajectory(c, *tr);

  // [loop]
  if (const toml::table* l = table(c, root, "loop", "loop")) {
    refuse_unknown(c, *l, "loop.", {"rate_hz", "overrun_policy", "realtime", "priority", "lock_memory", "cpu", "start_armed"});
    get_number(c, *l, "loop", "rate_hz", cfg.loop.rate_hz);
    std::string policy;
    if (get_string(c, *l, "loop", "overrun_policy", policy)) {
      if (policy == "catch-up" || policy == "catch_up") cfg.loop.overrun_policy = OverrunPolicy::catch_up;
      else if (policy == "skip") cfg.loop.overrun_policy = OverrunPolicy::skip;
      else fail(c, *l->get("overrun_policy"), "loop.overrun_policy", "must be \"catch-up\" or \"skip\"");
    }
    get_bool(c, *l, "loop", "realtime", cfg.loop.realtime);
    get_int(c, *l, "loop", "priority", cfg.loop.priority, 1, 99);
    get_bool(c, *l, "loop", "lock_memory", cfg.loop.lock_memory);
    get_int(c, *l, "loop", "cpu", cfg.loop.cpu, -1, 1023);
    get_bool(c, *l, "loop", "start_armed", cfg.loop.start_armed);
  }

  // [safety]
  const toml::table* sf = table(c, root, "safety", "safety");
  if (sf) {
    refuse_unknown(c, *sf, "safety.",
                   {"safe_output_v", "output_min_v", "output_max_v", "slew_rate_v_per_s", "ramp_rate_v_per_s",
                    "sensor_timeout_s"});
    SafetyConfig& s = cfg.loop.safety;
    s.output_min_v = backend_output_range(cfg).min_v;
    s.output_max_v = backend_output_range(cfg).max_v;
    get_number(c, *sf, "safety", "safe_output_v", s.safe_output_v);
    get_number(c, *sf, "safety", "output_min_v", s.output_min_v);
    get_number(c, *sf, "safety", "output_max_v", s.output_max_v);
    get_number(c, *sf, "safety", "slew_rate_v_per_s", s.slew_rate_v_per_s);
    get_number(c, *sf, "safety", "ramp_rate_v_per_s", s.ramp_rate_v_per_s);
    get_number(c, *sf, "safety", "sensor_timeout_s", s.sensor_timeout_s);
  } else {
    cfg.loop.safety.output_min_v = backend_output_range(cfg).min_v;
    cfg.loop.safety.output_max_v = backend_output_range(cfg).max_v;
  }

  // [lcm]
  if (const toml::table* l = table(c, root, "lcm", "lcm")) {
    refuse_unknown(c, *l, "lcm.",
                   {"enabled", "url", "log_file", "trace_channel", "status_channel", "command_channel", "commands",
                    "batch_size", "ring_capacity", "status_period_s"});
    get_bool(c, *l, "lcm", "enabled", cfg.lcm.enabled);
    get_string(c, *l, "lcm", "url", cfg.lcm.url);
    get_string(c, *l, "lcm", "log_file", cfg.lcm.log_file);
    get_string(c, *l, "lcm", "trace_channel", cfg.lcm.trace_channel);
    get_string(c, *l, "lcm", "status_channel", cfg.lcm.status_channel);
    get_string(c, *l, "lcm", "command_channel", cfg.lcm.command_channel);
    get_bool(c, *l, "lcm", "commands", cfg.lcm.commands);
    get_int(c, *l, "lcm", "batch_size", cfg.lcm.batch_size, 1, 10000);
    get_int(c, *l, "lcm", "ring_capacity", cfg.loop.ring_capacity, 1024, 1 << 24);
    get_number(c, *l, "lcm", "status_period_s", cfg.lcm.status_period_s);
    checked(c, l, [&] { cfg.lcm.validate(); });
  }

  // Cross-field checks. The message starts with the field it refuses ("safety.output_max_v = 12: ...");
  // point at that key's line where the file has it, else at its section's.
  try {
    cfg.loop.validate(backend_output_range(cfg));
  } catch (const std::exception& e) {
    const std::string m = e.what();
    const toml::node* at = nullptr;
    const auto eq = m.find(" = "), dot = m.find('.');
    if (eq != std::string::npos && dot < eq) {
      if (const toml::node* sec = root.get(m.substr(0, dot))) {
        at = sec;
        if (const toml::table* st = sec->as_table())
          if (const toml::node* key = st->get(m.substr(dot + 1, eq - dot - 1))) at = key;
      }
    }
    throw io::InputError((at ? where(c, *at) : c.source) + ": " + m);
  }
  if (cfg.backend == "can" && !(cfg.can.timeout_s < 0.5 / cfg.loop.rate_hz)) {
    const toml::node* b = root.get("backend");
    const toml::node* n = b && b->as_table() && b->as_table()->get("can") ? b->as_table()->get("can")->as_table()->get("timeout_s")
                                                                        : nullptr;
    throw io::InputError((n ? where(c, *n) : source) + ": backend.can.timeout_s = " + number_text(cfg.can.timeout_s) +
                         ": must be less than half the loop period (" + number_text(0.5 / cfg.loop.rate_hz) + " s at loop.rate_hz = " +
                         number_text(cfg.loop.rate_hz) + ")");
  }
  // The compensator clamps to the model's input range and stays in step with what it
  // clamped to; a narrower safety clamp would silently put it out of step.
  const SafetyConfig& sc = cfg.loop.safety;
  if (cfg.model.input_min < sc.output_min_v || cfg.model.input_max > sc.output_max_v)
    throw io::InputError(cfg.model_path + ": input range [" + number_text(cfg.model.input_min) + ", " + number_text(cfg.model.input_max) +
                         "] V exceeds the usable output range [" + number_text(sc.output_min_v) + ", " + number_text(sc.output_max_v) +
                         "] V (safety.output_min_v/max_v within the D/A and amplifier ranges); narrow [input] in the "
                         "model file");
  // The model with the method and the loop rate: size, conditioning, a rate law's step.
  (void)make_compensator(cfg.model, cfg.method, cfg.allow_ill_conditioned, cfg.model_path, 1.0 / cfg.loop.rate_hz);
  return cfg;
}

OutputRange backend_output_range(const FfctlConfig& cfg) noexcept {
  if (cfg.backend == "can") return {cfg.can.dac_min_v, cfg.can.dac_max_v};
  return effective_output_range(cfg.sim);
}

FfctlConfig load_ffctl_config(const std::string& path) {
  namespace fs = std::filesystem;
  const std::string text = read_file(path);
  return parse_ffctl_config(text, path, fs::absolute(path).parent_path().string(), false);
}

FfctlConfig embedded_default_config() {
  return parse_ffctl_config(embedded::sim_toml, "<embedded configs/sim.toml>", "", true);
}

TrajectorySpec load_trajectory_section(const std::string& path) {
  namespace fs = std::filesystem;
  const std::string text = read_file(path);
  const Ctx c{path, fs::absolute(path).parent_path().string(), false};
  const toml::table root = parse_toml(text, path);
  const toml::table* tr = table(c, root, "trajectory", "trajectory");
  if (!tr) throw io::InputError(path + ": missing section [trajectory]");
  return parse_trajectory(c, *tr);
}

}  // namespace pihyst::runtime
