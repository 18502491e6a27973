#pragma once
// One axis's feedback path (docs/feedback.md): the PID on the reading, then up to two notches
// and an optional first-order low-pass on its output, with a bumpless start. configure()
// validates (ConfigError naming "control.*"); arm() and step() are noexcept and allocate nothing.
#include <array>
#include <cstddef>

#include "pihyst/control/biquad.hpp"
#include "pihyst/control/low_pass.hpp"
#include "pihyst/control/pid.hpp"
#include "pihyst/runtime/control_config.hpp"

namespace pihyst::runtime {

class FeedbackPath {
 public:
  // The PID at period_s, the notches and the low-pass designed at rate_hz. Throws ConfigError.
  void configure(const ControlConfig& cc, double rate_hz, double period_s);

  // Bumpless start: the PID presets to output u0 at set-point r and reading y, the filters
  // settle on that output (no transient).
  void arm(double u0, double r, double y) noexcept {
    pid_.reset();
    pid_.preset(u0, r, y);
    const double u = pid_.output();
    for (std::size_t i = 0; i < notches_; ++i) notch_[i].settle(u);
    low_pass_.reset(u);
    u_ = u;
  }

  // One sample: the filtered PID output (the PID holds on an invalid reading; `sat`: the
  // actuator path's clamp on the last command, for the anti-windup).
  double step(double r, double y, bool valid, control::Saturation sat) noexcept {
    double u = pid_.step(r, y, valid, sat);
    for (std::size_t i = 0; i < notches_; ++i) u = notch_[i].step(u);
    if (low_pass_on_) u = low_pass_.step(u);
    u_ = u;
    return u;
  }

  double output() const noexcept { return u_; }  // of the last step (or arm)
  double integrator() const noexcept { return pid_.integrator(); }
  std::size_t notches() const noexcept { return notches_; }
  const control::BiquadCoefficients<double>& notch_coefficients(std::size_t i) const noexcept {
    return notch_[i].coefficients();
  }

 private:
  control::Pid<double> pid_{};
  std::array<control::Biquad<double>, NotchSet::max_notches> notch_{};
  std::size_t notches_ = 0;
  control::FirstOrderLowPass<double> low_pass_{};
  bool low_pass_on_ = false;
  double u_ = 0.0;
};

}  // namespace pihyst::runtime
