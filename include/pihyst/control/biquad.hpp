#pragma once
// A second-order section (transposed direct form II) and its notch design, for the
// feedback path (docs/feedback.md). The notch is the analog prototype
//   H(s) = (s^2 + 2 zeta_z w0 s + w0^2) / (s^2 + 2 zeta_p w0 s + w0^2),
//   zeta_p = width / (2 f0)  (the -3 dB width of the pole pair, Hz),
//   zeta_z = zeta_p 10^(-depth/20)  (|H(j w0)| = zeta_z / zeta_p),
// mapped by the bilinear transform s = 2 fs (1 - z^-1)/(1 + z^-1) with w0 pre-warped to
// 2 fs tan(pi f0 / fs), so the digital notch has its depth exactly at f0. Refused at or
// above Nyquist. step() is noexcept and allocates nothing.
#include <cmath>
#include <cstddef>

#include "pihyst/error.hpp"

namespace pihyst::control {

template <class T>
struct BiquadCoefficients {  // H(z) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)
  T b0 = T(1), b1 = T(0), b2 = T(0), a1 = T(0), a2 = T(0);
};

template <class T>
struct NotchOptions {
  T frequency_hz = T(0);  // centre f0, in (0, fs/2)
  T depth_db = T(20);     // attenuation at f0, > 0
  T width_hz = T(0);      // > 0: the pole pair's -3 dB width
};

// The notch's coefficients at sample rate fs (fields "notch.*" in errors).
template <class T>
[[nodiscard]] Error design_notch(const NotchOptions<T>& o, T sample_rate_hz, BiquadCoefficients<T>& out) noexcept {
  const T nyquist = sample_rate_hz / T(2);
  if (!(std::isfinite(o.frequency_hz) && o.frequency_hz > T(0) && o.frequency_hz < nyquist))
    return make_error(Errc::not_below_nyquist, "notch.frequency_hz", no_index, static_cast<double>(o.frequency_hz));
  if (!(std::isfinite(o.depth_db) && o.depth_db > T(0) && o.depth_db <= T(200)))
    return make_error(Errc::out_of_range, "notch.depth_db", no_index, static_cast<double>(o.depth_db), "in (0, 200] dB");
  if (!(std::isfinite(o.width_hz) && o.width_hz > T(0) && o.width_hz < T(2) * o.frequency_hz))
    return make_error(Errc::out_of_range, "notch.width_hz", no_index, static_cast<double>(o.width_hz),
                      "in (0, 2 x notch.frequency_hz) Hz");
  const T pi = T(3.14159265358979323846);
  const T k = T(2) * sample_rate_hz;
  const T w0 = k * std::tan(pi * o.frequency_hz / sample_rate_hz);  // pre-warped
  const T zp = o.width_hz / (T(2) * o.frequency_hz);
  const T zz = zp * std::pow(T(10), -o.depth_db / T(20));
  const T k2 = k * k, w2 = w0 * w0;
  const T a0 = k2 + T(2) * zp * w0 * k + w2;
  out.b0 = (k2 + T(2) * zz * w0 * k + w2) / a0;
  out.b1 = T(2) * (w2 - k2) / a0;
  out.b2 = (k2 - T(2) * zz * w0 * k + w2) / a0;
  out.a1 = out.b1;
  out.a2 = (k2 - T(2) * zp * w0 * k + w2) / a0;
  return {};
}

template <class T>
class Biquad {
 public:
  void set(const BiquadCoefficients<T>& c) noexcept {
    c_ = c;
    reset();
  }
  void reset() noexcept { s1_ = s2_ = T(0); }
  // Starts in steady state for a constant input x (no transient when switched in).
  void settle(T x) noexcept {
    const T dc = (c_.b0 + c_.b1 + c_.b2) / (T(1) + c_.a1 + c_.a2);
    const T y = dc * x;
    s2_ = c_.b2 * x - c_.a2 * y;
    s1_ = c_.b1 * x - c_.a1 * y + s2_;
  }
  T step(T x) noexcept {
    const T y = c_.b0 * x + s1_;
    s1_ = c_.b1 * x - c_.a1 * y + s2_;
    s2_ = c_.b2 * x - c_.a2 * y;
    return y;
  }
  const BiquadCoefficients<T>& coefficients() const noexcept { return c_; }

 private:
  BiquadCoefficients<T> c_{};
  T s1_ = T(0), s2_ = T(0);
};

}  // namespace pihyst::control
