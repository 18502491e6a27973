#include "pihyst/ffctl/ffctl_config.hpp"

#include <cmath>
#include <cstdio>
#include <initializer_list>
#include <filesystem>
#include <sstream>
#include <type_traits>
#include <utility>

#include <toml++/toml.h>

#include "pihyst_embedded_configs.hpp"
#include "pihyst/io/coupled_model_file.hpp"
#include "pihyst/io/input_file.hpp"
#include "pihyst/text/method_text.hpp"
#include "pihyst/ffctl/ffctl.hpp"
#include "pihyst/text/number_text.hpp"
#include "pihyst/io/toml_text.hpp"
#include "pihyst/runtime/plant_from_model.hpp"
#include "pihyst/coupling_matrix.hpp"

namespace pihyst::ffctl {
namespace {

struct Ctx {
  std::string source;
  std::string base_dir;
  bool embedded = false;
  std::string prefix;  // "" or, in an [[axis]] table, "axis[i]." before every field's name
};

std::string where(const Ctx& c, const toml::node& n) { return io::toml_text::where(c.source, n); }

std::string show(const toml::node& n) { return io::toml_text::show(n, "an array", "a table"); }

using io::toml_text::type_name;

[[noreturn]] void fail(const Ctx& c, const toml::node& n, const std::string& field, const std::string& why) {
  throw io::InputError(where(c, n) + ": " + field + " = " + show(n) + ": " + why);
}

// ---- Readers: one TOML value into one C++ field, refusing the wrong type ----------------

void read_number(const Ctx& c, const toml::node& n, const std::string& field, double& out) {
  if (auto v = n.value_exact<double>()) out = *v;
  else if (auto i = n.value_exact<int64_t>()) out = static_cast<double>(*i);
  else fail(c, n, field, std::string("expected a number, got ") + type_name(n));
  if (!std::isfinite(out)) fail(c, n, field, "must be a finite number");
}

template <class I>
void read_int(const Ctx& c, const toml::node& n, const std::string& field, I& out, long long lo, long long hi) {
  auto i = n.value_exact<int64_t>();
  if (!i) fail(c, n, field, std::string("expected an integer, got ") + type_name(n));
  if (*i < lo || *i > hi) fail(c, n, field, "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  out = static_cast<I>(*i);
}

void read_bool(const Ctx& c, const toml::node& n, const std::string& field, bool& out) {
  auto b = n.value_exact<bool>();
  if (!b) fail(c, n, field, std::string("expected true or false, got ") + type_name(n));
  out = *b;
}

void read_string(const Ctx& c, const toml::node& n, const std::string& field, std::string& out) {
  auto s = n.value_exact<std::string>();
  if (!s) fail(c, n, field, std::string("expected a string, got ") + type_name(n));
  out = *s;
}

void read_numbers(const Ctx& c, const toml::node& n, const std::string& field, std::vector<double>& out) {
  const toml::array* a = n.as_array();
  if (!a) fail(c, n, field, std::string("expected an array of numbers, got ") + type_name(n));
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
}

// Keys whose text names one of a few choices.
void read_method(const Ctx& c, const toml::node& n, const std::string& field, FfctlConfig& cfg) {
  std::string m;
  read_string(c, n, field, m);
  const auto method = text::parse_method(m);
  if (!method) fail(c, n, field, "must be " + text::method_choices_text());
  cfg.method = *method;
}

void read_backend_kind(const Ctx& c, const toml::node& n, const std::string& field, FfctlConfig& cfg) {
  std::string kind;
  read_string(c, n, field, kind);
  if (kind == "sim") cfg.backend = BackendKind::sim;
  else if (kind == "can") cfg.backend = BackendKind::can;
  else if (kind == "iio") cfg.backend = BackendKind::iio;
  else if (kind == "comedi") cfg.backend = BackendKind::comedi;
  else
    fail(c, n, field,
         "must be \"sim\" (the simulated plant, in process), \"can\" (SocketCAN, docs/can-protocol.md), \"iio\" "
         "(analog channels through libiio) or \"comedi\" (through comedilib; docs/ffctl.md \"DAQ backend\")");
}

void read_overrun_policy(const Ctx& c, const toml::node& n, const std::string& field, FfctlConfig& cfg) {
  std::string policy;
  read_string(c, n, field, policy);
  if (policy == "catch-up" || policy == "catch_up") cfg.loop.overrun_policy = runtime::OverrunPolicy::catch_up;
  else if (policy == "skip") cfg.loop.overrun_policy = runtime::OverrunPolicy::skip;
  else fail(c, n, field, "must be \"catch-up\" or \"skip\"");
}

void read_control_mode(const Ctx& c, const toml::node& n, const std::string& field, FfctlConfig& cfg) {
  std::string m;
  read_string(c, n, field, m);
  for (runtime::ControlMode k : {runtime::ControlMode::feedforward, runtime::ControlMode::feedback, runtime::ControlMode::both})
    if (m == runtime::control_mode_name(k)) {
      cfg.loop.control.mode = k;
      return;
    }
  fail(c, n, field, "must be \"feedforward\", \"feedback\" or \"both\"");
}

void read_control_inject(const Ctx& c, const toml::node& n, const std::string& field, FfctlConfig& cfg) {
  std::string m;
  read_string(c, n, field, m);
  if (m == "displacement") cfg.loop.control.inject = runtime::ControlInject::displacement;
  else if (m == "voltage") cfg.loop.control.inject = runtime::ControlInject::voltage;
  else fail(c, n, field, "must be \"displacement\" (before the inverse, um) or \"voltage\" (after it, V)");
}

void read_fault_kind(const Ctx& c, const toml::node& n, const std::string& field, FfctlConfig& cfg) {
  std::string k;
  read_string(c, n, field, k);
  for (runtime::FaultKind fk : {runtime::FaultKind::none, runtime::FaultKind::sensor_dropout, runtime::FaultKind::nan_reading, runtime::FaultKind::stuck_dac,
                       runtime::FaultKind::late_samples, runtime::FaultKind::driver_error})
    if (k == runtime::fault_kind_name(fk)) {
      cfg.sim.fault.kind = fk;
      return;
    }
  fail(c, n, field,
       "must be \"none\", \"sensor_dropout\", \"nan_reading\", \"stuck_dac\", \"late_samples\" or \"driver_error\"");
}

void read_raster_axis(const Ctx& c, const toml::node& n, const std::string& field, FfctlConfig& cfg) {
  std::string m;
  read_string(c, n, field, m);
  if (m == "fast") cfg.trajectory.raster.axis = runtime::RasterAxis::fast;
  else if (m == "slow") cfg.trajectory.raster.axis = runtime::RasterAxis::slow;
  else fail(c, n, field, "must be \"fast\" (the line-rate triangle) or \"slow\" (one step per line)");
}

void read_raster_slow(const Ctx& c, const toml::node& n, const std::string& field, FfctlConfig& cfg) {
  std::string m;
  read_string(c, n, field, m);
  if (m == "staircase") cfg.trajectory.raster.slow = runtime::RasterSlow::staircase;
  else if (m == "ramp") cfg.trajectory.raster.slow = runtime::RasterSlow::ramp;
  else fail(c, n, field, "must be \"staircase\" (one level held per line) or \"ramp\" (a constant speed)");
}

// ---- The key table: every key of the file, once --------------------------------------
// The parser refuses what the table does not list and reads what it lists, in its
// order; config_keys() prints it. A plain key names its field by a path of member
// pointers, and its value type follows from the field's C++ type.

using Reader = void (*)(const Ctx&, const toml::node&, const std::string& field, FfctlConfig&);

struct Key {
  std::string_view section;  // "" (top level), "backend.sim", ...
  std::string_view name;
  ConfigKey::Type type;
  std::string_view when;  // trajectory keys: the trajectory.kind they belong to
  long long lo = 0, hi = 0;  // integers
  Reader read = nullptr;     // nullptr: a section (a table), or read by the parser itself
};

template <auto M, auto... Rest, class T>
auto& member(T& obj) {
  if constexpr (sizeof...(Rest) == 0) return obj.*M;
  else return member<Rest...>(obj.*M);
}

template <auto... Path>
void read_field(const Ctx& c, const toml::node& n, const std::string& field, FfctlConfig& cfg, long long lo, long long hi) {
  auto& f = member<Path...>(cfg);
  using F = std::decay_t<decltype(f)>;
  if constexpr (std::is_same_v<F, double>) read_number(c, n, field, f);
  else if constexpr (std::is_same_v<F, bool>) read_bool(c, n, field, f);
  else if constexpr (std::is_same_v<F, std::string>) read_string(c, n, field, f);
  else if constexpr (std::is_same_v<F, std::vector<double>>) read_numbers(c, n, field, f);
  else {
    static_assert(std::is_integral_v<F>, "a configuration field is a number, boolean, string or array of numbers");
    read_int(c, n, field, f, lo, hi);
  }
}

template <class F>
constexpr ConfigKey::Type type_of() {
  if constexpr (std::is_same_v<F, double>) return ConfigKey::Type::number;
  else if constexpr (std::is_same_v<F, bool>) return ConfigKey::Type::boolean;
  else if constexpr (std::is_same_v<F, std::string>) return ConfigKey::Type::string;
  else if constexpr (std::is_same_v<F, std::vector<double>>) return ConfigKey::Type::numbers;
  else return ConfigKey::Type::integer;
}

// A plain key: a number, boolean, string or array of numbers.
template <auto... Path>
constexpr Key field(std::string_view section, std::string_view name, std::string_view when = {}) {
  using F = std::decay_t<decltype(member<Path...>(std::declval<FfctlConfig&>()))>;
  static_assert(!std::is_integral_v<F> || std::is_same_v<F, bool>, "an integer key needs its range: integer<>()");
  return {section, name, type_of<F>(), when, 0, 0,
          [](const Ctx& c, const toml::node& n, const std::string& f, FfctlConfig& cfg) { read_field<Path...>(c, n, f, cfg, 0, 0); }};
}

// An integer key in [Lo, Hi].
template <long long Lo, long long Hi, auto... Path>
constexpr Key integer(std::string_view section, std::string_view name, std::string_view when = {}) {
  return {section, name, ConfigKey::Type::integer, when, Lo, Hi,
          [](const Ctx& c, const toml::node& n, const std::string& f, FfctlConfig& cfg) { read_field<Path...>(c, n, f, cfg, Lo, Hi); }};
}

constexpr Key section(std::string_view parent, std::string_view name) { return {parent, name, ConfigKey::Type::table, {}}; }
constexpr Key choice(std::string_view sec, std::string_view name, Reader read) {
  return {sec, name, ConfigKey::Type::string, {}, 0, 0, read};
}

using C = FfctlConfig;
using Sim = runtime::SimPlantConfig;
using Can = can::CanDriverConfig;
using Iio = iio::IioLayerConfig;
using Axis = daq::AnalogAxisConfig;
using Comedi = comedi::ComediLayerConfig;
using Traj = runtime::TrajectorySpec;
using Loop = runtime::LoopConfig;
using Safety = runtime::SafetyConfig;
using Lcm = lcm::LcmConfig;
using Ctl = runtime::ControlConfig;
using PidO = control::PidOptions<double>;
using Ilcc = runtime::IlcConfig;
constexpr long long kSeedMax = 1ll << 62;

const Key kKeys[] = {
    section("", "model"),
    section("", "compensator"),
    section("", "backend"),
    section("", "trajectory"),
    section("", "loop"),
    section("", "lcm"),
    section("", "safety"),
    section("", "control"),
    section("", "ilc"),
    // many axes: each [[axis]] table holds the per-axis sections above (model, compensator,
    // backend.sim, trajectory, safety, control, ilc), read by the parser with the same keys
    {"", "axis", ConfigKey::Type::tables, {}},
    {"axis", "name", ConfigKey::Type::string, {}},
    section("", "coupling"),
    {"coupling", "matrix", ConfigKey::Type::matrix, {}},
    {"coupling", "file", ConfigKey::Type::string, {}},

    field<&C::model_path>("model", "file"),  // resolved and loaded by the parser

    choice("compensator", "method", read_method),
    field<&C::allow_ill_conditioned>("compensator", "allow_ill_conditioned"),

    choice("backend", "kind", read_backend_kind),
    section("backend", "sim"),
    section("backend", "can"),
    section("backend", "iio"),
    section("backend", "comedi"),

    field<&C::can, &Can::transport>("backend.can", "transport"),
    field<&C::can, &Can::fd>("backend.can", "fd"),
    integer<0, 0x1FFFFFFF, &C::can, &Can::id_base>("backend.can", "id_base"),
    field<&C::can, &Can::timeout_s>("backend.can", "timeout_s"),
    field<&C::can, &Can::heartbeat_timeout_s>("backend.can", "heartbeat_timeout_s"),
    field<&C::can, &Can::connect_timeout_s>("backend.can", "connect_timeout_s"),
    field<&C::can, &Can::dac_min_v>("backend.can", "dac_min_v"),
    field<&C::can, &Can::dac_max_v>("backend.can", "dac_max_v"),

    field<&C::iio, &Iio::uri>("backend.iio", "uri"),
    field<&C::iio, &Iio::output_device>("backend.iio", "output_device"),
    integer<0, 1023, &C::iio, &Iio::output_channel>("backend.iio", "output_channel"),
    field<&C::iio, &Iio::input_device>("backend.iio", "input_device"),
    integer<0, 1023, &C::iio, &Iio::input_channel>("backend.iio", "input_channel"),
    field<&C::iio, &Iio::timeout_s>("backend.iio", "timeout_s"),
    field<&C::iio_axis, &Axis::output_min_v>("backend.iio", "output_min_v"),
    field<&C::iio_axis, &Axis::output_max_v>("backend.iio", "output_max_v"),
    field<&C::iio_axis, &Axis::input_um_per_v>("backend.iio", "input_um_per_v"),
    field<&C::iio_axis, &Axis::input_um_offset>("backend.iio", "input_um_offset"),

    field<&C::comedi, &Comedi::device>("backend.comedi", "device"),
    integer<-1, 255, &C::comedi, &Comedi::output_subdevice>("backend.comedi", "output_subdevice"),
    integer<0, 65535, &C::comedi, &Comedi::output_channel>("backend.comedi", "output_channel"),
    integer<0, 255, &C::comedi, &Comedi::output_range>("backend.comedi", "output_range"),
    field<&C::comedi, &Comedi::output_aref>("backend.comedi", "output_aref"),
    integer<-1, 255, &C::comedi, &Comedi::input_subdevice>("backend.comedi", "input_subdevice"),
    integer<0, 65535, &C::comedi, &Comedi::input_channel>("backend.comedi", "input_channel"),
    integer<0, 255, &C::comedi, &Comedi::input_range>("backend.comedi", "input_range"),
    field<&C::comedi, &Comedi::input_aref>("backend.comedi", "input_aref"),
    field<&C::comedi_axis, &Axis::output_min_v>("backend.comedi", "output_min_v"),
    field<&C::comedi_axis, &Axis::output_max_v>("backend.comedi", "output_max_v"),
    field<&C::comedi_axis, &Axis::input_um_per_v>("backend.comedi", "input_um_per_v"),
    field<&C::comedi_axis, &Axis::input_um_offset>("backend.comedi", "input_um_offset"),

    // read, resolved and applied by the parser before the table's other keys (which override it)
    {"backend.sim", "model_file", ConfigKey::Type::string, {}, 0, 0, nullptr},
    integer<0, kSeedMax, &C::sim, &Sim::seed>("backend.sim", "seed"),
    integer<2, 24, &C::sim, &Sim::dac_bits>("backend.sim", "dac_bits"),
    field<&C::sim, &Sim::dac_min_v>("backend.sim", "dac_min_v"),
    field<&C::sim, &Sim::dac_max_v>("backend.sim", "dac_max_v"),
    field<&C::sim, &Sim::amplifier_gain>("backend.sim", "amplifier_gain"),
    field<&C::sim, &Sim::amplifier_min_v>("backend.sim", "amplifier_min_v"),
    field<&C::sim, &Sim::amplifier_max_v>("backend.sim", "amplifier_max_v"),
    field<&C::sim, &Sim::play_thresholds>("backend.sim", "play_thresholds"),
    field<&C::sim, &Sim::weight_alpha>("backend.sim", "weight_alpha"),
    field<&C::sim, &Sim::weight_beta>("backend.sim", "weight_beta"),
    field<&C::sim, &Sim::dz_thresholds>("backend.sim", "dz_thresholds"),
    field<&C::sim, &Sim::dz_weights>("backend.sim", "dz_weights"),
    field<&C::sim, &Sim::velocity_filter_s>("backend.sim", "velocity_filter_s"),
    field<&C::sim, &Sim::max_rate_v_per_s>("backend.sim", "max_rate_v_per_s"),
    field<&C::sim, &Sim::dynamics>("backend.sim", "dynamics"),
    field<&C::sim, &Sim::natural_frequency_hz>("backend.sim", "natural_frequency_hz"),
    field<&C::sim, &Sim::damping_ratio>("backend.sim", "damping_ratio"),
    field<&C::sim, &Sim::sensor_resolution_um>("backend.sim", "sensor_resolution_um"),
    field<&C::sim, &Sim::sensor_noise_um>("backend.sim", "sensor_noise_um"),
    integer<2, 24, &C::sim, &Sim::adc_bits>("backend.sim", "adc_bits"),
    field<&C::sim, &Sim::sensor_min_um>("backend.sim", "sensor_min_um"),
    field<&C::sim, &Sim::sensor_max_um>("backend.sim", "sensor_max_um"),
    integer<0, runtime::SimPlantConfig::max_sensor_delay_samples, &C::sim, &Sim::sensor_delay_samples>("backend.sim",
                                                                                               "sensor_delay_samples"),
    section("backend.sim", "creep"),
    section("backend.sim", "disturbance"),
    section("backend.sim", "fault"),
    section("backend.sim", "coupling"),
    {"backend.sim.coupling", "matrix", ConfigKey::Type::matrix, {}},

    field<&C::sim, &Sim::creep, &runtime::PlantCreepConfig::enabled>("backend.sim.creep", "enabled"),
    field<&C::sim, &Sim::creep, &runtime::PlantCreepConfig::percent_per_decade>("backend.sim.creep", "percent_per_decade"),
    field<&C::sim, &Sim::creep, &runtime::PlantCreepConfig::min_time_s>("backend.sim.creep", "min_time_s"),
    field<&C::sim, &Sim::creep, &runtime::PlantCreepConfig::max_time_s>("backend.sim.creep", "max_time_s"),
    integer<1, 10, &C::sim, &Sim::creep, &runtime::PlantCreepConfig::per_decade>("backend.sim.creep", "per_decade"),

    field<&C::sim, &Sim::disturbance, &runtime::DisturbanceConfig::enabled>("backend.sim.disturbance", "enabled"),
    field<&C::sim, &Sim::disturbance, &runtime::DisturbanceConfig::start_s>("backend.sim.disturbance", "start_s"),
    field<&C::sim, &Sim::disturbance, &runtime::DisturbanceConfig::step_um>("backend.sim.disturbance", "step_um"),

    choice("backend.sim.fault", "kind", read_fault_kind),
    field<&C::sim, &Sim::fault, &runtime::FaultInjection::start_s>("backend.sim.fault", "start_s"),
    field<&C::sim, &Sim::fault, &runtime::FaultInjection::duration_s>("backend.sim.fault", "duration_s"),
    field<&C::sim, &Sim::fault, &runtime::FaultInjection::period_s>("backend.sim.fault", "period_s"),
    field<&C::sim, &Sim::fault, &runtime::FaultInjection::late_by_s>("backend.sim.fault", "late_by_s"),

    // trajectory.kind is read first: it decides which of the others the section may have.
    {"trajectory", "kind", ConfigKey::Type::string, {}},
    field<&C::trajectory, &Traj::triangle, &runtime::TriangleSpec::frequency_hz>("trajectory", "frequency_hz", "triangle"),
    field<&C::trajectory, &Traj::triangle, &runtime::TriangleSpec::z_min_um>("trajectory", "z_min_um", "triangle"),
    field<&C::trajectory, &Traj::triangle, &runtime::TriangleSpec::z_max_um>("trajectory", "z_max_um", "triangle"),
    field<&C::trajectory, &Traj::triangle, &runtime::TriangleSpec::turnaround>("trajectory", "turnaround", "triangle"),
    integer<0, kSeedMax, &C::trajectory, &Traj::ramps, &runtime::RampsSpec::seed>("trajectory", "seed", "ramps"),
    field<&C::trajectory, &Traj::ramps, &runtime::RampsSpec::z_min_um>("trajectory", "z_min_um", "ramps"),
    field<&C::trajectory, &Traj::ramps, &runtime::RampsSpec::z_max_um>("trajectory", "z_max_um", "ramps"),
    field<&C::trajectory, &Traj::ramps, &runtime::RampsSpec::velocity_min_um_s>("trajectory", "velocity_min_um_s", "ramps"),
    field<&C::trajectory, &Traj::ramps, &runtime::RampsSpec::velocity_max_um_s>("trajectory", "velocity_max_um_s", "ramps"),
    field<&C::trajectory, &Traj::ramps, &runtime::RampsSpec::min_swing_um>("trajectory", "min_swing_um", "ramps"),
    field<&C::trajectory, &Traj::sines, &runtime::SinesSpec::offset_um>("trajectory", "offset_um", "sines"),
    field<&C::trajectory, &Traj::sines, &runtime::SinesSpec::amplitudes_um>("trajectory", "amplitudes_um", "sines"),
    field<&C::trajectory, &Traj::sines, &runtime::SinesSpec::frequencies_hz>("trajectory", "frequencies_hz", "sines"),
    field<&C::trajectory, &Traj::sines, &runtime::SinesSpec::phases_rad>("trajectory", "phases_rad", "sines"),
    field<&C::trajectory, &Traj::steps, &runtime::StepsSpec::levels_um>("trajectory", "levels_um", "steps"),
    field<&C::trajectory, &Traj::steps, &runtime::StepsSpec::holds_s>("trajectory", "holds_s", "steps"),
    field<&C::trajectory, &Traj::csv, &runtime::CsvSpec::file>("trajectory", "file", "csv"),
    field<&C::trajectory, &Traj::csv, &runtime::CsvSpec::repeat>("trajectory", "repeat", "csv"),
    {"trajectory", "axis", ConfigKey::Type::string, "raster", 0, 0, read_raster_axis},
    field<&C::trajectory, &Traj::raster, &runtime::RasterSpec::line_rate_hz>("trajectory", "line_rate_hz", "raster"),
    integer<2, runtime::RasterSpec::max_lines, &C::trajectory, &Traj::raster, &runtime::RasterSpec::lines>("trajectory", "lines",
                                                                                                      "raster"),
    field<&C::trajectory, &Traj::raster, &runtime::RasterSpec::z_min_um>("trajectory", "z_min_um", "raster"),
    field<&C::trajectory, &Traj::raster, &runtime::RasterSpec::z_max_um>("trajectory", "z_max_um", "raster"),
    field<&C::trajectory, &Traj::raster, &runtime::RasterSpec::turnaround>("trajectory", "turnaround", "raster"),
    {"trajectory", "slow_motion", ConfigKey::Type::string, "raster", 0, 0, read_raster_slow},

    field<&C::loop, &Loop::rate_hz>("loop", "rate_hz"),
    choice("loop", "overrun_policy", read_overrun_policy),
    field<&C::loop, &Loop::realtime>("loop", "realtime"),
    integer<1, 99, &C::loop, &Loop::priority>("loop", "priority"),
    field<&C::loop, &Loop::lock_memory>("loop", "lock_memory"),
    integer<-1, 1023, &C::loop, &Loop::cpu>("loop", "cpu"),
    integer<-1, 1000000, &C::loop, &Loop::cpu_dma_latency_us>("loop", "cpu_dma_latency_us"),
    field<&C::loop, &Loop::cpu_dma_latency_required>("loop", "cpu_dma_latency_required"),
    field<&C::loop, &Loop::start_armed>("loop", "start_armed"),

    field<&C::loop, &Loop::safety, &Safety::safe_output_v>("safety", "safe_output_v"),
    field<&C::loop, &Loop::safety, &Safety::output_min_v>("safety", "output_min_v"),
    field<&C::loop, &Loop::safety, &Safety::output_max_v>("safety", "output_max_v"),
    field<&C::loop, &Loop::safety, &Safety::slew_rate_v_per_s>("safety", "slew_rate_v_per_s"),
    field<&C::loop, &Loop::safety, &Safety::ramp_rate_v_per_s>("safety", "ramp_rate_v_per_s"),
    field<&C::loop, &Loop::safety, &Safety::max_stop_s>("safety", "max_stop_s"),
    field<&C::loop, &Loop::safety, &Safety::sensor_timeout_s>("safety", "sensor_timeout_s"),

    choice("control", "mode", read_control_mode),
    choice("control", "inject", read_control_inject),
    integer<0, 8, &C::loop, &Loop::control, &Ctl::sensor_delay_samples>("control", "sensor_delay_samples"),
    field<&C::loop, &Loop::control, &Ctl::low_pass_hz>("control", "low_pass_hz"),
    section("control", "pid"),
    section("control", "notch"),
    field<&C::loop, &Loop::control, &Ctl::pid, &PidO::kp>("control.pid", "kp"),
    field<&C::loop, &Loop::control, &Ctl::pid, &PidO::ki>("control.pid", "ki"),
    field<&C::loop, &Loop::control, &Ctl::pid, &PidO::kd>("control.pid", "kd"),
    field<&C::loop, &Loop::control, &Ctl::pid, &PidO::setpoint_weight>("control.pid", "setpoint_weight"),
    field<&C::loop, &Loop::control, &Ctl::pid, &PidO::derivative_filter_s>("control.pid", "derivative_filter_s"),
    field<&C::loop, &Loop::control, &Ctl::pid, &PidO::output_min>("control.pid", "output_min"),
    field<&C::loop, &Loop::control, &Ctl::pid, &PidO::output_max>("control.pid", "output_max"),
    field<&C::loop, &Loop::control, &Ctl::pid, &PidO::back_calculation>("control.pid", "back_calculation"),
    field<&C::loop, &Loop::control, &Ctl::notch, &runtime::NotchSet::frequencies_hz>("control.notch", "frequencies_hz"),
    field<&C::loop, &Loop::control, &Ctl::notch, &runtime::NotchSet::depths_db>("control.notch", "depths_db"),
    field<&C::loop, &Loop::control, &Ctl::notch, &runtime::NotchSet::widths_hz>("control.notch", "widths_hz"),

    field<&C::loop, &Loop::control, &Ctl::ilc, &Ilcc::enabled>("ilc", "enabled"),
    integer<0, 1ll << 40, &C::loop, &Loop::control, &Ctl::ilc, &Ilcc::period_samples>("ilc", "period_samples"),
    field<&C::loop, &Loop::control, &Ctl::ilc, &Ilcc::gain>("ilc", "gain"),
    integer<0, 1ll << 40, &C::loop, &Loop::control, &Ctl::ilc, &Ilcc::lead_samples>("ilc", "lead_samples"),
    integer<1, 255, &C::loop, &Loop::control, &Ctl::ilc, &Ilcc::q_taps>("ilc", "q_taps"),
    field<&C::loop, &Loop::control, &Ctl::ilc, &Ilcc::q_cutoff_hz>("ilc", "q_cutoff_hz"),
    field<&C::loop, &Loop::control, &Ctl::ilc, &Ilcc::growth_tolerance>("ilc", "growth_tolerance"),
    field<&C::loop, &Loop::control, &Ctl::ilc, &Ilcc::error_notch>("ilc", "error_notch"),
    field<&C::loop, &Loop::control, &Ctl::ilc, &Ilcc::plant_resonance_hz>("ilc", "plant_resonance_hz"),
    field<&C::loop, &Loop::control, &Ctl::ilc, &Ilcc::plant_damping>("ilc", "plant_damping"),

    field<&C::lcm, &Lcm::enabled>("lcm", "enabled"),
    field<&C::lcm, &Lcm::url>("lcm", "url"),
    field<&C::lcm, &Lcm::log_file>("lcm", "log_file"),
    field<&C::lcm, &Lcm::trace_channel>("lcm", "trace_channel"),
    field<&C::lcm, &Lcm::status_channel>("lcm", "status_channel"),
    field<&C::lcm, &Lcm::command_channel>("lcm", "command_channel"),
    field<&C::lcm, &Lcm::axis_trace_channel>("lcm", "axis_trace_channel"),
    field<&C::lcm, &Lcm::axis_status_channel>("lcm", "axis_status_channel"),
    field<&C::lcm, &Lcm::commands>("lcm", "commands"),
    integer<1, 10000, &C::lcm, &Lcm::batch_size>("lcm", "batch_size"),
    integer<1024, 1 << 24, &C::loop, &Loop::ring_capacity>("lcm", "ring_capacity"),
    field<&C::lcm, &Lcm::status_period_s>("lcm", "status_period_s"),
};

std::string full_name(std::string_view section, std::string_view key) {
  return section.empty() ? std::string(key) : std::string(section) + "." + std::string(key);
}
// The name a field has in the file: with the axis's prefix inside an [[axis]] table.
std::string named(const Ctx& c, const std::string& field) { return c.prefix + field; }

bool belongs(const Key& k, std::string_view sec, std::string_view when) {
  return k.section == sec && (k.when.empty() || k.when == when);
}

// Refuses a key the table does not list for this section (and trajectory kind).
void refuse_unknown(const Ctx& c, const toml::table& t, std::string_view sec, std::string_view when = {}) {
  for (auto&& [key, node] : t) {
    bool known = false;
    for (const Key& k : kKeys) known = known || (belongs(k, sec, when) && k.name == key.str());
    if (!known) {
      std::string list;
      for (const Key& k : kKeys)
        if (belongs(k, sec, when)) list += (list.empty() ? "" : ", ") + std::string(k.name);
      throw io::InputError(where(c, node) + ": unknown key '" + c.prefix + (sec.empty() ? "" : std::string(sec) + ".") +
                           std::string(key.str()) + "' (allowed: " + list + ")");
    }
  }
}

// Reads every key of the section `t` that the table lists and the file has, in the
// table's order.
void read_section(const Ctx& c, const toml::table& t, std::string_view sec, FfctlConfig& cfg, std::string_view when = {}) {
  refuse_unknown(c, t, sec, when);
  for (const Key& k : kKeys)
    if (k.read && belongs(k, sec, when))
      if (const toml::node* n = t.get(k.name)) k.read(c, *n, named(c, full_name(sec, k.name)), cfg);
}

const toml::table* table(const Ctx& c, const toml::table& parent, const char* key, const std::string& field) {
  const toml::node* n = parent.get(key);
  if (!n) return nullptr;
  if (!n->is_table()) fail(c, *n, named(c, field), "expected a table [" + named(c, field) + "]");
  return n->as_table();
}

// Where a validator's refusal points: the field's key (or its element) where the file
// has it, else the nearest section the file has, else just the file.
std::string locate(const Ctx& c, const toml::table& root, const driver::ConfigError& e) {
  std::string path = e.field();
  if (const toml::node* n = root.at_path(path).node()) {
    if (const toml::array* a = n->as_array(); a && e.index() < a->size()) return where(c, *a->get(e.index()));
    return where(c, *n);
  }
  for (auto dot = path.rfind('.'); dot != std::string::npos; dot = path.rfind('.')) {
    path.resize(dot);
    if (const toml::node* n = root.at_path(path).node()) return where(c, *n);
  }
  return c.source;
}

// Runs a validator; its ConfigError comes back as an InputError at the field's line.
// In an [[axis]] table (c.prefix) the field is the axis's, unless it is one of the
// file's shared sections (loop, lcm, backend.can).
template <class F>
void checked(const Ctx& c, const toml::table& root, F&& f) {
  try {
    f();
  } catch (const driver::ConfigError& e) {
    const std::string& fld = e.field();
    const bool shared = fld.rfind("loop.", 0) == 0 || fld.rfind("lcm.", 0) == 0 || fld.rfind("backend.can", 0) == 0 ||
                        fld.rfind("axis[", 0) == 0 || fld.rfind("coupling", 0) == 0;
    if (c.prefix.empty() || shared) throw io::InputError(locate(c, root, e) + ": " + e.what());
    const driver::ConfigError r = e.renamed(c.prefix + fld);
    throw io::InputError(locate(c, root, e) + ": " + r.what());
  }
}

std::string resolve(const Ctx& c, const std::string& p) {
  namespace fs = std::filesystem;
  if (p.empty() || fs::path(p).is_absolute() || c.base_dir.empty()) return p;
  return (fs::path(c.base_dir) / p).lexically_normal().string();
}

// [trajectory] of `root` into cfg.trajectory, validated (and a CSV loaded).
void parse_trajectory(const Ctx& c, const toml::table& root, FfctlConfig& cfg) {
  const toml::table* t = table(c, root, "trajectory", "trajectory");
  if (!t) throw io::InputError(c.source + ": missing section [" + named(c, "trajectory") + "]");
  runtime::TrajectorySpec& s = cfg.trajectory;
  const toml::node* kn = t->get("kind");
  if (!kn)
    throw io::InputError(where(c, *t) + ": missing " + named(c, "trajectory.kind") +
                         " (\"triangle\", \"ramps\", \"sines\", \"csv\", \"steps\" or, for a pair of axes, \"raster\")");
  std::string kind;
  read_string(c, *kn, named(c, "trajectory.kind"), kind);
  bool known = false;
  for (runtime::TrajectoryKind k : {runtime::TrajectoryKind::triangle, runtime::TrajectoryKind::ramps, runtime::TrajectoryKind::sines, runtime::TrajectoryKind::csv,
                           runtime::TrajectoryKind::steps, runtime::TrajectoryKind::raster})
    if (kind == runtime::trajectory_kind_name(k)) {
      s.kind = k;
      known = true;
    }
  if (!known)
    fail(c, *kn, named(c, "trajectory.kind"),
         "must be \"triangle\", \"ramps\", \"sines\", \"csv\", \"steps\" or, for a pair of axes, \"raster\"");
  read_section(c, *t, "trajectory", cfg, kind);
  if (s.kind == runtime::TrajectoryKind::csv) {
    if (!t->get("file"))
      throw io::InputError(where(c, *t) + ": missing " + named(c, "trajectory.file") + " (a CSV with columns t,z) for kind = \"csv\"");
    s.csv.file = resolve(c, s.csv.file);
    runtime::load_csv_trajectory(s.csv);
  }
  checked(c, root, [&] { s.validate(); });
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

std::string read_file(const std::string& path) { return io::read_input_file(path, io::config_file_kind); }

}  // namespace

const char* config_key_type_name(ConfigKey::Type t) noexcept {
  switch (t) {
    case ConfigKey::Type::number: return "number";
    case ConfigKey::Type::integer: return "integer";
    case ConfigKey::Type::boolean: return "boolean";
    case ConfigKey::Type::string: return "string";
    case ConfigKey::Type::numbers: return "array of numbers";
    case ConfigKey::Type::table: return "table";
    case ConfigKey::Type::matrix: return "array of arrays of numbers";
    case ConfigKey::Type::tables: return "array of tables";
  }
  return "unknown";
}

std::vector<ConfigKey> config_keys() {
  std::vector<ConfigKey> v;
  for (const Key& k : kKeys)
    v.push_back({full_name(k.section, k.name), k.type,
                 k.when.empty() ? std::string() : "trajectory.kind = \"" + std::string(k.when) + "\"", k.lo, k.hi});
  return v;
}

bool iio_backend_built() noexcept {
#ifdef PIHYST_HAVE_IIO
  return true;
#else
  return false;
#endif
}

bool comedi_backend_built() noexcept {
#ifdef PIHYST_HAVE_COMEDI
  return true;
#else
  return false;
#endif
}

const char* embedded_default_text() noexcept { return embedded::sim_toml; }

namespace {

// The file's shared sections: [backend] (kind, [backend.can]), [loop], [lcm].
void parse_shared(const Ctx& c, const toml::table& root, FfctlConfig& cfg) {
  if (const toml::table* b = table(c, root, "backend", "backend")) {
    read_section(c, *b, "backend", cfg);
    if (const toml::table* cn = table(c, *b, "can", "backend.can")) {
      read_section(c, *cn, "backend.can", cfg);
      checked(c, root, [&] { cfg.can.validate(); });
    } else if (cfg.backend == BackendKind::can) {
      throw io::InputError(where(c, *b) + ": backend.kind = \"can\" needs a [backend.can] section (transport = "
                           "\"unix:PATH\" or \"can:IFNAME\")");
    }
    if (const toml::table* io = table(c, *b, "iio", "backend.iio")) {
      read_section(c, *io, "backend.iio", cfg);
      checked(c, root, [&] { cfg.iio.validate(); });
      checked(c, root, [&] {
        daq::AnalogDriverConfig a;
        a.axes = {cfg.iio_axis};
        a.validate();
      });
    } else if (cfg.backend == BackendKind::iio) {
      throw io::InputError(where(c, *b) + ": backend.kind = \"iio\" needs a [backend.iio] section (uri = \"ip:HOST\" "
                           "or \"local:\", the devices and channels, the sensor's input_um_per_v)");
    }
    if (const toml::table* cm = table(c, *b, "comedi", "backend.comedi")) {
      read_section(c, *cm, "backend.comedi", cfg);
      checked(c, root, [&] { cfg.comedi.validate(); });
      checked(c, root, [&] {
        daq::AnalogDriverConfig a;
        a.prefix = "backend.comedi";
        a.axes = {cfg.comedi_axis};
        a.validate();
      });
    } else if (cfg.backend == BackendKind::comedi) {
      throw io::InputError(where(c, *b) + ": backend.kind = \"comedi\" needs a [backend.comedi] section (device = "
                           "\"/dev/comedi0\", the subdevices, channels and ranges, the sensor's input_um_per_v)");
    }
  }
  if (const toml::table* l = table(c, root, "loop", "loop")) read_section(c, *l, "loop", cfg);
  if (const toml::table* l = table(c, root, "lcm", "lcm")) {
    read_section(c, *l, "lcm", cfg);
    checked(c, root, [&] { cfg.lcm.validate(); });
  }
  if (cfg.backend == BackendKind::can && !(cfg.can.timeout_s < 0.5 / cfg.loop.rate_hz))
    checked(c, root, [&] {
      throw driver::ConfigError("backend.can.timeout_s", cfg.can.timeout_s,
                        "must be less than half the loop period (" + text::number_text(0.5 / cfg.loop.rate_hz) +
                            " s at loop.rate_hz = " + text::number_text(cfg.loop.rate_hz) + ")");
    });
}

// One axis's sections from `ax` (the file itself, or one [[axis]] table; c.prefix names
// it): [model], [compensator], [backend.sim], [trajectory], [safety], [control], [ilc],
// and the checks that need them with the shared sections (already in cfg).
void parse_axis(const Ctx& c, const toml::table& ax, FfctlConfig& cfg) {
  const std::string& source = c.source;
  // [model]
  const toml::table* model = table(c, ax, "model", "model");
  if (!model) throw io::InputError(source + ": missing section [" + named(c, "model") + "] (file = \"MODEL.toml\")");
  read_section(c, *model, "model", cfg);
  if (!model->get("file"))
    throw io::InputError(where(c, *model) + ": missing " + named(c, "model.file") + " (a model file, see docs/model-file.md)");
  if (c.embedded && cfg.model_path == embedded::sim_model_path) {
    cfg.model_path = std::string("<embedded configs/") + embedded::sim_model_path + ">";
    cfg.model = io::parse_model(embedded::sim_model_toml, cfg.model_path);
  } else {
    cfg.model_path = resolve(c, cfg.model_path);
    cfg.model = io::load_model_file(cfg.model_path);
  }

  // [compensator]
  if (const toml::table* t = table(c, ax, "compensator", "compensator")) read_section(c, *t, "compensator", cfg);

  // [backend.sim] (with [[axis]] tables: the axis's [axis.backend.sim])
  const toml::table* b = table(c, ax, "backend", "backend");
  if (b && !c.prefix.empty())
    for (auto&& [key, node] : *b)
      if (key.str() != "sim" && !(key.str() == "can" && cfg.backend == BackendKind::can) &&
          !(key.str() == "iio" && cfg.backend == BackendKind::iio) &&
          !(key.str() == "comedi" && cfg.backend == BackendKind::comedi))
        throw io::InputError(where(c, node) + ": " + named(c, "backend." + std::string(key.str())) +
                             ": an [[axis]] table's [backend] holds only [backend.sim] (the axis's plant) and, with "
                             "backend.kind = \"can\", [backend.can] (the axis's CAN node) or, with \"iio\" or \"comedi\", "
                             "[backend.iio] or [backend.comedi] (the axis's channels); the backend itself is the file's "
                             "top-level [backend]");
  // [axis.backend.iio] / [axis.backend.comedi]: the axis's channels of the file's D/A and
  // A/D, their ranges and scaling (the device and what is shared stay the file's)
  auto axis_channels = [&](const char* name, std::initializer_list<const char*> shared, daq::AnalogAxisConfig& scaling) {
    const std::string sec = std::string("backend.") + name;
    const toml::table* t = b && !c.prefix.empty() ? table(c, *b, name, sec) : nullptr;
    if (!t) return;
    for (const char* k : shared)
      if (const toml::node* n = t->get(k))
        throw io::InputError(where(c, *n) + ": " + named(c, sec + "." + k) + ": the device and what the axes share are the "
                             "file's [" + sec + "]; an axis's [" + sec + "] gives its channels, ranges and scaling");
    read_section(c, *t, sec, cfg);
    try {
      daq::AnalogDriverConfig a;
      a.prefix = sec;
      a.axes = {scaling};
      a.validate();
    } catch (const driver::ConfigError& e) {
      const toml::node* k = t->get(e.field().substr(sec.size() + 1));
      throw io::InputError((k ? where(c, *k) : where(c, *t)) + ": " + e.renamed(c.prefix + e.field()).what());
    }
  };
  axis_channels("iio", {"uri", "output_device", "input_device", "timeout_s"}, cfg.iio_axis);
  axis_channels("comedi", {"device", "output_subdevice", "input_subdevice"}, cfg.comedi_axis);
  // [axis.backend.can]: the axis's own node (its transport and identifiers), over the file's [backend.can]
  if (const toml::table* cn = b && !c.prefix.empty() ? table(c, *b, "can", "backend.can") : nullptr) {
    read_section(c, *cn, "backend.can", cfg);
    try {
      cfg.can.validate();
    } catch (const driver::ConfigError& e) {
      const driver::ConfigError r = e.renamed(c.prefix + e.field());
      const toml::node* k = cn->get(e.field().substr(std::string("backend.can.").size()));
      throw io::InputError((k ? where(c, *k) : where(c, *cn)) + ": " + r.what());
    }
  }
  if (const toml::table* s = b ? table(c, *b, "sim", "backend.sim") : nullptr) {
    // backend.sim.model_file first: the plant becomes that model (plant_from_model.hpp),
    // and the table's other keys then override what it sized (D/A, amplifier, sensor).
    if (const toml::node* mf = s->get("model_file")) {
      for (const char* k : {"play_thresholds", "weight_alpha", "weight_beta", "dz_thresholds", "dz_weights"})
        if (s->get(k))
          throw io::InputError(where(c, *s) + ": " + named(c, "backend.sim.model_file") + " and " +
                               named(c, std::string("backend.sim.") + k) + " both give the actuator: give one");
      read_field<&C::sim_model_path>(c, *mf, named(c, "backend.sim.model_file"), cfg, 0, 0);
      cfg.sim_model_path = resolve(c, cfg.sim_model_path);
      const io::ModelFile plant_model = io::load_model_file(cfg.sim_model_path);
      if (const toml::node* g = s->get("amplifier_gain"))  // the amplifier's range follows from it
        read_field<&C::sim, &Sim::amplifier_gain>(c, *g, named(c, "backend.sim.amplifier_gain"), cfg, 0, 0);
      checked(c, ax, [&] { runtime::apply_model(cfg.sim, plant_model, "backend.sim.model_file"); });
    }
    read_section(c, *s, "backend.sim", cfg);
    const bool r = s->get("play_thresholds"), a = s->get("weight_alpha"), be = s->get("weight_beta");
    if ((r || a || be) && !(r && a && be))
      throw io::InputError(where(c, *s) + ": " + named(c, "backend.sim.play_thresholds") +
                           ", weight_alpha and weight_beta go together (give all three)");
    if (static_cast<bool>(s->get("dz_thresholds")) != static_cast<bool>(s->get("dz_weights")))
      throw io::InputError(where(c, *s) + ": " + named(c, "backend.sim.dz_thresholds") + " and dz_weights go together");
    if (const toml::table* f = table(c, *s, "fault", "backend.sim.fault")) read_section(c, *f, "backend.sim.fault", cfg);
    if (const toml::table* d = table(c, *s, "disturbance", "backend.sim.disturbance"))
      read_section(c, *d, "backend.sim.disturbance", cfg);
    if (const toml::table* k = table(c, *s, "creep", "backend.sim.creep")) read_section(c, *k, "backend.sim.creep", cfg);
    if (const toml::node* k = s->get("coupling"))
      throw io::InputError(where(c, *k) + ": " + named(c, "backend.sim.coupling") +
                           (c.prefix.empty() ? ": the simulated stage's coupling needs [[axis]] tables (docs/ffctl.md \"Many axes\")"
                                             : ": the stage's coupling is the file's: [backend.sim.coupling] at the top level"));
    checked(c, ax, [&] { cfg.sim.validate(); });
  }

  // [trajectory]
  parse_trajectory(c, ax, cfg);

  // [safety]: the clamp defaults to the backend's D/A range.
  runtime::SafetyConfig& sc = cfg.loop.safety;
  sc.output_min_v = backend_output_range(cfg).min_v;
  sc.output_max_v = backend_output_range(cfg).max_v;
  if (const toml::table* sf = table(c, ax, "safety", "safety")) read_section(c, *sf, "safety", cfg);

  // [control], [control.pid], [control.notch], [ilc]
  if (const toml::table* t = table(c, ax, "control", "control")) {
    read_section(c, *t, "control", cfg);
    if (const toml::table* p = table(c, *t, "pid", "control.pid")) read_section(c, *p, "control.pid", cfg);
    if (const toml::table* n = table(c, *t, "notch", "control.notch")) read_section(c, *n, "control.notch", cfg);
  }
  if (const toml::table* t = table(c, ax, "ilc", "ilc")) read_section(c, *t, "ilc", cfg);

  // Cross-field checks, each at the line of the field it refuses.
  checked(c, ax, [&] { cfg.loop.validate(backend_output_range(cfg)); });
  // What depends on the loop rate: bounded work per sample (trajectory), a plant
  // resonance below Nyquist; and set-points the model can follow.
  checked(c, ax, [&] { cfg.trajectory.validate_sampling(cfg.loop.rate_hz); });
  checked(c, ax, [&] { cfg.loop.control.validate_trajectory(cfg.trajectory, cfg.loop.rate_hz); });
  if ((cfg.loop.control.feedback() || cfg.loop.control.ilc.enabled) && cfg.method == Method::preview)
    checked(c, ax, [&] {
      throw driver::ConfigError("compensator.method", "\"preview\"",
                        "the preview inverse plans its reversals from the set-points it previews; feedback "
                        "(control.mode) and ILC add corrections to them: use \"singularity-free\" or \"classical\"");
    });
  if (cfg.backend == BackendKind::sim) checked(c, ax, [&] { cfg.sim.validate_period(1.0 / cfg.loop.rate_hz); });

  // The compensator clamps to the model's input range and stays in step with what it
  // clamped to; a narrower safety clamp would silently put it out of step.
  if (cfg.model.input_min < sc.output_min_v || cfg.model.input_max > sc.output_max_v)
    throw io::InputError(cfg.model_path + ": input range [" + text::number_text(cfg.model.input_min) + ", " + text::number_text(cfg.model.input_max) +
                         "] V exceeds the usable output range [" + text::number_text(sc.output_min_v) + ", " + text::number_text(sc.output_max_v) +
                         "] V (" + named(c, "safety.output_min_v/max_v") + " within the D/A and amplifier ranges); narrow [input] in the "
                         "model file");
  // The model with the method and the loop rate: size, conditioning, a rate law's step.
  (void)runtime::make_compensator(cfg.model, cfg.method, cfg.allow_ill_conditioned, cfg.model_path, 1.0 / cfg.loop.rate_hz);
  // ... and set-points that model can follow
  checked(c, ax, [&] { check_trajectory_reachable(cfg.trajectory, cfg.model, cfg.model_path); });
}

// A coupling matrix: `a` rows of `a` numbers (the [[axis]] order), row-major into out,
// then K's own checks (coupling_matrix.hpp: singular, condition number).
void read_matrix(const Ctx& c, const toml::node& n, const std::string& field, std::size_t a, std::vector<double>& out) {
  const toml::array* rows = n.as_array();
  const std::string shape = std::to_string(a) + " x " + std::to_string(a);
  if (!rows) fail(c, n, field, "expected an array of " + std::to_string(a) + " rows (" + shape + ", one row and column per [[axis]]), got " + type_name(n));
  if (rows->size() != a)
    fail(c, n, field, "has " + std::to_string(rows->size()) + " rows, expected " + std::to_string(a) + " (" + shape +
                          ", one row and column per [[axis]])");
  out.clear();
  for (std::size_t i = 0; i < a; ++i) {
    const toml::node& rn = (*rows)[i];
    const std::string rf = field + "[" + std::to_string(i) + "]";
    const toml::array* row = rn.as_array();
    if (!row) fail(c, rn, rf, std::string("expected an array of ") + std::to_string(a) + " numbers, got " + type_name(rn));
    if (row->size() != a)
      fail(c, rn, rf, "has " + std::to_string(row->size()) + " numbers, expected " + std::to_string(a) + " (" + shape + ")");
    for (std::size_t j = 0; j < a; ++j) {
      const toml::node& e = (*row)[j];
      const std::string ef = rf + "[" + std::to_string(j) + "]";
      double v = 0;
      if (auto d = e.value_exact<double>()) v = *d;
      else if (auto k = e.value_exact<int64_t>()) v = static_cast<double>(*k);
      else fail(c, e, ef, std::string("expected a number, got ") + type_name(e));
      if (!std::isfinite(v)) fail(c, e, ef, "must be a finite number");
      out.push_back(v);
    }
  }
  CouplingMatrix<double, runtime::max_loop_axes> k;
  if (Error e = k.configure(Span<const double>(out.data(), out.size()), a)) {
    const driver::ConfigError ce = driver::ConfigError::from(e);
    throw io::InputError(where(c, n) + ": " + ce.renamed(field).what());
  }
}

FfctlAxis axis_of(const FfctlConfig& a, std::string name) {
  FfctlAxis x;
  x.name = std::move(name);
  x.model_path = a.model_path;
  x.model = a.model;
  x.method = a.method;
  x.allow_ill_conditioned = a.allow_ill_conditioned;
  x.sim = a.sim;
  x.sim_model_path = a.sim_model_path;
  x.can = a.can;
  x.iio = a.iio;
  x.iio_axis = a.iio_axis;
  x.comedi = a.comedi;
  x.comedi_axis = a.comedi_axis;
  x.trajectory = a.trajectory;
  x.safety = a.loop.safety;
  x.control = a.loop.control;
  return x;
}

// One CAN node per axis: each axis's identifiers (id_base ... id_base + 3) apart from every
// other axis's on the same bus, a unix: stand-in (point to point) for one node only, and
// each node's read time-out within half the loop period. Refusals name the later axis's key.
void check_can_nodes(const Ctx& c, const toml::array& arr, const FfctlConfig& cfg) {
  auto at = [&](std::size_t i, const char* key) {
    const toml::table& t = *arr.get(i)->as_table();
    const toml::table* b = t["backend"].as_table();
    const toml::table* cn = b ? (*b)["can"].as_table() : nullptr;
    const toml::node* k = cn ? cn->get(key) : nullptr;
    return (k ? where(c, *k) : cn ? where(c, *cn) : where(c, t)) + ": ";
  };
  auto hex = [](std::uint32_t v) {
    char b[16];
    std::snprintf(b, sizeof b, "0x%X", v);
    return std::string(b);
  };
  double waits = 0;  // the nodes are read one after another: their waits add up
  for (std::size_t j = 0; j < cfg.axes.size(); ++j) {
    const can::CanDriverConfig& cj = cfg.axes[j].can;
    const std::string pj = "axis[" + std::to_string(j) + "].backend.can.";
    waits += cj.timeout_s;
    if (!(waits < 0.5 / cfg.loop.rate_hz))
      throw io::InputError(at(j, "timeout_s") + pj + "timeout_s = " + text::number_text(cj.timeout_s) +
                           ": the nodes' time-outs together (" + text::number_text(waits) + " s up to this axis: the loop "
                           "reads one node after another) must be less than half the loop period (" +
                           text::number_text(0.5 / cfg.loop.rate_hz) + " s at loop.rate_hz = " +
                           text::number_text(cfg.loop.rate_hz) + ")");
    for (std::size_t i = 0; i < j; ++i) {
      const can::CanDriverConfig& ci = cfg.axes[i].can;
      if (ci.transport != cj.transport) continue;
      const std::string other = "axis[" + std::to_string(i) + "] (\"" + cfg.axes[i].name + "\")";
      if (cj.transport.rfind("unix:", 0) == 0)
        throw io::InputError(at(j, "transport") + pj + "transport = \"" + cj.transport + "\": " + other +
                             " uses it; a unix: stand-in carries one node, so each axis needs its own path (a can: bus "
                             "carries every axis's node)");
      if (cj.id_base + 3 >= ci.id_base && ci.id_base + 3 >= cj.id_base)
        throw io::InputError(at(j, "id_base") + pj + "id_base = " + hex(cj.id_base) + ": its identifiers " + hex(cj.id_base) +
                             "..." + hex(cj.id_base + 3) + " overlap " + other + "'s " + hex(ci.id_base) + "..." +
                             hex(ci.id_base + 3) + " on " + cj.transport + " (each node needs 4 identifiers of its own)");
    }
  }
}

// A file with [[axis]] tables (docs/ffctl.md "Many axes").
FfctlConfig parse_many(const Ctx& c, const toml::table& root) {
  for (const char* k : {"model", "compensator", "trajectory", "safety", "control", "ilc"})
    if (const toml::node* n = root.get(k))
      throw io::InputError(where(c, *n) + ": [" + k + "] is an axis's: in a file with [[axis]] tables it goes into "
                           "each [[axis]] table ([axis." + k + "])");
  const toml::node* an = root.get("axis");
  const toml::array* arr = an->as_array();
  if (!arr || !arr->is_array_of_tables())
    fail(c, *an, "axis", "expected [[axis]] tables (an array of tables), one per axis");
  const std::size_t n = arr->size();
  if (n < 1 || n > runtime::max_loop_axes)
    throw io::InputError(where(c, *an) + ": axis: " + std::to_string(n) + " [[axis]] tables: the loop takes 1 to " +
                         std::to_string(runtime::max_loop_axes) + " axes (its capacity, ControlLoop::max_axes)");
  FfctlConfig base;
  base.source = c.source;
  parse_shared(c, root, base);
  // [backend.sim] at the top level holds only the stage's coupling
  const toml::table* top_sim = nullptr;
  if (const toml::table* b = root["backend"].as_table()) {
    if (const toml::node* s = b->get("sim")) {
      top_sim = s->as_table();
      if (!top_sim) fail(c, *s, "backend.sim", "expected a table [backend.sim]");
      for (auto&& [key, node] : *top_sim)
        if (key.str() != "coupling")
          throw io::InputError(where(c, node) + ": backend.sim." + std::string(key.str()) +
                               ": with [[axis]] tables each axis has its own plant ([axis.backend.sim]); the top-level "
                               "[backend.sim] holds only [backend.sim.coupling]");
    }
  }
  FfctlConfig cfg = base;
  for (std::size_t i = 0; i < n; ++i) {
    const toml::table& t = *arr->get(i)->as_table();
    Ctx ci = c;
    ci.prefix = "axis[" + std::to_string(i) + "].";
    for (auto&& [key, node] : t) {
      bool ok = key.str() == "name";
      for (const char* k : {"model", "compensator", "backend", "trajectory", "safety", "control", "ilc"}) ok = ok || key.str() == k;
      if (!ok)
        throw io::InputError(where(c, node) + ": unknown key '" + ci.prefix + std::string(key.str()) +
                             "' (allowed: name, model, compensator, backend, trajectory, safety, control, ilc; loop, lcm and "
                             "coupling are the file's)");
    }
    std::string name;
    const toml::node* nn = t.get("name");
    if (!nn) throw io::InputError(where(c, t) + ": missing " + ci.prefix + "name (the axis's name, e.g. \"x\")");
    read_string(c, *nn, ci.prefix + "name", name);
    if (name.empty()) fail(c, *nn, ci.prefix + "name", "must not be empty");
    for (std::size_t j = 0; j < cfg.axes.size(); ++j)
      if (cfg.axes[j].name == name)
        fail(c, *nn, ci.prefix + "name", "duplicate: axis[" + std::to_string(j) + "] has that name (each axis needs its own)");
    FfctlConfig a = base;
    a.sim.seed = 1 + i;  // each axis its own noise (backend.sim.seed overrides it)
    parse_axis(ci, t, a);
    if (i == 0) cfg = a;  // the one-axis fields are axis 0's
    cfg.axes.push_back(axis_of(a, name));
  }
  if (cfg.backend == BackendKind::can) check_can_nodes(c, *arr, cfg);
  if ((cfg.backend == BackendKind::iio || cfg.backend == BackendKind::comedi) && n > 1) {  // a channel pair per axis
    cfg.iio.output_channels.clear();
    cfg.iio.input_channels.clear();
    cfg.comedi.axes_channels.clear();
    for (const FfctlAxis& a : cfg.axes) {
      cfg.iio.output_channels.push_back(a.iio.output_channel);  // one buffer per device, every axis's channel in it
      cfg.iio.input_channels.push_back(a.iio.input_channel);
      const comedi::ComediLayerConfig& m = a.comedi;  // one instruction per channel and axis
      cfg.comedi.axes_channels.push_back(
          {m.output_channel, m.output_range, m.output_aref, m.input_channel, m.input_range, m.input_aref});
    }
    try {
      if (cfg.backend == BackendKind::iio) cfg.iio.validate();
      else cfg.comedi.validate();
    } catch (const driver::ConfigError& e) {
      const std::string& f = e.field();  // "axis[j].backend.iio.<key>": at that axis's key
      const std::size_t j = f.rfind("axis[", 0) == 0 ? std::stoul(f.substr(5)) : 0;
      const toml::table& t = *arr->get(j)->as_table();
      const toml::table* bt = t["backend"].as_table();
      const toml::table* it = bt ? (*bt)[cfg.backend == BackendKind::iio ? "iio" : "comedi"].as_table() : nullptr;
      const toml::node* k = it ? it->get(f.substr(f.rfind('.') + 1)) : nullptr;
      throw io::InputError((k ? where(c, *k) : where(c, t)) + ": " + e.what());
    }
  }
  if (const toml::table* k = table(c, root, "coupling", "coupling")) {
    refuse_unknown(c, *k, "coupling");
    const toml::node* m = k->get("matrix");
    const toml::node* f = k->get("file");
    if (m && f)
      throw io::InputError(where(c, *f) + ": coupling.file and coupling.matrix both give K: give one");
    if (f) {
      // the coupled model file pihyst identify writes from records of many axes: its K, for
      // the same axes in the same order
      std::string path;
      read_string(c, *f, "coupling.file", path);
      path = resolve(c, path);
      const io::CoupledModelFile cm = io::load_coupled_model_file(path);
      std::string ours, theirs;
      for (std::size_t i = 0; i < n; ++i) ours += (i ? ", " : "") + cfg.axes[i].name;
      for (std::size_t i = 0; i < cm.axes(); ++i) theirs += (i ? ", " : "") + cm.names[i];
      if (ours != theirs)
        fail(c, *f, "coupling.file", "its axes are " + theirs + "; this file's [[axis]] tables are " + ours +
                                         " (the same axes, in the same order)");
      cfg.coupling = cm.coupling;
    } else {
      if (!m)
        throw io::InputError(where(c, *k) + ": missing coupling.matrix (" + std::to_string(n) + " rows of " + std::to_string(n) +
                             " numbers) or coupling.file (a coupled model file, as pihyst identify writes)");
      read_matrix(c, *m, "coupling.matrix", n, cfg.coupling);
    }
  }
  if (top_sim)
    if (const toml::table* k = table(c, *top_sim, "coupling", "backend.sim.coupling")) {
      refuse_unknown(c, *k, "backend.sim.coupling");
      const toml::node* m = k->get("matrix");
      if (!m)
        throw io::InputError(where(c, *k) + ": missing backend.sim.coupling.matrix (" + std::to_string(n) + " rows of " +
                             std::to_string(n) + " numbers)");
      read_matrix(c, *m, "backend.sim.coupling.matrix", n, cfg.sim_coupling);
    }
  // The stage's coupling is the simulated plant's: a device backend's plant is the device.
  if (cfg.backend != BackendKind::sim && !cfg.sim_coupling.empty())
    throw io::InputError(where(c, *top_sim->get("coupling")) + ": backend.sim.coupling: the simulated stage's coupling "
                         "takes effect with backend.kind = \"sim\"; with \"" + backend_kind_name(cfg.backend) +
                         "\" the devices are the stage (ffcan-sim and iio-sim serve their axes uncoupled)");
  // The decoupling stage plans from each axis's next set-point; the preview inverse from its own next extremum.
  if (!cfg.coupling.empty())
    for (std::size_t i = 0; i < n; ++i)
      if (cfg.axes[i].method == Method::preview)
        throw io::InputError(c.source + ": axis[" + std::to_string(i) + "].compensator.method = \"preview\": the preview "
                             "inverse plans from its axis's own next extremum, which the coupling (coupling.matrix) mixes: "
                             "use \"singularity-free\" or \"classical\"");
  // A raster is a pair: one fast and one slow axis with the same lines and line rate.
  std::vector<std::size_t> fast, slow;
  for (std::size_t i = 0; i < n; ++i)
    if (cfg.axes[i].trajectory.kind == runtime::TrajectoryKind::raster)
      (cfg.axes[i].trajectory.raster.axis == runtime::RasterAxis::fast ? fast : slow).push_back(i);
  // (each refusal at the line of the axis's trajectory key, or its [axis.trajectory])
  auto at = [&](std::size_t i, const char* key) {
    const toml::node* t = arr->get(i)->as_table()->get("trajectory");
    const toml::node* k = t && t->is_table() ? t->as_table()->get(key) : nullptr;
    return (k ? where(c, *k) : t ? where(c, *t) : c.source) + ": ";
  };
  if (!fast.empty() || !slow.empty()) {
    if (fast.size() != 1 || slow.size() != 1)
      throw io::InputError(at(fast.size() > 1 ? fast[1] : slow.size() > 1 ? slow[1] : fast.empty() ? slow[0] : fast[0], "axis") +
                           "trajectory.kind = \"raster\" is for a pair of axes: one with trajectory.axis = "
                           "\"fast\" and one with \"slow\" (found " + std::to_string(fast.size()) + " fast, " +
                           std::to_string(slow.size()) + " slow)");
    const runtime::RasterSpec& f = cfg.axes[fast[0]].trajectory.raster;
    const runtime::RasterSpec& s = cfg.axes[slow[0]].trajectory.raster;
    const std::string sn = "axis[" + std::to_string(slow[0]) + "].trajectory.";
    if (s.lines != f.lines)
      throw io::InputError(at(slow[0], "lines") + sn + "lines = " + std::to_string(s.lines) + ": must equal the fast axis's (axis[" +
                           std::to_string(fast[0]) + "].trajectory.lines = " + std::to_string(f.lines) + ")");
    if (s.line_rate_hz != f.line_rate_hz)
      throw io::InputError(at(slow[0], "line_rate_hz") + sn + "line_rate_hz = " + text::number_text(s.line_rate_hz) +
                           ": must equal the fast axis's (axis[" + std::to_string(fast[0]) +
                           "].trajectory.line_rate_hz = " + text::number_text(f.line_rate_hz) + ")");
  }
  return cfg;
}

}  // namespace

FfctlConfig parse_ffctl_config(std::string_view text, const std::string& source, const std::string& base_dir,
                               bool embedded_cfg) {
  const Ctx c{source, base_dir, embedded_cfg, ""};
  const toml::table root = parse_toml(text, source);
  refuse_unknown(c, root, "");
  if (root.get("axis")) return parse_many(c, root);
  if (const toml::node* k = root.get("coupling"))
    throw io::InputError(where(c, *k) + ": coupling: a coupling matrix needs [[axis]] tables, one per axis (docs/ffctl.md \"Many axes\")");
  FfctlConfig cfg;
  cfg.source = source;
  parse_shared(c, root, cfg);
  parse_axis(c, root, cfg);
  if (cfg.trajectory.kind == runtime::TrajectoryKind::raster)
    throw io::InputError(where(c, *root.get("trajectory")) + ": trajectory.kind = \"raster\" is for a pair of axes: give "
                         "[[axis]] tables (docs/ffctl.md \"Many axes\")");
  return cfg;
}

driver::OutputRange backend_output_range(const FfctlConfig& cfg) noexcept {
  if (cfg.backend == BackendKind::can) return {cfg.can.dac_min_v, cfg.can.dac_max_v};
  if (cfg.backend == BackendKind::iio) return {cfg.iio_axis.output_min_v, cfg.iio_axis.output_max_v};
  if (cfg.backend == BackendKind::comedi) return {cfg.comedi_axis.output_min_v, cfg.comedi_axis.output_max_v};
  return runtime::effective_output_range(cfg.sim);
}

FfctlConfig load_ffctl_config(const std::string& path) {
  namespace fs = std::filesystem;
  const std::string text = read_file(path);
  return parse_ffctl_config(text, path, fs::absolute(path).parent_path().string(), false);
}

FfctlConfig embedded_default_config() {
  return parse_ffctl_config(embedded::sim_toml, "<embedded configs/sim.toml>", "", true);
}

runtime::TrajectorySpec load_trajectory_section(const std::string& path) {
  namespace fs = std::filesystem;
  const std::string text = read_file(path);
  const Ctx c{path, fs::absolute(path).parent_path().string(), false, ""};
  const toml::table root = parse_toml(text, path);
  FfctlConfig cfg;
  parse_trajectory(c, root, cfg);
  return std::move(cfg.trajectory);
}

std::vector<AxisTrajectory> load_axis_trajectories(const std::string& path) {
  namespace fs = std::filesystem;
  const std::string text = read_file(path);
  const Ctx c{path, fs::absolute(path).parent_path().string(), false, ""};
  const toml::table root = parse_toml(text, path);
  const toml::node* an = root.get("axis");
  const toml::array* arr = an ? an->as_array() : nullptr;
  if (!arr || !arr->is_array_of_tables())
    throw io::InputError(path + ": no [[axis]] tables (the run has them: axes are not added or removed at run time)");
  std::vector<AxisTrajectory> out;
  for (std::size_t i = 0; i < arr->size(); ++i) {
    const toml::table& t = *arr->get(i)->as_table();
    Ctx ci = c;
    ci.prefix = "axis[" + std::to_string(i) + "].";
    AxisTrajectory a;
    if (const toml::node* nn = t.get("name")) read_string(c, *nn, ci.prefix + "name", a.name);
    FfctlConfig cfg;
    parse_trajectory(ci, t, cfg);
    a.spec = std::move(cfg.trajectory);
    std::ostringstream tt;  // the table as the file gives it: what "changed" compares
    if (const toml::table* tr = t["trajectory"].as_table()) tt << *tr;
    a.text = tt.str();
    out.push_back(std::move(a));
  }
  return out;
}

}  // namespace pihyst::ffctl
