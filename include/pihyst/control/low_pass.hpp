#pragma once
// A first-order low-pass, y_k = y_(k-1) + a (x_k - y_(k-1)), a = 1 - exp(-2 pi fc T): the
// exact zero-order-hold discretisation of 1/(1 + s/(2 pi fc)). For the feedback output
// (docs/feedback.md). Refused at or above Nyquist. step() is noexcept, allocation-free.
#include <cmath>

#include "pihyst/error.hpp"

namespace pihyst::control {

template <class T>
class FirstOrderLowPass {
 public:
  [[nodiscard]] Error configure(T cutoff_hz, T sample_rate_hz) noexcept {
    if (!(std::isfinite(cutoff_hz) && cutoff_hz > T(0) && cutoff_hz < sample_rate_hz / T(2)))
      return make_error(Errc::not_below_nyquist, "low_pass_hz", no_index, static_cast<double>(cutoff_hz));
    a_ = T(1) - std::exp(-T(2) * T(3.14159265358979323846) * cutoff_hz / sample_rate_hz);
    reset();
    return {};
  }
  void reset(T y = T(0)) noexcept { y_ = y; }
  T step(T x) noexcept {
    y_ += a_ * (x - y_);
    return y_;
  }
  T output() const noexcept { return y_; }
  T coefficient() const noexcept { return a_; }

 private:
  T a_ = T(1), y_ = T(0);
};

}  // namespace pihyst::control
