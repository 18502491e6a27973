#pragma once
// One axis of the loop (the loop is a shell around per-axis pipelines, as
// ros2_control separates hardware, controllers and limits). The pipeline owns what one
// axis computes from its set-points and its reading: the set-point history, the learnt
// correction (ILC), the feedback path (PID, notches, low-pass), the inverse compensator,
// the safety limits (slew, stop ramp, clamp) and the axis's error statistics. The shell
// (ControlLoop) owns the thread, the deadlines, the state machine, the driver and the
// trace; each sample it calls, per axis,
//   command(): the command for the next period, from the state the shell decided;
//   record():  after the D/A, what was written, into the statistics.
// Both are noexcept and allocate nothing (the ILC's storage is allocated at construction).
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>

#include "pihyst/control/biquad.hpp"
#include "pihyst/control/ilc.hpp"
#include "pihyst/runtime/control_config.hpp"
#include "pihyst/runtime/feedback_path.hpp"
#include "pihyst/runtime/hold_drift.hpp"
#include "pihyst/runtime/loop_state.hpp"
#include "pihyst/runtime/rt_compensator.hpp"
#include "pihyst/runtime/safety_limits.hpp"
#include "pihyst/runtime/trace_flags.hpp"
#include "pihyst/runtime/trajectory.hpp"

namespace pihyst::runtime {

// How many pipelines one loop holds at most (ControlLoop::max_axes).
inline constexpr std::size_t max_loop_axes = 4;

// The feedback path and the learning as they stand (LoopStats::control, the LCM status).
struct ControlStats {
  ControlMode mode = ControlMode::feedforward;
  ControlInject inject = ControlInject::displacement;
  double feedback_output = 0.0;  // the filtered PID output of the last sample (um or V, as injected)
  double integrator = 0.0;       // the PID's integral term
  bool ilc_enabled = false;
  std::uint64_t ilc_iterations = 0;  // periods learnt over
  double ilc_period_rms_um = 0.0;    // rms error of the last period
  control::IlcState ilc_state = control::IlcState::idle;
  std::uint64_t ilc_holds = 0;       // times learning was paused (fault, growing rms)
};

// One axis's error statistics over its tracking samples, and its limit counters.
struct AxisStats {
  std::uint64_t tracking_samples = 0;
  double rmse_um = 0.0;
  double max_error_um = 0.0;
  std::uint64_t slew_limited = 0;
  std::uint64_t clamped = 0;
  std::uint64_t weights_held = 0;  // rate-dependent: samples that kept the last invertible weights
  std::uint64_t rate_beyond_range = 0;  // rate-dependent: samples beyond the law's range (math.md §5.7)
  std::size_t holds = 0;           // step trajectories (hold_drift.hpp)
  std::array<double, HoldDrift::capacity> hold_drift_um{};
  ControlStats control{};          // the feedback path and the learning (ILC state)
};

// What the shell tells an axis about this sample.
struct AxisSample {
  std::int64_t index = 0;       // the sample
  std::int64_t traj_start = 0;  // the sample the trajectory (re)started at
  LoopState state = LoopState::running;  // after the requests and the sensor checks
  double measured_um = 0.0;     // NaN: no valid fresh reading
  bool reading_lags = false;    // the reading answers an older command (not tracking)
  // Stopping: the stop ends in this sample (a second request, or safety.max_stop_s), so a
  // ramp that has not reached the safe output is cut to it.
  bool stop_cut_due = false;
};

// What the axis answers (the trace fields are the shell's TraceSample's).
struct AxisCommand {
  double desired_um = 0.0;  // the set-point the previous command aimed at (now)
  double command_v = 0.0;   // for the D/A: limited, clamped, the safe output when faulted
  double model_um = 0.0;    // the compensator's model output for the previous command
  double error_um = 0.0;    // reading - the set-point it answers (record() fills it)
  std::uint32_t flags = 0;  // this axis's TraceFlag bits
  FaultCode fault = FaultCode::none;  // the first fault this axis raised in this sample
  bool reached_safe = false;  // stopping or disarmed: the command is the safe output
  bool stop_cut = false;      // the stop ramp was cut to the safe output in this sample
};

class AxisPipeline {
 public:
  // Validates the control configuration against the compensator and designs the filters
  // (throws ConfigError naming "control.*" / "ilc.*"). The compensator must outlive it.
  AxisPipeline(const ControlConfig& control, const SafetyConfig& safety, double rate_hz, double period_s,
               RtCompensator& comp);
  AxisPipeline(const AxisPipeline&) = delete;
  AxisPipeline& operator=(const AxisPipeline&) = delete;

  // Before the first sample: the D/A holds the safe output.
  void begin() noexcept { command_v_ = limits_.safe_output_v(); }
  // Armed again (after a disarm or fault): the trajectory restarts, the compensator and the
  // feedback start afresh (bumpless, at the first valid reading), the learnt correction stays.
  void on_arm() noexcept;
  // Another trajectory: the learnt correction no longer fits.
  void on_trajectory_switch() noexcept;

  // The command in two steps, so that a shell can decouple the axes between them
  // (math.md §9.2): setpoints() evaluates this sample's set-points and returns the next
  // one, z_next; command(in, w_next) computes the command with the inverse aiming at
  // w_next (z_next itself, or the decoupled w = K⁻¹ z of every axis's z_next).
  double setpoints(const AxisSample& in, Trajectory& traj) noexcept;
  AxisCommand command(const AxisSample& in, double w_next) noexcept;
  AxisCommand command(const AxisSample& in, Trajectory& traj) noexcept { return command(in, setpoints(in, traj)); }
  // After the D/A: `written` is what the D/A holds now (the safe output after a write error),
  // `state` the loop's state at the end of the sample. Fills out.error_um and trace_tracking.
  void record(const AxisSample& in, LoopState state, double written, const Trajectory& traj,
              AxisCommand& out) noexcept;

  double last_command_v() const noexcept { return command_v_; }
  double safe_output_v() const noexcept { return limits_.safe_output_v(); }
  const SafetyLimits& limits() const noexcept { return limits_; }
  const ControlConfig& control() const noexcept { return cc_; }
  AxisStats stats() const noexcept;             // the loop thread, or after it ended
  ControlStats control_stats() const noexcept;  // live (atomics), any thread

 private:
  double feedback(const AxisSample& in, bool reading_valid, double r) noexcept;

  ControlConfig cc_;
  SafetyLimits limits_;
  RtCompensator& comp_;
  double period_s_;

  // set-points: desired_hist_[i % 16] is sample i's; sat_hist_[i % 16] whether the command
  // that aimed at it was clamped (the ILC does not learn further into a clamp, as the PID
  // does not integrate into one)
  static constexpr std::size_t desired_history = 16;  // > the largest sensor delay + 1
  std::array<double, desired_history> desired_hist_{};
  std::array<control::Saturation, desired_history> sat_hist_{};
  double desired_next_ = 0.0;
  double desired_ = 0.0;  // setpoints(): now, and the next set-point
  Setpoint next_{};
  double desired_answered_ = 0.0;  // the set-point this sample's reading answers
  bool have_next_ = false;
  control::Saturation last_saturation_ = control::Saturation::none;

  FeedbackPath fb_;
  bool fb_armed_ = false;
  std::unique_ptr<control::Ilc<double, max_ilc_period>> ilc_;  // null: ILC off
  std::array<control::Biquad<double>, NotchSet::max_notches> ilc_notch_{};  // ilc.error_notch
  std::size_t ilc_notches_ = 0;

  double command_v_ = 0.0;  // what the D/A holds
  double model_um_ = 0.0, model_next_ = 0.0;
  int running_samples_ = 0;  // consecutive running samples (saturates)

  double sum_sq_ = 0.0, max_err_ = 0.0;
  std::uint64_t tracking_ = 0, slew_limited_ = 0, clamped_ = 0, weights_held_ = 0, rate_beyond_range_ = 0;
  HoldDrift hold_drift_;

  std::atomic<double> fb_output_{0.0}, fb_integrator_{0.0}, ilc_rms_{0.0};
  std::atomic<std::uint64_t> ilc_iterations_{0}, ilc_holds_{0};
  std::atomic<control::IlcState> ilc_state_{control::IlcState::idle};
};

}  // namespace pihyst::runtime
