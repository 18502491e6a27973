#pragma once
// One axis's safety limits, the last stage before the D/A (docs/ffctl.md "Safety"): the
// slew limit on the command, the stop/disarm ramp to the safe output, and the clamp to the
// output range. SafetyConfig is validated by LoopConfig::validate(); the stage itself only
// applies it. Every call is noexcept, allocation-free and O(1).
#include <cmath>
#include <cstdint>

#include "pihyst/runtime/trace_flags.hpp"

namespace pihyst::runtime {

struct SafetyConfig {
  double safe_output_v = 0.0;         // where faults, disarm and stop leave the D/A
  double output_min_v = 0.0;          // clamp (within the driver's range)
  double output_max_v = 10.0;
  double slew_rate_v_per_s = 10000.0; // |dx/dt| limit on the command (D/A volts/s)
  double ramp_rate_v_per_s = 100.0;   // stop/disarm ramp to the safe output
  // Bound of the stop ramp (loop time): a stop that has not reached the safe output after
  // this long sets it and disables the driver's output. validate() refuses a ramp rate
  // that cannot cover the whole output range within it, so the bound is a backstop.
  double max_stop_s = 1.0;
  double sensor_timeout_s = 0.0005;   // oldest acceptable reading
};

class SafetyLimits {
 public:
  SafetyLimits() = default;
  SafetyLimits(const SafetyConfig& c, double period_s) noexcept
      : safe_(c.safe_output_v),
        min_(c.output_min_v),
        max_(c.output_max_v),
        slew_step_(c.slew_rate_v_per_s * period_s),
        ramp_step_(c.ramp_rate_v_per_s * period_s) {}

  double safe_output_v() const noexcept { return safe_; }
  double output_min_v() const noexcept { return min_; }
  double output_max_v() const noexcept { return max_; }
  // The most one sample may move the command (slew_rate * period), and the stop ramp's step.
  double slew_step_v() const noexcept { return slew_step_; }
  double ramp_step_v() const noexcept { return ramp_step_; }

  // x within [last - slew_step, last + slew_step]; trace_slew_limited when it was not.
  double limit_slew(double x, double last, std::uint32_t& flags) const noexcept {
    if (x > last + slew_step_) {
      flags |= trace_slew_limited;
      return last + slew_step_;
    }
    if (x < last - slew_step_) {
      flags |= trace_slew_limited;
      return last - slew_step_;
    }
    return x;
  }

  // One step of the ramp from the last command toward the safe output (the safe output
  // itself once it is within a step): |last - safe| / ramp_step samples, rounded up.
  double ramp(double last) const noexcept {
    const double d = safe_ - last;
    return std::fabs(d) <= ramp_step_ ? safe_ : last + (d > 0 ? ramp_step_ : -ramp_step_);
  }

  // x within [output_min, output_max]; trace_clamped_low / _high when it was not.
  double clamp(double x, std::uint32_t& flags) const noexcept {
    if (x < min_) {
      flags |= trace_clamped_low;
      return min_;
    }
    if (x > max_) {
      flags |= trace_clamped_high;
      return max_;
    }
    return x;
  }

 private:
  double safe_ = 0.0, min_ = 0.0, max_ = 10.0;
  double slew_step_ = 1.0, ramp_step_ = 0.01;
};

}  // namespace pihyst::runtime
