#pragma once
// ffctl's engine, usable in-process (tests, tools): builds the driver, the compensator,
// the trajectory, the loop and the trace publisher from an FfctlConfig, runs them and
// returns the summary. The program (apps/ffctl) adds the command line and signals.
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "pihyst/driver/stop_token.hpp"
#include "pihyst/ffctl/ffctl_config.hpp"

namespace pihyst::ffctl {

// What an ffctl run did: the loop's statistics and what the rest of the engine adds.
// summary_json() is its one JSON form (ffctl --summary json).
struct FfctlSummary {
  runtime::LoopStats loop;  // its trace_dropped also counts records the publisher failed to send
  std::vector<std::string> axis_names;  // [[axis]] names, in loop.axes's order (empty: one-axis file)
  double latency_p50_us = 0, latency_p99_us = 0, latency_p999_us = 0, latency_max_us = 0;
  double compute_p50_us = 0, compute_p99_us = 0, compute_max_us = 0;
  std::uint64_t trace_published = 0;
  // Without a sink (no lcm.url, no lcm.log_file) every trace is discarded:
  // published + dropped + discarded = samples always.
  std::uint64_t trace_discarded = 0;
  std::string trace_sink;  // "lcm.url", "lcm.log_file", both, or "none (...)"
  // A loop of more than one axis with a sink: the per-axis records (axis_trace_batch_t)
  // published, and lost (the loop's full per-axis ring, or a failed send).
  std::uint64_t axis_trace_published = 0, axis_trace_dropped = 0;
  std::uint64_t commands_accepted = 0, commands_rejected = 0;
  Method method = Method::singularity_free;
  PreviewStatus preview{};  // Method::preview: what the preview mapping could not follow
  // Backend counters (the CAN driver's; empty for the simulated plant) and its latched fault.
  std::vector<std::pair<std::string, std::uint64_t>> driver_counters;
  std::string driver_fault;
  // A CAN node per axis ([[axis]] tables, backend.kind = "can"): each node's fault and
  // counters (summary axes[].driver; driver_counters above are their sums).
  std::vector<std::string> axis_driver_faults;
  std::vector<std::vector<std::pair<std::string, std::uint64_t>>> axis_driver_counters;
  // The analog channels of a DAQ backend (backend.kind = "iio"): summary "channels".
  struct Channel {
    std::size_t axis = 0;
    std::string direction;  // "output" (D/A) or "input" (A/D)
    std::string device, channel;
    double step = 0;        // one code: V for an output, um for an input
    std::string unit;       // "V" or "um"
  };
  std::vector<Channel> channels;
  // Why lcm.log_file is not complete ("" when it is, or when there is none): the run went
  // on, the log stopped there, an existing file at the path is left as it was.
  std::string log_error;
  // What the notes below need to know about the run (set by FfctlRunner::finish).
  BackendKind backend = BackendKind::sim;
  bool realtime = false;     // loop.realtime (SCHED_FIFO)
  bool lock_memory = false;  // loop.lock_memory (mlockall)
  int cpu = -1;              // loop.cpu
  runtime::OverrunPolicy overrun_policy = runtime::OverrunPolicy::catch_up;
};

// What the run's overruns mean for it, in one sentence or two (summary key overrun_note,
// also on ffctl's stderr): none missed; or how many deadlines were missed, the worst
// catch-up, whether set-points were delayed (catch-up) or skipped (skip), and whether the
// tracking numbers still hold (the simulated plant advances per sample; a device does not).
std::string overrun_note(const FfctlSummary& s);
// How to run the loop in real time (summary key realtime_hint; "" when the run had no
// overrun): --realtime, the capabilities it needs, an isolated CPU, the docs section.
std::string realtime_hint(const FfctlSummary& s);

// Refuses (ConfigError) a trajectory whose set-points leave the model's reachable
// displacement (its major loop) by more than 10 % of that range's span: the compensator
// clamps and counts set-points within the margin; beyond it the run would track nothing.
void check_trajectory_reachable(const runtime::TrajectorySpec& spec, const io::ModelFile& model, const std::string& model_path);

// loop_stats_json() plus latency_us {p50, p99, p999, max}, compute_us {p50, p99, max},
// trace_published, commands_accepted/_rejected, method, preview {...} (Method::preview)
// backend (its kind), driver {fault, counters...} (the CAN and IIO backends), channels[]
// {axis, direction, device, channel, step, unit} (the IIO backend: each channel's quantisation
// step) and axes[].name from an [[axis]] file.
nlohmann::json summary_json(const FfctlSummary& s);
// Every key summary_json() can write, as paths ("latency_us.p50", "fault_events[].code"),
// sorted (`ffctl --list-summary-keys`; docs/ffctl.md is checked against it).
std::vector<std::string> summary_keys();

class FfctlRunner {
 public:
  // Throws io::InputError / std::runtime_error on a configuration the parts refuse.
  // `stop` (optional; it must outlive the runner) ends every waiting or retrying phase
  // before the loop runs (the CAN connect retries, start()) with driver::StopRequested.
  explicit FfctlRunner(FfctlConfig cfg, const driver::StopToken* stop = nullptr);
  ~FfctlRunner();

  // Throws driver::StopRequested when `stop` was requested before the loop ran.
  void start();
  void request_stop() noexcept;
  void request_stop_now() noexcept;  // a second SIGINT/SIGTERM: safe output at once
  bool finished() const noexcept;
  // The one check of a trajectory for this run, whatever its source (the configuration
  // file, SIGHUP, an LCM command): its own bounds, its sampling at loop.rate_hz, the ILC's
  // period, and the model's reachable range (check_trajectory_reachable). Throws ConfigError.
  // `axis`: which axis (0 in a one-axis file; an [[axis]] file checks against that axis's
  // model and ILC; std::out_of_range beyond the axes).
  void check_trajectory(const runtime::TrajectorySpec& spec, std::size_t axis = 0) const;
  // SIGHUP / LCM command path: check_trajectory, then the hand-over to that axis; false
  // while a previous hand-over is pending. A raster is refused (a pair of axes).
  [[nodiscard]] bool change_trajectory(const runtime::TrajectorySpec& spec, std::size_t axis = 0);
  // SIGHUP with [[axis]] tables: new trajectories for some axes (axis index, spec), handed
  // over together: every one is checked (change_trajectory's checks, a raster refused) before
  // any is handed over, and none is while an earlier hand-over of one of them is pending
  // (false). Throws ConfigError naming "axis[i].trajectory.*" on a refusal.
  [[nodiscard]] bool change_axis_trajectories(const std::vector<std::pair<std::size_t, runtime::TrajectorySpec>>& changes);
  // Waits for the loop to stop (after request_stop or the sample limit), flushes the
  // traces, closes the log and returns the summary.
  FfctlSummary finish();

  const FfctlConfig& config() const noexcept { return cfg_; }
  runtime::ControlLoop& loop() noexcept { return *loop_; }
  lcm::TracePublisher* publisher() noexcept { return pub_.get(); }
  driver::IoDriver& driver() noexcept { return *driver_; }

 private:
  std::unique_ptr<driver::IoDriver> make_one_axis_driver() const;
  void check_decoupled_reachable() const;  // [coupling]: every axis's w = K⁻¹ z reachable
  void discard_traces();

  FfctlConfig cfg_;
  const driver::StopToken* stop_ = nullptr;
  std::unique_ptr<driver::IoDriver> driver_;
  std::unique_ptr<runtime::RtCompensator> comp_;  // axis 0's
  std::vector<std::unique_ptr<runtime::RtCompensator>> other_comps_;  // [[axis]] tables: axes 1..
  std::unique_ptr<runtime::ControlLoop> loop_;
  std::unique_ptr<lcm::TracePublisher> pub_;
  std::mutex handover_;  // the SIGHUP (main) and LCM (publisher) threads hand trajectories over one at a time
  std::thread drain_;  // without LCM: empties the ring
  std::atomic<bool> drain_stop_{false};
  std::uint64_t discarded_ = 0;  // written by the drain thread, read after join
  bool finished_ = false;
};

}  // namespace pihyst::ffctl
