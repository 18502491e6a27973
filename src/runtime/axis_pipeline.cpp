#include "pihyst/runtime/axis_pipeline.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "pihyst/driver/config_error.hpp"

namespace pihyst::runtime {

AxisPipeline::AxisPipeline(const ControlConfig& cc, const SafetyConfig& safety, double rate_hz, double period_s,
                           RtCompensator& comp)
    : cc_(cc), limits_(safety, period_s), comp_(comp), period_s_(period_s) {
  if ((cc.feedback() || cc.ilc.enabled) && comp_.method() == Method::preview)
    throw driver::ConfigError(cc.feedback() ? "control.mode" : "ilc.enabled",
                              cc.feedback() ? std::string("\"") + control_mode_name(cc.mode) + "\"" : std::string("true"),
                              "the preview inverse plans its reversals from the set-points it previews; a correction added "
                              "to them breaks that: use compensator.method = \"singularity-free\" or \"classical\"");
  fb_.configure(cc, rate_hz, period_s);
  for (std::size_t i = 0; i < fb_.notches(); ++i) ilc_notch_[i].set(fb_.notch_coefficients(i));
  ilc_notches_ = cc.ilc.enabled && cc.ilc.error_notch ? fb_.notches() : 0;
  if (cc.ilc.enabled) {
    ilc_ = std::make_unique<control::Ilc<double, max_ilc_period>>();
    if (Error e = ilc_->configure(cc.ilc_options(rate_hz))) throw driver::ConfigError::from(e);
  }
  command_v_ = limits_.safe_output_v();
}

void AxisPipeline::on_arm() noexcept {
  comp_.reset();
  hold_drift_.reset();
  have_next_ = false;
  fb_armed_ = false;           // presets at the first valid reading (bumpless)
  if (ilc_) ilc_->resume();    // same trajectory, restarted: the correction still fits
}

void AxisPipeline::on_trajectory_switch() noexcept {
  hold_drift_.reset();
  if (ilc_) ilc_->reset();  // a correction learnt on another trajectory does not fit
}

double AxisPipeline::feedback(const AxisSample& in, bool reading_valid, double r) noexcept {
  if (!fb_armed_ && reading_valid) {
    // bumpless: the feedback output continues from what is applied now (the command itself
    // when the PID alone drives the D/A, else no correction)
    fb_.arm(cc_.mode == ControlMode::feedback ? command_v_ : 0.0, r, in.measured_um);
    last_saturation_ = control::Saturation::none;
    fb_armed_ = true;
  }
  if (fb_armed_) return fb_.step(r, in.measured_um, reading_valid, last_saturation_);
  return cc_.mode == ControlMode::feedback ? command_v_ : 0.0;  // the PID alone: hold until the first reading
}

double AxisPipeline::setpoints(const AxisSample& in, Trajectory& traj) noexcept {
  // Set-points: the one the previous command aimed at (now) and the next one.
  const double t_now = static_cast<double>(in.index - in.traj_start) * period_s_;
  desired_ = have_next_ ? desired_next_ : traj.at(t_now).z_um;
  next_ = traj.at(t_now + period_s_);
  desired_next_ = next_.z_um;
  have_next_ = true;
  desired_hist_[static_cast<std::size_t>(in.index) % desired_history] = desired_;
  sat_hist_[static_cast<std::size_t>(in.index) % desired_history] = last_saturation_;  // of the command that aimed at it
  return next_.z_um;
}

AxisCommand AxisPipeline::command(const AxisSample& in, double w_next) noexcept {
  AxisCommand out;
  LoopState state = in.state;
  auto raise = [&](FaultCode c) {
    if (state == LoopState::faulted) return;
    out.fault = c;
    state = LoopState::faulted;
  };
  const double desired = desired_;
  const Setpoint& next = next_;
  // The set-point this reading answers (control.sensor_delay_samples older), and whether
  // the reading answers a running command at all.
  const int delay = cc_.sensor_delay_samples;
  desired_answered_ =
      delay == 0 ? desired : desired_hist_[static_cast<std::size_t>(in.index - delay) % desired_history];
  const bool answers_running = state == LoopState::running && running_samples_ > delay;
  const bool reading_valid = answers_running && !std::isnan(in.measured_um) && !in.reading_lags;

  // Command.
  double x = command_v_;
  double model_next = model_um_;
  if (state != LoopState::running) fb_armed_ = false;
  if (state == LoopState::faulted && ilc_ && !ilc_->held()) ilc_->hold();
  if (state == LoopState::running) {
    // Feedback (PID, notches, low-pass) on the reading, and the learnt correction.
    // The ILC learns from the tracking error of the sample this reading answers; its
    // correction shifts the PID's set-point too (serial learning: the PID then does not
    // fight the correction, and the loop from correction to position is close to 1).
    double correction = 0.0, correction_answered = 0.0;
    if (ilc_) {
      const std::int64_t k_answered = in.index - delay - in.traj_start;
      double e = reading_valid ? desired_answered_ - in.measured_um : 0.0;
      for (std::size_t i = 0; i < ilc_notches_; ++i) e = ilc_notch_[i].step(e);
      // not into a clamp: where the command that answered was clamped (the input range or
      // the slew limit), an error asking for more in that direction is not learnt - the
      // correction cannot act there, and learning it would wind up (and Q spread it around)
      const control::Saturation sat = sat_hist_[static_cast<std::size_t>(in.index - delay) % desired_history];
      const bool into_clamp = (sat == control::Saturation::low && e < 0.0) || (sat == control::Saturation::high && e > 0.0);
      ilc_->learn(k_answered, e, reading_valid && !into_clamp);
      correction = ilc_->correction(in.index + 1 - in.traj_start);
      correction_answered = ilc_->correction(k_answered);
    }
    const double u = cc_.feedback() ? feedback(in, reading_valid, desired_answered_ + correction_answered) : 0.0;
    const bool inject_z = cc_.mode == ControlMode::both && cc_.inject == ControlInject::displacement;
    const bool inject_v = cc_.mode == ControlMode::both && cc_.inject == ControlInject::voltage;
    // w_next: the displacement this axis's inverse aims at (next.z_um, or its decoupled
    // set-point); the corrections act on this axis's own error, in the sensor's coordinates
    const double z_in = w_next + correction + (inject_z ? u : 0.0);
    // only the preview method uses the next extremum (the others get the set-point)
    const double target = comp_.method() == Method::preview ? next.next_extremum_um : z_in;
    if (!std::isfinite(z_in) || !std::isfinite(target)) {
      out.flags |= trace_setpoint_rejected;
      raise(FaultCode::setpoint_not_finite);
    } else {
      // The slew window goes into the compensator, which clamps to it and stays in step
      // with the command actually written.
      const double max_step = limits_.slew_step_v();
      StepInput<double> si;
      si.z = z_in;
      si.rate_z = w_next;  // the weights follow the motion, not the corrections
      si.target = target;
      si.target_known = true;
      si.lo = command_v_ - max_step;
      si.hi = command_v_ + max_step;
      if (inject_v) si.x_offset = u;
      if (cc_.mode == ControlMode::feedback) {
        // The PID alone: its output is the command (within the window and the model's
        // range); the compensator steps with its window pinned there, so its model follows.
        const double lo = std::max(si.lo, comp_.input_min()), hi = std::min(si.hi, comp_.input_max());
        const double xf = std::isfinite(u) ? std::min(std::max(u, lo), hi) : command_v_;
        si.z = w_next;
        si.lo = si.hi = xf;
      }
      StepResult<double> r = comp_.step(si);
      if (cc_.mode == ControlMode::feedback && !(r.flags & step_rejected)) {
        // the clamp that counts is the PID output's, not the inverse's answer's
        const double want = u;
        r.flags &= ~static_cast<std::uint32_t>(step_clamped_low | step_clamped_high);
        if (r.x > want) r.flags |= step_clamped_low;
        if (r.x < want) r.flags |= step_clamped_high;
      }
      last_saturation_ = (r.flags & step_clamped_high)  ? control::Saturation::high
                         : (r.flags & step_clamped_low) ? control::Saturation::low
                                                        : control::Saturation::none;
      if (r.flags & step_rejected) {
        out.flags |= trace_setpoint_rejected;
        raise(FaultCode::setpoint_not_finite);
      } else if (!std::isfinite(r.x) || !std::isfinite(r.z_model)) {
        // a command that is not a number, or one whose model output is not (the
        // compensator's model diverged: its next commands mean nothing either)
        raise(FaultCode::command_not_finite);
      } else {
        x = r.x;
        model_next = r.z_model;
        // A clamp at the model's input range is a clamp; one inside it is the slew window.
        if (r.flags & step_clamped_low) out.flags |= x <= comp_.input_min() ? trace_clamped_low : trace_slew_limited;
        if (r.flags & step_clamped_high) out.flags |= x >= comp_.input_max() ? trace_clamped_high : trace_slew_limited;
        if (r.flags & step_weights_held) out.flags |= trace_weights_held;
        if (r.flags & step_rate_beyond_range) out.flags |= trace_rate_beyond_range;
        // Defence in depth: never step past the slew limit, whatever the compensator did.
        x = limits_.limit_slew(x, command_v_, out.flags);
      }
    }
  }
  if (state == LoopState::stopping || state == LoopState::disarmed) {
    x = limits_.ramp(command_v_);
    out.reached_safe = x == limits_.safe_output_v();
    if (state == LoopState::stopping && !out.reached_safe && in.stop_cut_due) {
      x = limits_.safe_output_v();
      out.flags |= trace_stop_cut;
      out.stop_cut = true;
    }
  }
  // Defence in depth: whatever produced it (the compensator, the feedback, the stop ramp),
  // a command that is not a finite number is never written: the axis faults to the safe
  // output in this sample.
  if (!std::isfinite(x)) raise(FaultCode::command_not_finite);
  if (state == LoopState::faulted) x = limits_.safe_output_v();
  out.command_v = limits_.clamp(x, out.flags);
  out.desired_um = desired;
  out.model_um = model_um_;
  model_next_ = model_next;
  return out;
}

void AxisPipeline::record(const AxisSample& in, LoopState state, double written, const Trajectory& traj,
                          AxisCommand& out) noexcept {
  command_v_ = written;
  // Statistics over samples whose reading answers a tracking command.
  const int delay = cc_.sensor_delay_samples;
  const bool running = state == LoopState::running;
  const bool answered = running_samples_ > delay;  // the reading answers a running command
  running_samples_ = running ? std::min(running_samples_ + 1, 1 << 20) : 0;
  const double error = in.measured_um - desired_answered_;
  out.error_um = error;
  // (a reading that lags the command compares an older position with this set-point)
  if (running && answered && !std::isnan(in.measured_um) && !in.reading_lags) {
    out.flags |= trace_tracking;
    sum_sq_ += error * error;
    if (std::fabs(error) > max_err_) max_err_ = std::fabs(error);
    ++tracking_;
    hold_drift_.add(traj, static_cast<double>(in.index - delay - in.traj_start) * period_s_, error);
  }
  if (out.flags & trace_slew_limited) ++slew_limited_;
  if (out.flags & (trace_clamped_low | trace_clamped_high)) ++clamped_;
  if (out.flags & trace_weights_held) ++weights_held_;
  if (out.flags & trace_rate_beyond_range) ++rate_beyond_range_;
  model_um_ = model_next_;

  fb_output_.store(fb_.output(), std::memory_order_relaxed);
  fb_integrator_.store(fb_.integrator(), std::memory_order_relaxed);
  if (ilc_) {
    ilc_iterations_.store(ilc_->iterations(), std::memory_order_relaxed);
    ilc_rms_.store(ilc_->last_period_rms(), std::memory_order_relaxed);
    ilc_state_.store(ilc_->state(), std::memory_order_relaxed);
    ilc_holds_.store(ilc_->holds(), std::memory_order_relaxed);
  }
}

AxisStats AxisPipeline::stats() const noexcept {
  AxisStats s;
  s.tracking_samples = tracking_;
  s.rmse_um = tracking_ ? std::sqrt(sum_sq_ / static_cast<double>(tracking_)) : 0.0;
  s.max_error_um = max_err_;
  s.slew_limited = slew_limited_;
  s.clamped = clamped_;
  s.weights_held = weights_held_;
  s.rate_beyond_range = rate_beyond_range_;
  s.holds = hold_drift_.holds();
  for (std::size_t i = 0; i < s.hold_drift_um.size(); ++i) s.hold_drift_um[i] = hold_drift_.drift(i);
  s.control = control_stats();
  return s;
}

ControlStats AxisPipeline::control_stats() const noexcept {
  ControlStats c;
  c.mode = cc_.mode;
  c.inject = cc_.inject;
  c.feedback_output = fb_output_.load(std::memory_order_relaxed);
  c.integrator = fb_integrator_.load(std::memory_order_relaxed);
  c.ilc_enabled = cc_.ilc.enabled;
  c.ilc_iterations = ilc_iterations_.load(std::memory_order_relaxed);
  c.ilc_period_rms_um = ilc_rms_.load(std::memory_order_relaxed);
  c.ilc_state = ilc_state_.load(std::memory_order_relaxed);
  c.ilc_holds = ilc_holds_.load(std::memory_order_relaxed);
  return c;
}

}  // namespace pihyst::runtime
