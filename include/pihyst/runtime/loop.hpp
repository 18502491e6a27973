#pragma once
// The real-time control loop (the feed-forward inverse, and beside it feedback and learning:
// hence ControlLoop, once FeedforwardLoop): a periodic thread to absolute deadlines
// (clock_nanosleep, CLOCK_MONOTONIC, TIMER_ABSTIME) that reads the sensor, evaluates
// the set-point one period ahead, runs the inverse compensator, applies the safety
// limits and writes the D/A, then hands a trace record to an SPSC ring.
//
// ControlLoop is the shell (as ros2_control separates hardware from
// controllers): the thread, the deadlines and overrun policy, the state machine (arm,
// disarm, stop, fault latching), the driver's read and write, the trace ring and the
// latency histograms. What one axis computes - set-point history, ILC, PID and notches,
// compensator, safety limits, error statistics - is its AxisPipeline (axis_pipeline.hpp);
// the shell holds up to max_axes of them and steps each once per sample: it reads every
// axis at once (IoDriver::read_all), checks each axis's reading, asks each pipeline for
// its command, and writes every axis at once (IoDriver::write_all). A fault on any axis
// latches the loop, and in that same sample every axis writes its own safe output; a stop
// ramps every axis to its own safe output. Each axis has its own compensator, control,
// safety limits and trajectory (AxisSetup).
//
// After start() the loop thread allocates nothing, takes no lock, does no I/O or
// logging and never blocks except in clock_nanosleep. Other threads talk to it through
// atomics only: stop/arm/disarm requests, a double-buffered trajectory hand-over, and
// counters. A fault (non-finite set-point or reading, sensor time-out, driver error,
// D/A readback mismatch, non-finite command) latches and writes the safe output in
// the same period it is detected; a stop request ramps to the safe output first.
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <iterator>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "pihyst/coupling_matrix.hpp"
#include "pihyst/driver/config_error.hpp"
#include "pihyst/driver/driver.hpp"
#include "pihyst/runtime/axis_pipeline.hpp"
#include "pihyst/runtime/axis_trace.hpp"
#include "pihyst/runtime/control_config.hpp"
#include "pihyst/runtime/histogram.hpp"
#include "pihyst/runtime/hold_drift.hpp"
#include "pihyst/runtime/loop_state.hpp"
#include "pihyst/runtime/rt_compensator.hpp"
#include "pihyst/runtime/safety_limits.hpp"
#include "pihyst/runtime/spsc_ring.hpp"
#include "pihyst/runtime/trace_flags.hpp"
#include "pihyst/runtime/trajectory.hpp"

namespace pihyst::runtime {

// What the loop does after a sample finished past the next deadline.
enum class OverrunPolicy : std::uint8_t {
  catch_up,  // run the missed periods back to back (every set-point is commanded; the plant
             // sees them late). The simulated plant advances per sample, so runs stay
             // deterministic.
  skip,      // realign to the next deadline still ahead; the missed periods are skipped
             // (their set-points never commanded, the D/A holds) and counted.
};
const char* overrun_policy_name(OverrunPolicy p) noexcept;

struct LoopConfig {
  double rate_hz = 10000.0;
  OverrunPolicy overrun_policy = OverrunPolicy::catch_up;
  // false: no clock at all; deadlines are simulated time (t0 + k period) and a full trace
  // ring waits for its consumer instead of dropping. For off-line runs on the simulated
  // plant (pihyst repro table2); never for hardware.
  bool paced = true;
  bool realtime = false;        // SCHED_FIFO
  int priority = 50;
  bool lock_memory = false;     // mlockall(MCL_CURRENT | MCL_FUTURE)
  int cpu = -1;                 // CPU affinity, -1: any
  // /dev/cpu_dma_latency held at this many µs for the run (as cyclictest does): keeps the
  // idle governor out of deep C-states / HLT between samples. -1: off; the default
  // (cpu_dma_latency_auto) is 0 with realtime = true and off otherwise.
  static constexpr int cpu_dma_latency_auto = -2;
  int cpu_dma_latency_us = cpu_dma_latency_auto;
  // A refused /dev/cpu_dma_latency (no permission, no such device): start() throws when
  // true; otherwise the run goes on and LoopStats::cpu_dma_latency_warning says why.
  bool cpu_dma_latency_required = false;
  // The value start() writes: cpu_dma_latency_us resolved against realtime (-1: off).
  int effective_cpu_dma_latency_us() const noexcept {
    return cpu_dma_latency_us == cpu_dma_latency_auto ? (realtime ? 0 : -1) : cpu_dma_latency_us;
  }
  bool start_armed = true;
  std::size_t ring_capacity = 65536;  // trace records (power of two)
  std::uint64_t max_samples = 0;      // samples before an automatic stop request, 0: none
  SafetyConfig safety{};
  ControlConfig control{};  // feedback and learning beside the inverse (docs/feedback.md)
  // Throws ConfigError (config_error.hpp) naming the field ("loop.*", "safety.*",
  // "control.*", "ilc.*") and value.
  void validate(const driver::OutputRange& driver_range) const;
};

// How the last stop ended (LoopStats::stop_end).
enum class StopEnd : std::uint8_t {
  none,             // not stopped (yet), or stopped from a fault
  ramp,             // the ramp reached the safe output
  max_stop_s,       // safety.max_stop_s elapsed: safe output written, driver output disabled
  second_request,   // request_stop_now() (ffctl: a second SIGINT/SIGTERM): safe output at once
};
const char* stop_end_name(StopEnd e) noexcept;

struct TraceSample {
  std::int64_t index = 0;
  std::int64_t t_ns = 0;   // nominal sample time (CLOCK_MONOTONIC)
  double desired_um = 0;
  double command_v = 0;
  double measured_um = 0;  // NaN: no valid reading
  double model_um = 0;
  double error_um = 0;     // NaN: no valid reading
  std::uint32_t flags = 0;
};

struct FaultEvent {
  FaultCode code = FaultCode::none;
  std::int64_t sample = 0;
  std::int32_t axis = -1;  // the axis whose reading or command raised it; -1: every axis (the D/A write)
};

// What a run of the loop did; loop_stats_json() (stats_json.hpp) is its one JSON form.
struct LoopStats {  // valid after wait(); the counters also while running
  std::uint64_t samples = 0;
  std::uint64_t overruns = 0;
  // (the error statistics, limit counters, control and holds below are axis 0's; `axes`
  // holds every axis's, axis 0 included)
  std::uint64_t skipped_periods = 0;  // OverrunPolicy::skip
  std::uint64_t faults = 0;
  std::uint64_t trace_dropped = 0;
  std::uint64_t tracking_samples = 0;  // error statistics are over these
  double rmse_um = 0.0;
  double max_error_um = 0.0;
  std::uint64_t slew_limited = 0;
  std::uint64_t clamped = 0;
  std::uint64_t weights_held = 0;  // rate-dependent: samples that kept the last invertible weights
  std::uint64_t rate_beyond_range = 0;  // rate-dependent: samples beyond the law's range (math.md §5.7)
  std::array<FaultEvent, 16> fault_events{};  // the first 16
  LoopState final_state = LoopState::stopped;
  StopEnd stop_end = StopEnd::none;
  std::uint64_t stop_samples = 0;  // samples from the stop request to the stopped state
  double period_s = 0.0;  // the loop period (fault event times are sample * period_s)
  // Catch-up samples (OverrunPolicy::catch_up: run because an earlier sample overran
  // past their deadline). Their lateness is counted here, not in the wake-up latency.
  std::uint64_t catch_up_samples = 0;
  double catch_up_max_us = 0.0;
  int cpu_dma_latency_us = -1;          // the value held on /dev/cpu_dma_latency, -1: none
  std::string cpu_dma_latency_warning;  // why it is not held when it was asked for
  ControlStats control{};
  // Step trajectories: per hold, the error's change from 10 ms after the step to the end
  // of the hold (hold_drift.hpp; NaN: the hold was too short or not reached).
  std::size_t holds = 0;
  std::array<double, HoldDrift::capacity> hold_drift_um{};
  std::vector<AxisStats> axes;  // one per axis, after wait()
  std::size_t recorded_fault_events() const noexcept {
    return faults < fault_events.size() ? static_cast<std::size_t>(faults) : fault_events.size();
  }
};

// One axis of a multi-axis loop: its compensator (outliving the loop), control, safety limits
// and first trajectory.
struct AxisSetup {
  RtCompensator& comp;
  ControlConfig control{};
  SafetyConfig safety{};
  Trajectory trajectory;
};

class ControlLoop {
 public:
  // The loop's capacity in axes (an XY(Z) stage, PI's E-727 drives up to 4).
  static constexpr std::size_t max_axes = max_loop_axes;
  // The per-axis trace ring's size: ring_capacity, at most this many records (216 bytes
  // each with 4 axes: 14 MB), so that a large ring_capacity does not take gigabytes.
  static constexpr std::size_t max_axis_trace_records = 65536;

  // One axis: cfg.safety and cfg.control are its limits and control. The driver and
  // compensator must outlive the loop.
  ControlLoop(LoopConfig cfg, driver::IoDriver& driver, RtCompensator& comp, Trajectory initial);
  // A axes (1 <= A <= max_axes, and A = driver.axes()), each with its own compensator,
  // control, safety limits (against driver.axis_output_range(a)) and trajectory; cfg.safety
  // and cfg.control are not used (axis 0's take their place). The stop bound of the loop is
  // the shortest safety.max_stop_s. Throws ConfigError naming "axes" (the count, with the
  // capacity or the driver's count), or, when A > 1, the axis's field as "axis[a].safety.*".
  // coupling: the stage's K (A x A, row-major; empty: none). With it the shell decouples
  // the set-points before the pipelines (math.md §9.2): each sample every axis's next
  // set-point z_i, then w = K⁻¹ z, and axis i's inverse aims at w_i (its feedback and ILC
  // act on its own error, in the sensor's coordinates). Throws ConfigError naming
  // "coupling.matrix" (coupling_matrix.hpp), or "compensator.method" for the preview
  // inverse (which plans from one axis's own next extremum, not a decoupled one).
  ControlLoop(LoopConfig cfg, driver::IoDriver& driver, std::vector<AxisSetup> axes,
                  std::vector<double> coupling = {});
  ~ControlLoop();
  ControlLoop(const ControlLoop&) = delete;
  ControlLoop& operator=(const ControlLoop&) = delete;

  // Configures and activates the driver, starts the thread, applies SCHED_FIFO /
  // mlockall / affinity in it and returns once it runs. Throws std::runtime_error
  // (with the errno text) if any of those fails.
  void start();
  void request_stop() noexcept;  // ramp to safe output, then the thread ends
  // Ends a stop (or the run) at once: the next sample writes the safe output and the
  // thread ends; what a second SIGINT/SIGTERM does.
  void request_stop_now() noexcept;
  void wait();                   // joins; deactivates the driver
  bool finished() const noexcept { return state_.load(std::memory_order_acquire) == LoopState::stopped; }
  // A stop was asked for (request_stop, or loop.max_samples reached): the loop ramps to the
  // safe output or has stopped; it takes no more commands.
  bool stop_requested() const noexcept { return stop_request_.load(std::memory_order_acquire); }

  // Non-real-time side, one thread at a time.
  void arm() noexcept { arm_request_.store(true, std::memory_order_release); }
  void disarm() noexcept { disarm_request_.store(true, std::memory_order_release); }
  // Double-buffered hand-over: false while the previous hand-over is still pending.
  // Per axis (each switches on its own; the one-axis forms are axis 0's); throws
  // std::out_of_range for an axis the loop does not have.
  [[nodiscard]] bool submit_trajectory(Trajectory&& next) { return submit_trajectory(0, std::move(next)); }
  [[nodiscard]] bool submit_trajectory(std::size_t axis, Trajectory&& next);
  bool trajectory_pending() const noexcept { return trajectory_pending(0); }
  bool trajectory_pending(std::size_t axis) const noexcept;

  SpscRing<TraceSample>& traces() noexcept { return ring_; }  // axis 0 (and the loop's flags)
  // More than one axis: every axis's values, one record per sample (lcm.ring_capacity of
  // them); null with one axis. It never holds the loop up (unpaced runs too): a full ring
  // drops the record, counted in axis_trace_dropped().
  SpscRing<AxisTraceRecord>* axis_traces() noexcept { return axis_ring_.get(); }
  std::uint64_t axis_trace_dropped() const noexcept { return axis_dropped_.load(std::memory_order_relaxed); }
  LoopState state() const noexcept { return state_.load(std::memory_order_acquire); }
  std::uint64_t samples() const noexcept { return samples_.load(std::memory_order_relaxed); }
  std::uint64_t overruns() const noexcept { return overruns_.load(std::memory_order_relaxed); }
  std::uint64_t skipped_periods() const noexcept { return skipped_.load(std::memory_order_relaxed); }
  std::uint64_t faults() const noexcept { return faults_.load(std::memory_order_relaxed); }
  std::uint64_t trace_dropped() const noexcept { return dropped_.load(std::memory_order_relaxed); }
  FaultCode last_fault() const noexcept { return last_fault_.load(std::memory_order_relaxed); }
  const LatencyHistogram& latency() const noexcept { return latency_; }
  const LatencyHistogram& compute_time() const noexcept { return compute_; }
  const LatencyHistogram& catch_up() const noexcept { return catch_up_; }
  double period_s() const noexcept { return period_s_; }
  LoopStats stats() const;  // after wait(): everything; before: counters (and control) only
  ControlStats control_stats() const noexcept;  // live (atomics), any thread
  // The per-axis pipelines (axis_count() of them; their stats() after wait()).
  std::size_t axis_count() const noexcept { return axis_count_; }
  const AxisPipeline& axis(std::size_t i) const noexcept { return *axes_[i]; }

 private:
  void run() noexcept;
  void iterate(std::int64_t deadline_ns, std::int64_t wake_ns) noexcept;
  void raise(FaultCode c, int axis = -1) noexcept;
  void hold_dma_latency();
  void release_dma_latency() noexcept;

  LoopConfig cfg_;
  driver::IoDriver& driver_;
  double period_s_;
  std::int64_t period_ns_;
  SpscRing<TraceSample> ring_;
  std::unique_ptr<SpscRing<AxisTraceRecord>> axis_ring_;  // A > 1
  std::atomic<std::uint64_t> axis_dropped_{0};
  std::array<std::array<Trajectory, 2>, max_axes> traj_;  // per axis, double-buffered
  std::array<std::atomic<int>, max_axes> traj_active_{};     // written by the loop
  std::array<std::atomic<int>, max_axes> traj_requested_{};  // written by submit_trajectory
  std::thread thread_;
  std::atomic<int> setup_{0};  // 0 pending, 1 ok, -1 failed
  std::string setup_error_;
  std::atomic<bool> stop_request_{false}, stop_now_request_{false}, arm_request_{false}, disarm_request_{false};
  std::atomic<LoopState> state_{LoopState::stopped};
  std::atomic<std::uint64_t> samples_{0}, overruns_{0}, skipped_{0}, faults_{0}, dropped_{0};
  std::atomic<FaultCode> last_fault_{FaultCode::none};
  LatencyHistogram latency_, compute_, catch_up_;
  int dma_fd_ = -1;  // /dev/cpu_dma_latency, held from start() to wait()
  int dma_held_us_ = -1;
  std::string dma_warning_;

  std::array<std::unique_ptr<AxisPipeline>, max_axes> axes_{};
  CouplingMatrix<double, max_axes> decoupling_{};  // K (identity: no decoupling stage)
  std::size_t axis_count_ = 0;
  std::array<std::int64_t, max_axes> sensor_timeout_ns_{};  // per axis's safety.sensor_timeout_s

  // loop-thread state
  std::int64_t index_ = 0;
  std::array<std::int64_t, max_axes> traj_start_index_{};
  std::array<std::int64_t, max_axes> last_good_reading_ns_{};
  LoopState cur_state_ = LoopState::stopped;
  std::uint32_t cur_flags_ = 0;
  bool output_disabled_ = false;
  std::int64_t stop_start_index_ = -1;  // sample of the stop request, -1: none
  std::int64_t max_stop_samples_ = 0;   // safety.max_stop_s in samples
  StopEnd stop_end_ = StopEnd::none;
  std::uint32_t pending_flags_ = 0;
  std::array<FaultEvent, 16> events_{};
};

}  // namespace pihyst::runtime
