#pragma once
// A discrete PID for the feedback path beside the feed-forward inverse (docs/feedback.md):
//   P = kp (b r - y)                       set-point weighting b on P only
//   D = filtered -kd dy/dt                  on the measurement (no kick on set-point steps),
//       D_k = Tf/(Tf+T) D_(k-1) - kd/(Tf+T) (y_k - y_(k-1))   (backward Euler, Astrom & Hagglund 3.21)
//   I_(k+1) = I_k + ki T e_k + kt T (u_k - v_k)   e = r - y, v = P + I + D, u = clamp(v)
// Anti-windup: back-calculation with gain kt (1/s) against the output limits, and
// conditional integration: no ki T e_k term on a sample where the actuator path reports a
// clamp or slew limit in the direction e would push (step's `saturation`). A reading flagged
// invalid never reaches the integrator or the derivative: the output holds. preset() gives
// bumpless transfer (integrator set so that the output equals the current one).
// configure() validates and names the field and value; step() is noexcept and allocates nothing.
#include <cmath>
#include <limits>

#include "pihyst/error.hpp"

namespace pihyst::control {

template <class T>
struct PidOptions {
  T kp = T(0);                  // proportional gain (output unit per measurement unit)
  T ki = T(0);                  // integral gain (per second)
  T kd = T(0);                  // derivative gain (seconds)
  T setpoint_weight = T(1);     // b in [0, 1]
  T derivative_filter_s = T(0);  // Tf >= 0 (0: unfiltered difference)
  T output_min = -std::numeric_limits<T>::infinity();
  T output_max = std::numeric_limits<T>::infinity();
  T back_calculation = T(0);    // kt >= 0 (1/s); 0: conditional integration only
  T sample_period_s = T(1e-4);  // T > 0
};

// Where the actuator path limited the last command (the compensator's clamp flags, the
// loop's slew limit): integration that would push further that way is skipped.
enum class Saturation : unsigned char { none, low, high };

template <class T>
[[nodiscard]] Error validate_pid(const PidOptions<T>& o) noexcept {
  auto gain = [](T v) { return std::isfinite(v) && v >= T(0); };
  if (!gain(o.kp)) return make_error(Errc::bad_gain, "pid.kp", no_index, static_cast<double>(o.kp));
  if (!gain(o.ki)) return make_error(Errc::bad_gain, "pid.ki", no_index, static_cast<double>(o.ki));
  if (!gain(o.kd)) return make_error(Errc::bad_gain, "pid.kd", no_index, static_cast<double>(o.kd));
  if (!gain(o.back_calculation))
    return make_error(Errc::bad_gain, "pid.back_calculation", no_index, static_cast<double>(o.back_calculation));
  if (!(o.setpoint_weight >= T(0) && o.setpoint_weight <= T(1)))
    return make_error(Errc::out_of_range, "pid.setpoint_weight", no_index, static_cast<double>(o.setpoint_weight), "in [0, 1]");
  if (!(std::isfinite(o.derivative_filter_s) && o.derivative_filter_s >= T(0)))
    return make_error(Errc::out_of_range, "pid.derivative_filter_s", no_index, static_cast<double>(o.derivative_filter_s),
                      "a finite number >= 0 (s)");
  if (!(std::isfinite(o.sample_period_s) && o.sample_period_s > T(0)))
    return make_error(Errc::out_of_range, "pid.sample_period_s", no_index, static_cast<double>(o.sample_period_s),
                      "a finite number > 0 (s)");
  if (std::isnan(o.output_min)) return make_error(Errc::not_finite, "pid.output_min", no_index, static_cast<double>(o.output_min));
  if (!(o.output_max > o.output_min))
    return make_error(Errc::out_of_range, "pid.output_max", no_index, static_cast<double>(o.output_max),
                      "greater than output_min (the PID's output range)");
  // kt T >= 2 makes the back-calculation itself oscillate (its discrete pole leaves the unit circle)
  if (!(o.back_calculation * o.sample_period_s < T(2)))
    return make_error(Errc::out_of_range, "pid.back_calculation", no_index, static_cast<double>(o.back_calculation),
                      "below 2 / pid.sample_period_s (the back-calculation's discrete pole)");
  return {};
}

template <class T>
class Pid {
 public:
  [[nodiscard]] Error configure(const PidOptions<T>& o) noexcept {
    if (Error e = validate_pid(o)) return e;
    o_ = o;
    const T tf = o.derivative_filter_s, dt = o.sample_period_s;
    d_keep_ = tf / (tf + dt);
    d_gain_ = o.kd / (tf + dt);
    reset();
    return {};
  }

  // Output 0, no integral, no derivative history.
  void reset() noexcept {
    i_ = d_ = u_ = T(0);
    have_y_ = false;
  }

  // Bumpless transfer: the integrator takes what makes P + I equal `u_now` at (r, y), the
  // derivative restarts from y. The next step() continues from u_now.
  void preset(T u_now, T r, T y) noexcept {
    const T u = clamp(u_now);
    d_ = T(0);
    if (std::isfinite(y)) {
      i_ = u - o_.kp * (o_.setpoint_weight * r - y);
      y_prev_ = y;
      have_y_ = true;
    } else {
      i_ = u;
      have_y_ = false;
    }
    if (!std::isfinite(i_)) i_ = T(0);
    u_ = u;
  }

  // One sample: set-point r, measurement y (valid = false or y not finite: the output holds
  // and nothing is learnt from it). `saturation`: the actuator path's limit on the last command.
  T step(T r, T y, bool valid, Saturation saturation = Saturation::none) noexcept {
    if (!valid || !std::isfinite(y) || !std::isfinite(r)) return u_;
    const T e = r - y;
    const T p = o_.kp * (o_.setpoint_weight * r - y);
    d_ = have_y_ ? d_keep_ * d_ - d_gain_ * (y - y_prev_) : T(0);
    y_prev_ = y;
    have_y_ = true;
    const T v = p + i_ + d_;
    const T u = clamp(v);
    const bool pushes_low = e < T(0) && saturation == Saturation::low;
    const bool pushes_high = e > T(0) && saturation == Saturation::high;
    if (!pushes_low && !pushes_high) i_ += o_.ki * o_.sample_period_s * e;
    i_ += o_.back_calculation * o_.sample_period_s * (u - v);
    u_ = u;
    return u;
  }

  T output() const noexcept { return u_; }
  T integrator() const noexcept { return i_; }
  T derivative() const noexcept { return d_; }
  const PidOptions<T>& options() const noexcept { return o_; }

 private:
  T clamp(T v) const noexcept { return v < o_.output_min ? o_.output_min : v > o_.output_max ? o_.output_max : v; }

  PidOptions<T> o_{};
  T d_keep_ = T(0), d_gain_ = T(0);
  T i_ = T(0), d_ = T(0), u_ = T(0), y_prev_ = T(0);
  bool have_y_ = false;
};

}  // namespace pihyst::control
