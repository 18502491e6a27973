#include "pihyst/ffctl/ffctl.hpp"

#include "pihyst/driver/axes_driver.hpp"

#include "pihyst/io/preview_json.hpp"
#include "pihyst/runtime/stats_json.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <utility>

#include "pihyst/coupling_matrix.hpp"
#include "pihyst/creep.hpp"
#include "pihyst/runtime/coupled_sim_plant.hpp"
#include "pihyst/model.hpp"
#include "pihyst/reachable_range.hpp"
#include "pihyst/text/number_text.hpp"
#include "pihyst/daq/analog_driver.hpp"
#ifdef PIHYST_HAVE_IIO
#include "pihyst/iio/iio_channel_layer.hpp"
#endif
#ifdef PIHYST_HAVE_COMEDI
#include "pihyst/comedi/comedi_channel_layer.hpp"
#endif

namespace pihyst::ffctl {
namespace {

// The model's reachable displacement over its major loop with creep (reachable_range.hpp,
// rate-independent weights): a configuration-time bound for the set-point check below (the
// compensator's per-sample one shifts by K_k).
pihyst::ReachableRange<double> reachable_z(const io::ModelFile& m) {
  PiModel<double> g;
  if (g.configure(m.params())) return {};  // the loader validated it; nothing to add
  return reachable_model_range<double, dynamic_size>(Span<const double>(m.play_thresholds), Span<const double>(m.play_weights),
                                                     Span<const double>(m.play_initial), m.input_min, m.input_max,
                                                     g.dead_zone(), m.creep_params());
}

}  // namespace

namespace {
// The key a set-point range beyond the model's is named by, by trajectory kind.
const char* reach_field(const runtime::TrajectorySpec& spec, bool low) {
  return spec.kind == runtime::TrajectoryKind::csv     ? "trajectory.file"
         : spec.kind == runtime::TrajectoryKind::sines ? "trajectory.amplitudes_um"
         : spec.kind == runtime::TrajectoryKind::steps ? "trajectory.levels_um"
         : low                                          ? "trajectory.z_min_um"
                                                        : "trajectory.z_max_um";
}
}  // namespace

void check_trajectory_reachable(const runtime::TrajectorySpec& spec, const io::ModelFile& model, const std::string& model_path) {
  double zlo = 0, zhi = 0;
  spec.z_range(zlo, zhi);
  const pihyst::ReachableRange<double> reach = reachable_z(model);
  const double rlo = model.sensor_z(reach.lo), rhi = model.sensor_z(reach.hi);  // set-points: sensor coordinates
  const double margin = 0.1 * (rhi - rlo);
  if (!(rhi > rlo)) return;
  if (zlo < rlo - margin || zhi > rhi + margin) {
    const bool low = zlo < rlo - margin;
    const char* field = reach_field(spec, low);
    throw driver::ConfigError(field, spec.kind == runtime::TrajectoryKind::csv ? "\"" + spec.csv.file + "\"" : text::number_text(low ? zlo : zhi),
                      "set-points " + text::number_text(zlo) + ".." + text::number_text(zhi) + " um leave the model's reachable range [" +
                          text::number_text(rlo) + ", " + text::number_text(rhi) + "] um (" + model_path +
                          ") by more than 10 % of its span (set-points within that margin are clamped and counted)");
  }
}

// The driver of a backend that serves every axis through one device (sim and CAN one axis,
// IIO and Comedi a channel pair per axis).
std::unique_ptr<driver::IoDriver> FfctlRunner::make_one_axis_driver() const {
  if (cfg_.backend == BackendKind::can) return std::make_unique<can::CanDriver>(cfg_.can, stop_);
  if (cfg_.backend == BackendKind::iio) {
#ifdef PIHYST_HAVE_IIO
    daq::AnalogDriverConfig a;
    a.prefix = "backend.iio";
    a.axes = {cfg_.iio_axis};
    if (cfg_.axes.size() > 1) {  // a channel pair per axis, in one buffer per device
      a.axes.clear();
      for (const FfctlAxis& x : cfg_.axes) a.axes.push_back(x.iio_axis);
    }
    return std::make_unique<daq::AnalogDriver>(std::make_unique<iio::IioChannelLayer>(cfg_.iio), std::move(a));
#else
    throw driver::DriverError("backend.kind = \"iio\": this ffctl was built without libiio (install libiio-dev, "
                              "scripts/setup.sh, and configure again: pkg-config must find libiio)");
#endif
  }
  if (cfg_.backend == BackendKind::comedi) {
#ifdef PIHYST_HAVE_COMEDI
    daq::AnalogDriverConfig a;
    a.prefix = "backend.comedi";
    a.axes = {cfg_.comedi_axis};
    if (cfg_.axes.size() > 1) {  // a channel pair per axis
      a.axes.clear();
      for (const FfctlAxis& x : cfg_.axes) a.axes.push_back(x.comedi_axis);
    }
    return std::make_unique<daq::AnalogDriver>(std::make_unique<comedi::ComediChannelLayer>(cfg_.comedi), std::move(a));
#else
    throw driver::DriverError("backend.kind = \"comedi\": this ffctl was built without comedilib (install libcomedi-dev, "
                              "scripts/setup.sh, and configure again: pkg-config must find comedilib)");
#endif
  }
  return std::make_unique<runtime::SimPlant>(cfg_.sim);
}

FfctlRunner::FfctlRunner(FfctlConfig cfg, const driver::StopToken* stop) : cfg_(std::move(cfg)), stop_(stop) {
  if (cfg_.axes.empty()) check_trajectory(cfg_.trajectory);
  if (!cfg_.axes.empty()) {
    // [[axis]] tables: one plant per axis with the stage's coupling, one compensator and
    // pipeline per axis, and the decoupling stage of the compensator's coupling.
    std::vector<runtime::SimPlantConfig> sims;
    std::vector<runtime::AxisSetup> setups;
    for (std::size_t i = 0; i < cfg_.axes.size(); ++i) {
      const FfctlAxis& a = cfg_.axes[i];
      check_trajectory(a.trajectory, i);
      sims.push_back(a.sim);
      auto comp = runtime::make_compensator(a.model, a.method, a.allow_ill_conditioned, a.model_path, 1.0 / cfg_.loop.rate_hz);
      runtime::RtCompensator& ref = *comp;
      if (i == 0) comp_ = std::move(comp);
      else other_comps_.push_back(std::move(comp));
      setups.push_back(runtime::AxisSetup{ref, a.control, a.safety, runtime::Trajectory(a.trajectory)});
    }
    check_decoupled_reachable();
    if (cfg_.backend == BackendKind::can && cfg_.axes.size() > 1) {  // a CAN node per axis
      std::vector<std::unique_ptr<driver::IoDriver>> nodes;
      for (const FfctlAxis& a : cfg_.axes) nodes.push_back(std::make_unique<can::CanDriver>(a.can, stop_));
      driver_ = std::make_unique<driver::AxesDriver>(std::move(nodes));
    } else if (cfg_.backend != BackendKind::sim) {
      driver_ = make_one_axis_driver();
    } else {
      driver_ = std::make_unique<runtime::CoupledSimPlant>(std::move(sims), cfg_.sim_coupling);
    }
    loop_ = std::make_unique<runtime::ControlLoop>(cfg_.loop, *driver_, std::move(setups), cfg_.coupling);
  } else {
    driver_ = make_one_axis_driver();
    comp_ = runtime::make_compensator(cfg_.model, cfg_.method, cfg_.allow_ill_conditioned, cfg_.model_path,
                                      1.0 / cfg_.loop.rate_hz);
    loop_ = std::make_unique<runtime::ControlLoop>(cfg_.loop, *driver_, *comp_, runtime::Trajectory(cfg_.trajectory));
  }
  if (cfg_.lcm.enabled && (!cfg_.lcm.url.empty() || !cfg_.lcm.log_file.empty())) {
    std::vector<std::string> names;
    for (const FfctlAxis& a : cfg_.axes) names.push_back(a.name);
    pub_ = std::make_unique<lcm::TracePublisher>(
        cfg_.lcm, *loop_, [this](std::size_t axis, const runtime::TrajectorySpec& s) { return change_trajectory(s, axis); },
        std::move(names));
  }
}

// With [coupling] each axis's inverse aims at w = K⁻¹ z (math.md §9.2), not at its own z:
// w_i's range over the axes' set-point boxes (interval arithmetic, exact where the axes
// reach their ranges' corners together, as a raster does) must stay within axis i's model's
// reachable range by the margin check_trajectory_reachable allows its z.
void FfctlRunner::check_decoupled_reachable() const {
  if (cfg_.coupling.empty()) return;
  const std::size_t n = cfg_.axes.size();
  CouplingMatrix<double, runtime::max_loop_axes> k;
  if (k.configure(Span<const double>(cfg_.coupling.data(), cfg_.coupling.size()), n) || k.identity()) return;
  std::vector<double> lo(n), hi(n);
  for (std::size_t j = 0; j < n; ++j) cfg_.axes[j].trajectory.z_range(lo[j], hi[j]);
  for (std::size_t i = 0; i < n; ++i) {
    double wlo = 0, whi = 0;
    for (std::size_t j = 0; j < n; ++j) {
      const double m = k.inverse_at(i, j);
      wlo += m * (m >= 0 ? lo[j] : hi[j]);
      whi += m * (m >= 0 ? hi[j] : lo[j]);
    }
    const FfctlAxis& a = cfg_.axes[i];
    const pihyst::ReachableRange<double> reach = reachable_z(a.model);
    const double rlo = a.model.sensor_z(reach.lo), rhi = a.model.sensor_z(reach.hi);
    const double margin = 0.1 * (rhi - rlo);
    if (!(rhi > rlo) || (wlo >= rlo - margin && whi <= rhi + margin)) continue;
    const bool low = wlo < rlo - margin;
    const runtime::TrajectorySpec& t = a.trajectory;
    throw driver::ConfigError(
        "axis[" + std::to_string(i) + "]." + reach_field(t, low),
        t.kind == runtime::TrajectoryKind::csv ? "\"" + t.csv.file + "\"" : text::number_text(low ? lo[i] : hi[i]),
        "decoupled by [coupling], axis " + a.name + "'s inverse aims at w = K⁻¹ z over " + text::number_text(wlo) + ".." +
            text::number_text(whi) + " um, which leaves its model's reachable range [" + text::number_text(rlo) + ", " +
            text::number_text(rhi) + "] um (" + a.model_path + ") by more than 10 % of its span: narrow the axes' ranges "
            "by the coupling's share of the other axes' travel");
  }
}

void FfctlRunner::check_trajectory(const runtime::TrajectorySpec& spec, std::size_t axis) const {
  spec.validate();
  spec.validate_sampling(cfg_.loop.rate_hz);
  if (cfg_.axes.empty()) {
    cfg_.loop.control.validate_trajectory(spec, cfg_.loop.rate_hz);
    check_trajectory_reachable(spec, cfg_.model, cfg_.model_path);
  } else {
    const FfctlAxis& a = cfg_.axes.at(axis);
    a.control.validate_trajectory(spec, cfg_.loop.rate_hz);
    check_trajectory_reachable(spec, a.model, a.model_path);
  }
}

FfctlRunner::~FfctlRunner() {
  if (!finished_) {
    try {
      request_stop();
      (void)finish();
    } catch (...) {
    }
  }
}

void FfctlRunner::start() {
  if (stop_) stop_->check("ffctl start-up");
  if (pub_) pub_->start();
  else drain_ = std::thread([this] { discard_traces(); });
  loop_->start();             // throws when it cannot (e.g. SCHED_FIFO refused): no log is left
  if (pub_) pub_->keep_log();
}

void FfctlRunner::discard_traces() {
  runtime::TraceSample buf[256];
  std::uint64_t n = 0;
  while (!drain_stop_.load(std::memory_order_acquire)) {
    const std::size_t got = loop_->traces().pop(buf, 256);
    n += got;
    if (got == 0) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  for (std::size_t got; (got = loop_->traces().pop(buf, 256)) > 0;) n += got;
  discarded_ = n;
}

void FfctlRunner::request_stop() noexcept { loop_->request_stop(); }

void FfctlRunner::request_stop_now() noexcept { loop_->request_stop_now(); }

bool FfctlRunner::finished() const noexcept { return loop_->finished(); }

bool FfctlRunner::change_trajectory(const runtime::TrajectorySpec& spec, std::size_t axis) {
  // a raster is a pair of axes, set by the file's [[axis]] tables: neither begun nor broken up
  if (!cfg_.axes.empty() && axis < cfg_.axes.size() && cfg_.axes[axis].trajectory.kind == runtime::TrajectoryKind::raster)
    throw driver::ConfigError("trajectory.kind", std::string("\"") + runtime::trajectory_kind_name(spec.kind) + "\"",
                              "axis " + cfg_.axes[axis].name + " runs half of a raster, a pair of axes' trajectories: it is "
                              "not changed at run time (the other axis would lose its pair; restart ffctl with the new "
                              "trajectories)");
  if (spec.kind == runtime::TrajectoryKind::raster)  // a pair of axes: the file's [[axis]] tables set it
    throw driver::ConfigError("trajectory.kind", "\"raster\"",
                              "a raster is a pair of axes' trajectories, set by the file's [[axis]] tables; it is not "
                              "changed at run time (one axis alone would leave its pair)");
  check_trajectory(spec, axis);
  const std::lock_guard<std::mutex> g(handover_);  // not the loop's: its hand-over stays lock-free
  return loop_->submit_trajectory(axis, runtime::Trajectory(spec));
}

bool FfctlRunner::change_axis_trajectories(const std::vector<std::pair<std::size_t, runtime::TrajectorySpec>>& changes) {
  for (const auto& [axis, spec] : changes) {
    const std::string p = "axis[" + std::to_string(axis) + "].";
    if (axis >= loop_->axis_count())
      throw driver::ConfigError("axis", std::to_string(axis), "the run has " + std::to_string(loop_->axis_count()) + " axes");
    const bool raster_now = spec.kind == runtime::TrajectoryKind::raster;
    const bool raster_was = !cfg_.axes.empty() && cfg_.axes[axis].trajectory.kind == runtime::TrajectoryKind::raster;
    if (raster_now || raster_was)
      throw driver::ConfigError(p + "trajectory.kind", std::string("\"") + runtime::trajectory_kind_name(spec.kind) + "\"",
                                "a raster is a pair of axes' trajectories: it is neither changed nor begun at run time "
                                "(restart ffctl with the new raster)");
    try {
      check_trajectory(spec, axis);
    } catch (const driver::ConfigError& e) {
      const std::string& f = e.field();
      throw e.renamed(f.rfind("axis[", 0) == 0 ? f : p + f);
    }
  }
  const std::lock_guard<std::mutex> g(handover_);  // no LCM command between the check and the hand-over
  for (const auto& [axis, spec] : changes)
    if (loop_->trajectory_pending(axis)) return false;
  for (const auto& [axis, spec] : changes) {
    // the loop takes each at its next sample; none was pending, so none is refused
    if (!loop_->submit_trajectory(axis, runtime::Trajectory(spec))) return false;
  }
  return true;
}

FfctlSummary FfctlRunner::finish() {
  loop_->wait();
  if (pub_) pub_->finish();
  if (drain_.joinable()) {
    drain_stop_.store(true);
    drain_.join();
  }
  finished_ = true;
  FfctlSummary s;
  s.loop = loop_->stats();
  for (const FfctlAxis& a : cfg_.axes) s.axis_names.push_back(a.name);
  if (pub_) s.loop.trace_dropped += pub_->publish_failures();
  s.latency_p50_us = loop_->latency().percentile_us(0.5);
  s.latency_p99_us = loop_->latency().percentile_us(0.99);
  s.latency_p999_us = loop_->latency().percentile_us(0.999);
  s.latency_max_us = loop_->latency().max_us();
  s.compute_p50_us = loop_->compute_time().percentile_us(0.5);
  s.compute_p99_us = loop_->compute_time().percentile_us(0.99);
  s.compute_max_us = loop_->compute_time().max_us();
  s.trace_published = pub_ ? pub_->published() : 0;
  s.trace_discarded = discarded_;
  if (pub_ && loop_->axis_traces()) {
    s.axis_trace_published = pub_->axis_published();
    s.axis_trace_dropped = pub_->axis_dropped();
  }
  s.trace_sink = pub_ ? std::string(cfg_.lcm.url.empty() ? "" : "lcm.url") +
                            (cfg_.lcm.url.empty() || cfg_.lcm.log_file.empty() ? "" : " and ") +
                            (cfg_.lcm.log_file.empty() ? "" : "lcm.log_file")
                      : std::string("none (no lcm.url and no lcm.log_file: the traces were discarded, not published)");
  s.commands_accepted = pub_ ? pub_->commands_accepted() : 0;
  s.commands_rejected = pub_ ? pub_->commands_rejected() : 0;
  s.log_error = pub_ ? pub_->log_error() : std::string();
  s.method = cfg_.method;
  s.backend = cfg_.backend;
  s.realtime = cfg_.loop.realtime;
  s.lock_memory = cfg_.loop.lock_memory;
  s.cpu = cfg_.loop.cpu;
  s.overrun_policy = cfg_.loop.overrun_policy;
  s.preview = comp_->preview_status();
  if (const auto* can = dynamic_cast<const can::CanDriver*>(driver_.get())) {
    s.driver_fault = can::can_fault_name(can->fault());
    s.driver_counters = can::can_counter_list(can->counters());
  }
  if (const auto* nodes = dynamic_cast<const driver::AxesDriver*>(driver_.get())) {
    // a CAN node per axis: the counters summed over the nodes, the first faulted node's
    // fault (named by its axis), and each node's own in axes[].driver
    s.driver_fault = "none";
    for (std::size_t a = 0; a < nodes->axes(); ++a) {
      const auto* node = dynamic_cast<const can::CanDriver*>(&nodes->axis(a));
      if (!node) continue;
      const auto list = can::can_counter_list(node->counters());
      if (s.driver_counters.empty()) {
        s.driver_counters = list;
      } else {
        for (std::size_t k = 0; k < list.size(); ++k) s.driver_counters[k].second += list[k].second;
      }
      s.axis_driver_faults.push_back(can::can_fault_name(node->fault()));
      s.axis_driver_counters.push_back(list);
      if (s.driver_fault == "none" && node->fault() != can::CanFault::none)
        s.driver_fault = std::string(can::can_fault_name(node->fault())) + " (axis " + cfg_.axes[a].name + ")";
    }
  }
  if (const auto* a = dynamic_cast<const daq::AnalogDriver*>(driver_.get())) {
    s.driver_fault = daq::analog_fault_name(a->fault());
    s.driver_counters = daq::analog_counter_list(a->counters());
    for (std::size_t k = 0; k < a->axes(); ++k) {
      const daq::ChannelInfo& o = a->layer().output(k);
      const daq::ChannelInfo& i = a->layer().input(k);
      s.channels.push_back({k, "output", o.device, o.channel, o.scale.step_v(), "V"});
      s.channels.push_back({k, "input", i.device, i.channel, a->input_step_um(k), "um"});
    }
  }
  return s;
}

std::string overrun_note(const FfctlSummary& s) {
  const runtime::LoopStats& st = s.loop;
  if (st.overruns == 0)
    return "no deadline missed: every sample ran within its period";
  const double pct = st.samples ? 100.0 * static_cast<double>(st.overruns) / static_cast<double>(st.samples) : 0.0;
  std::string n = "the loop missed " + std::to_string(st.overruns) + " of " + std::to_string(st.samples) +
                  " deadlines (" + text::number_text(std::round(pct * 100.0) / 100.0) + " %): a sample ended after the next one was due. ";
  if (s.overrun_policy == runtime::OverrunPolicy::skip) {
    n += std::to_string(st.skipped_periods) + " periods were skipped (overrun_policy skip): their set-points were never "
         "commanded, the D/A held the previous command meanwhile, and the error statistics include the samples after "
         "each skip. ";
  } else {
    n += "No set-point was skipped (overrun_policy catch-up): " + std::to_string(st.catch_up_samples) +
         " samples ran back to back, late by up to " + text::number_text(std::round(st.catch_up_max_us * 10.0) / 10.0) + " us. ";
    n += s.backend == BackendKind::sim
             ? "The simulated plant advances one step per sample, not with the clock, so the tracking numbers "
               "(rmse_um, max_error_um) are those of an on-time run; on a real actuator those commands would reach it late. "
             : "The actuator received those commands late, so the tracking numbers include that lateness. ";
  }
  n += s.realtime ? "The loop ran with SCHED_FIFO: the misses are the machine's latency (other load, VM exits, no isolated CPU)."
                  : "The loop ran as an ordinary thread (no --realtime): other work on the machine delays it.";
  return n;
}

std::string realtime_hint(const FfctlSummary& s) {
  if (s.loop.overruns == 0) return {};
  std::string h;
  if (!s.realtime || !s.lock_memory)
    h = "Run in real time with --realtime (loop.realtime and loop.lock_memory: SCHED_FIFO and mlockall), as root or "
        "with the capabilities CAP_SYS_NICE and CAP_IPC_LOCK (sudo setcap cap_sys_nice,cap_ipc_lock+ep build/apps/ffctl). ";
  if (s.cpu < 0)
    h += "Pin the loop to an isolated CPU (boot with isolcpus=3 nohz_full=3, then loop.cpu = 3). ";
  h += "See docs/ffctl.md, \"Running in real time\".";
  return h;
}

nlohmann::json summary_json(const FfctlSummary& s) {
  nlohmann::json j = runtime::loop_stats_json(s.loop);
  if (j.contains("axes"))  // the [[axis]] tables' names beside the per-axis statistics
    for (std::size_t i = 0; i < j["axes"].size(); ++i) {
      if (i < s.axis_names.size()) j["axes"][i]["name"] = s.axis_names[i];
      if (i < s.axis_driver_counters.size()) {  // a device per axis (a CAN node each)
        nlohmann::json d = {{"fault", s.axis_driver_faults[i]}};
        for (const auto& [k, v] : s.axis_driver_counters[i]) d[k] = v;
        j["axes"][i]["driver"] = d;
      }
    }
  j["latency_us"] = {{"p50", s.latency_p50_us}, {"p99", s.latency_p99_us}, {"p999", s.latency_p999_us}, {"max", s.latency_max_us}};
  j["compute_us"] = {{"p50", s.compute_p50_us}, {"p99", s.compute_p99_us}, {"max", s.compute_max_us}};
  j["trace_published"] = s.trace_published;
  j["trace_discarded"] = s.trace_discarded;
  j["trace_sink"] = s.trace_sink;
  if (j.contains("axes") && s.trace_sink.rfind("none", 0) != 0) {
    j["axis_trace_published"] = s.axis_trace_published;
    j["axis_trace_dropped"] = s.axis_trace_dropped;
  }
  j["commands_accepted"] = s.commands_accepted;
  j["commands_rejected"] = s.commands_rejected;
  if (!s.log_error.empty()) j["log_error"] = s.log_error;
  j["method"] = method_name(s.method);
  j["overrun_note"] = overrun_note(s);
  if (s.loop.overruns > 0) j["realtime_hint"] = realtime_hint(s);
  if (s.method == Method::preview) j["preview"] = io::preview_json(s.preview);
  j["backend"] = backend_kind_name(s.backend);
  if (!s.driver_counters.empty()) {
    nlohmann::json d = {{"fault", s.driver_fault}};
    for (const auto& [k, v] : s.driver_counters) d[k] = v;
    j["driver"] = d;
  }
  if (!s.channels.empty()) {
    nlohmann::json ch = nlohmann::json::array();
    for (const FfctlSummary::Channel& c : s.channels)
      ch.push_back({{"axis", c.axis}, {"direction", c.direction}, {"device", c.device}, {"channel", c.channel},
                    {"step", c.step}, {"unit", c.unit}});
    j["channels"] = ch;
  }
  return j;
}

namespace {

void key_paths(const nlohmann::json& j, const std::string& prefix, std::vector<std::string>& out) {
  if (j.is_object()) {
    for (const auto& [k, v] : j.items()) key_paths(v, prefix.empty() ? k : prefix + "." + k, out);
  } else if (j.is_array() && !j.empty() && j.front().is_object()) {
    key_paths(j.front(), prefix + "[]", out);
  } else {
    out.push_back(prefix);
  }
}

}  // namespace

std::vector<std::string> summary_keys() {
  // A summary with every optional part present: a fault event, a hold, two axes, the preview
  // counters and the CAN driver's counters.
  FfctlSummary s;
  s.loop.faults = 1;
  s.loop.cpu_dma_latency_warning = "refused";
  s.loop.holds = 1;  // a step trajectory
  s.loop.overruns = 1;  // realtime_hint
  s.loop.axes.resize(2);  // a multi-axis loop (the per-axis statistics) from [[axis]] tables
  s.axis_names = {"x", "y"};
  s.axis_driver_faults = {"none", "none"};  // a CAN node per axis
  s.axis_driver_counters = {can::can_counter_list(can::CanCounters{}), can::can_counter_list(can::CanCounters{})};
  s.method = Method::preview;
  s.driver_counters = can::can_counter_list(can::CanCounters{});
  for (const auto& kv : daq::analog_counter_list(daq::AnalogCounters{})) s.driver_counters.push_back(kv);  // the IIO backend's
  s.channels.push_back({0, "output", "pihyst-dac", "voltage0", 10.0 / 65535, "V"});
  s.log_error = "lcm.log_file";
  std::vector<std::string> keys;
  key_paths(summary_json(s), "", keys);
  std::sort(keys.begin(), keys.end());
  return keys;
}

}  // namespace pihyst::ffctl
