#pragma once
// The hysteresis model Gamma = dead zone o PI, eq (3) and (5), and the validation
// every model goes through once, at configuration.
#include <cmath>
#include <cstddef>
#include <limits>

#include "pihyst/dead_zone.hpp"
#include "pihyst/error.hpp"
#include "pihyst/play_operator.hpp"
#include "pihyst/span.hpp"

namespace pihyst {

// Non-owning description of a model. Units: input x in volts (before the
// amplifier), displacement z in the sensor's unit (µm for the shipped models).
template <class T>
struct ModelParams {
  Span<const T> play_thresholds;  // r_0 = 0 < r_1 < ... < r_n
  Span<const T> play_weights;     // w_h
  Span<const T> play_initial;     // y0 per play; empty means 0
  Span<const T> dz_thresholds;    // d_0 = 0 < d_1 < ...
  Span<const T> dz_weights;       // w_s
  T input_min = T(0);
  T input_max = T(10);
};

namespace detail {
template <class T>
Error check_ordered_thresholds(Span<const T> t, const char* field) noexcept {
  if (t.empty()) return make_error(Errc::empty, field);
  for (std::size_t k = 0; k < t.size(); ++k)
    if (!std::isfinite(t[k])) return make_error(Errc::not_finite, field, k, static_cast<double>(t[k]));
  if (t[0] != T(0)) return make_error(Errc::first_threshold_not_zero, field, 0, static_cast<double>(t[0]));
  for (std::size_t k = 1; k < t.size(); ++k)
    if (!(t[k] > t[k - 1])) return make_error(Errc::thresholds_not_increasing, field, k, static_cast<double>(t[k]));
  return {};
}
template <class T>
Error check_finite(Span<const T> v, const char* field) noexcept {
  for (std::size_t k = 0; k < v.size(); ++k)
    if (!std::isfinite(v[k])) return make_error(Errc::not_finite, field, k, static_cast<double>(v[k]));
  return {};
}
// Bounds every quantity the model, its inverses (eq 9, eq 13) and the error statistics
// compute: |y| <= sum|w| (max|x| + r_n), S_k S_(k-1) <= (sum|w|)^2, |z| <= sum|ws| (|y| +
// d_m); each of these and its square must be finite, so no sum, eq (9) product or
// squared error overflows (a weight of 1e200 passes every other check).
template <class T>
Error check_magnitudes(const ModelParams<T>& p) noexcept {
  auto sum_abs = [](Span<const T> v) {
    T s = 0;
    for (T x : v) s += std::fabs(x);
    return s;
  };
  auto fits = [](T v) { return std::isfinite(v) && std::isfinite(v * v); };
  auto largest = [](Span<const T> v) {
    std::size_t k = 0;
    for (std::size_t i = 1; i < v.size(); ++i)
      if (std::fabs(v[i]) > std::fabs(v[k])) k = i;
    return k;
  };
  const T sw = sum_abs(p.play_weights), sws = sum_abs(p.dz_weights);
  const T xr = std::fmax(std::fabs(p.input_min), std::fabs(p.input_max)) + p.play_thresholds[p.play_thresholds.size() - 1];
  if (!fits(xr)) {
    const std::size_t n = p.play_thresholds.size();
    return std::fabs(p.play_thresholds[n - 1]) >= std::fmax(std::fabs(p.input_min), std::fabs(p.input_max))
               ? make_error(Errc::overflows, "play.thresholds", n - 1, static_cast<double>(p.play_thresholds[n - 1]))
               : make_error(Errc::overflows, "input.max", no_index, static_cast<double>(p.input_max));
  }
  const T yb = sw * xr;
  if (!fits(sw) || !fits(yb)) {
    const std::size_t k = largest(p.play_weights);
    return make_error(Errc::overflows, "play.weights", k, static_cast<double>(p.play_weights[k]));
  }
  const std::size_t m = p.dz_thresholds.size();
  if (!fits(p.dz_thresholds[m - 1]))
    return make_error(Errc::overflows, "dead_zone.thresholds", m - 1, static_cast<double>(p.dz_thresholds[m - 1]));
  const T zb = sws * (yb + p.dz_thresholds[m - 1]);
  if (!fits(sws) || !fits(zb)) {
    const std::size_t j = largest(p.dz_weights);
    return make_error(Errc::overflows, "dead_zone.weights", j, static_cast<double>(p.dz_weights[j]));
  }
  return {};
}
}  // namespace detail

// Everything a model must satisfy to be evaluated: finite numbers, thresholds that
// start at 0 and strictly increase, consistent lengths, a finite input range, and
// magnitudes whose sums, products and squares stay finite.
template <class T>
Error validate_model(const ModelParams<T>& p) noexcept {
  if (Error e = detail::check_ordered_thresholds(p.play_thresholds, "play.thresholds")) return e;
  const std::size_t n = p.play_thresholds.size();
  if (p.play_weights.size() != n)
    return make_error(Errc::size_mismatch, "play.weights", n, static_cast<double>(p.play_weights.size()));
  if (Error e = detail::check_finite(p.play_weights, "play.weights")) return e;
  if (!p.play_initial.empty() && p.play_initial.size() != n)
    return make_error(Errc::size_mismatch, "play.initial", n, static_cast<double>(p.play_initial.size()));
  if (Error e = detail::check_finite(p.play_initial, "play.initial")) return e;
  if (Error e = detail::check_ordered_thresholds(p.dz_thresholds, "dead_zone.thresholds")) return e;
  const std::size_t m = p.dz_thresholds.size();
  if (p.dz_weights.size() != m)
    return make_error(Errc::size_mismatch, "dead_zone.weights", m, static_cast<double>(p.dz_weights.size()));
  if (Error e = detail::check_finite(p.dz_weights, "dead_zone.weights")) return e;
  if (!std::isfinite(p.input_min)) return make_error(Errc::bad_input_range, "input.min", no_index, static_cast<double>(p.input_min));
  if (!std::isfinite(p.input_max) || !(p.input_max > p.input_min))
    return make_error(Errc::bad_input_range, "input.max", no_index, static_cast<double>(p.input_max));
  return detail::check_magnitudes(p);
}

// The inverse (eq 9 with y'0) is exact only from a state the plays can reach: play
// states are 1-Lipschitz in the threshold. Checked by every inverse at configuration.
template <class T>
Error check_reachable_initial(const ModelParams<T>& p) noexcept {
  for (std::size_t k = 1; k < p.play_initial.size(); ++k) {
    // round-off allowance: states computed as x - r_k differ by r_k - r_(k-1) exactly
    const T slack = T(64) * std::numeric_limits<T>::epsilon() *
                    (T(1) + std::fabs(p.play_initial[k]) + std::fabs(p.play_thresholds[k]));
    const T gap = p.play_thresholds[k] - p.play_thresholds[k - 1] + slack;
    const T step = p.play_initial[k] - p.play_initial[k - 1];
    if (step > gap || -step > gap)
      return make_error(Errc::initial_state_not_reachable, "play.initial", k, static_cast<double>(p.play_initial[k]));
  }
  return {};
}

// Gamma[x] = ws^T S_d[ w^T H_r[x, y0] ]: N plays, M dead zones (dynamic_size for tools).
template <class T, std::size_t N = dynamic_size, std::size_t M = dynamic_size>
class PiModel {
 public:
  using value_type = T;
  [[nodiscard]] Error configure(const ModelParams<T>& p) {
    if (Error e = validate_model(p)) return e;
    if (Error e = pi_.configure(p.play_thresholds, p.play_weights, p.play_initial)) return e;
    if (Error e = dz_.configure(p.dz_thresholds, p.dz_weights)) return e;
    input_min_ = p.input_min;
    input_max_ = p.input_max;
    return {};
  }

  void reset() noexcept { pi_.reset(); }
  // One sample: advances the plays with x and returns the displacement z.
  T step(T x) noexcept { return dz_.apply(pi_.step(x)); }
  T pi_output() const noexcept { return pi_.output(); }
  T output() const noexcept { return dz_.apply(pi_.output()); }

  const PiOperator<T, N>& pi() const noexcept { return pi_; }
  PiOperator<T, N>& pi() noexcept { return pi_; }
  const DeadZoneSet<T, M>& dead_zone() const noexcept { return dz_; }
  T input_min() const noexcept { return input_min_; }
  T input_max() const noexcept { return input_max_; }

 private:
  PiOperator<T, N> pi_{};
  DeadZoneSet<T, M> dz_{};
  T input_min_ = T(0);
  T input_max_ = T(10);
};

}  // namespace pihyst
