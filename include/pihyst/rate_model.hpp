#pragma once
// The rate-dependent PI model (math.md §5): Gamma_v[x] = ws^T S_d[ w(v)^T H_r[x, y0] ],
// the plays rate-independent, only the weights following the law.
#include <cmath>
#include <cstddef>
#include <limits>

#include "pihyst/creep.hpp"
#include "pihyst/error.hpp"
#include "pihyst/model.hpp"
#include "pihyst/rate_estimator.hpp"
#include "pihyst/span.hpp"
#include "pihyst/weight_law.hpp"

namespace pihyst {

// A rate-dependent model: ModelParams (play_weights = the law's base alpha), the law's
// slopes beta (empty = rate-independent) and the rate estimate; and the creep operator
// of the compound model z = S[H[x] + K[x]] (creep.hpp; empty = no creep).
template <class T>
struct RateModelParams {
  ModelParams<T> model{};
  Span<const T> rate_slopes{};
  RateOptions<T> rate{};
  CreepParams<T> creep{};
};

namespace detail {
inline bool fits_squared(double v) noexcept { return std::isfinite(v) && std::isfinite(v * v); }
}  // namespace detail

// The loop gain of the rate estimate through the model's own output (math.md §5.5), for
// rate.source = desired_output: with the input held, a change dv of the rate moves z by
// dz/dy * sum_k beta_k p_k * dv, and the next raw rate by that over T. Bounded over every
// reachable state: |dz/dy| <= L = max_j |sum_(i<=j) ws_i| (the dead zone's slopes), and
// over the play states with |p_k - p_(k-1)| <= r_k - r_(k-1) (math.md §2.2), p_0 = x,
// |sum beta_k p_k| <= |sum beta| max|x| + sum_(j>=1) (r_j - r_(j-1)) |sum_(k>=j) beta_k| = B.
// G = L B / T (0 without slopes).
template <class T>
T rate_feedback_gain(const RateModelParams<T>& p) noexcept {
  const ModelParams<T>& m = p.model;
  const std::size_t n = p.rate_slopes.size();
  if (n == 0 || n != m.play_thresholds.size()) return T(0);
  T tail = 0, b = 0;
  for (std::size_t j = n; j-- > 1;) {
    tail += p.rate_slopes[j];
    b += (m.play_thresholds[j] - m.play_thresholds[j - 1]) * std::fabs(tail);
  }
  tail += p.rate_slopes[0];
  T x_abs = std::fmax(std::fabs(m.input_min), std::fabs(m.input_max));
  if (!m.play_initial.empty()) x_abs = std::fmax(x_abs, std::fabs(m.play_initial[0]));
  b += std::fabs(tail) * x_abs;
  T l = 0, cum = 0;
  for (std::size_t j = 0; j < m.dz_weights.size(); ++j) {
    cum += m.dz_weights[j];
    l = std::fmax(l, std::fabs(cum));
  }
  return l * b / p.rate.sample_period;
}

// The filter coefficient a = 1 - e^(-T/tau) (1 without a filter) of rate_estimator.hpp.
template <class T>
T rate_filter_coefficient(const RateOptions<T>& o) noexcept {
  return o.time_constant > T(0) ? -std::expm1(-o.sample_period / o.time_constant) : T(1);
}

// Stable output feedback of the rate (math.md §5.5): v_(k+1) = (1 - a) v_k + a raw, raw <=
// G |v_k - v_(k-1)| + (the motion's share). A contraction when G < 1 (v_(k+1) <= (1 - a + a G)
// max(v_k, v_(k-1))), or when a (1 + G) <= 1 (then after any fall of v no rise follows, and
// rises shrink by a G < 1 per sample). The smallest time constant for a given G: tau_min =
// T / ln((1 + G) / G).
template <class T>
bool rate_feedback_stable(const RateModelParams<T>& p) noexcept {
  if (p.rate_slopes.empty() || p.rate.source != RateSource::desired_output) return true;
  const T g = rate_feedback_gain(p), a = rate_filter_coefficient(p.rate);
  return g < T(1) || a * (T(1) + g) <= T(1);
}
template <class T>
T rate_feedback_min_time_constant(const RateModelParams<T>& p) noexcept {
  const T g = rate_feedback_gain(p);
  return g < T(1) ? T(0) : p.rate.sample_period / std::log1p(T(1) / g);
}

// Everything a rate model with creep must satisfy (the one validation home of
// RateModelParams): the model (validate_model, with its overflow bounds), the rate law's
// slopes and the rate options, the creep (validate_creep), and the same overflow bounds on
// every term that enters the sums: |sum beta_k p_k| at the largest rate the source can
// give, the creep output |K| <= sum|u| max|x| (a creep state lies between its rest state and
// the inputs), and z <= sum|ws| (|y| + |K| + d_m), each with its square finite. Whether a
// rate fed back through the model's own output is stable (rate_feedback_stable) is not
// checked here: only a forward run that takes the rate from its own output (step(x) with
// rate.source = desired_output) has that loop; a compensator takes the rate of the desired
// output, and step(x, rate) is given its rate. That run checks it (tools/simulate.cpp).
template <class T>
[[nodiscard]] Error validate_rate_model(const RateModelParams<T>& p) noexcept {
  const ModelParams<T>& m = p.model;
  if (Error e = validate_model(m)) return e;
  const std::size_t n = m.play_thresholds.size();
  auto sum_abs = [](Span<const T> v) {
    T s = 0;
    for (T x : v) s += std::fabs(x);
    return s;
  };
  auto largest = [](Span<const T> v) {
    std::size_t k = 0;
    for (std::size_t i = 1; i < v.size(); ++i)
      if (std::fabs(v[i]) > std::fabs(v[k])) k = i;
    return k;
  };
  const T x_abs = std::fmax(std::fabs(m.input_min), std::fabs(m.input_max));
  const T xr = x_abs + m.play_thresholds[n - 1];
  const T yb = sum_abs(m.play_weights) * xr, sws = sum_abs(m.dz_weights);
  T kb = 0;
  if (!p.rate_slopes.empty()) {
    if (p.rate_slopes.size() != n)
      return make_error(Errc::size_mismatch, "play.rate_slopes", n, static_cast<double>(p.rate_slopes.size()));
    for (std::size_t k = 0; k < n; ++k)
      if (!std::isfinite(p.rate_slopes[k]))
        return make_error(Errc::not_finite, "play.rate_slopes", k, static_cast<double>(p.rate_slopes[k]));
    if (Error e = validate_rate_options(p.rate)) return e;
    // the largest rate the source gives: |dz|/T with z within the bound at rate 0, or |dx|/T
    const T zb0 = sws * (yb + m.dz_thresholds[m.dz_thresholds.size() - 1]);
    const T vb = p.rate.source == RateSource::input ? (m.input_max - m.input_min) / p.rate.sample_period
                                                     : T(2) * zb0 / p.rate.sample_period;
    const T bb = sum_abs(p.rate_slopes) * xr;
    // the law is evaluated at rates within its range (math.md §5.7)
    const T v_law = std::fmin(std::fmax(vb, p.rate.initial_rate), p.rate.max_rate);
    if (!detail::fits_squared(bb) ||
        (p.rate.source != RateSource::external && !detail::fits_squared(bb * v_law))) {
      const std::size_t k = largest(p.rate_slopes);
      return make_error(Errc::overflows, "play.rate_slopes", k, static_cast<double>(p.rate_slopes[k]));
    }
    if (!detail::fits_squared(bb * std::fmin(p.rate.initial_rate, p.rate.max_rate)))
      return make_error(Errc::overflows, "rate.initial_rate", no_index, static_cast<double>(p.rate.initial_rate));
  }
  if (!p.creep.empty()) {
    if (Error e = validate_creep(p.creep)) return e;
    for (std::size_t j = 0; j < p.creep.thresholds.size(); ++j)
      if (!detail::fits_squared(x_abs + p.creep.thresholds[j]))
        return make_error(Errc::overflows, "creep.thresholds", j, static_cast<double>(p.creep.thresholds[j]));
    const T su = sum_abs(p.creep.weights);
    kb = su * x_abs;
    if (!detail::fits_squared(su) || !detail::fits_squared(kb) ||
        !detail::fits_squared(sws * (yb + kb + m.dz_thresholds[m.dz_thresholds.size() - 1]))) {
      const std::size_t k = largest(p.creep.weights);
      return make_error(Errc::overflows, "creep.weights", k, static_cast<double>(p.creep.weights[k]));
    }
  }
  return {};
}

// validate_rate_model and, for a forward run whose rate comes from its own output, a
// stable feedback (math.md §5.5).
template <class T>
[[nodiscard]] Error validate_forward_run(const RateModelParams<T>& p) noexcept {
  if (Error e = validate_rate_model(p)) return e;
  if (!rate_feedback_stable(p))
    return make_error(Errc::unstable_rate_feedback, "rate.time_constant", no_index, static_cast<double>(p.rate.time_constant));
  return {};
}

// Gamma_v[x] = ws^T S_d[ w(v)^T H_r[x, y0] + K[x] ]: the plays are rate-independent, only
// the weights follow the law; K is the creep operator (math.md §8.3, none without creep).
// The creep starts at rest at the first input after reset() (a record that starts with
// the actuator at rest), unless relax_creep() put it elsewhere.
template <class T, std::size_t N = dynamic_size, std::size_t M = dynamic_size, class Law = AffineLaw<T, N>,
          std::size_t K = default_creep_capacity(N)>
class RateDependentPiModel {
 public:
  using value_type = T;
  [[nodiscard]] Error configure(const RateModelParams<T>& p) {
    if (Error e = validate_rate_model(p)) return e;
    if (Error e = pi_model_.configure(p.model)) return e;
    if (Error e = law_.configure(p.model.play_weights, p.rate_slopes)) return e;
    if (Error e = est_.configure(p.rate)) return e;
    if (Error e = creep_.configure(p.creep)) return e;
    source_ = p.rate.source;
    max_rate_ = p.rate.max_rate;
    (void)resize_storage<T, N>(w_, p.model.play_weights.size());
    reset();
    return {};
  }
  void reset() noexcept {
    pi_model_.reset();
    est_.reset();
    rate_ = est_.rate();
    creep_pending_ = true;
    beyond_range_ = 0;
  }
  // The creep states at rest at x now (instead of at the next input).
  void relax_creep(T x) noexcept {
    creep_.relax(x);
    creep_pending_ = false;
  }
  // One sample with the rate given. Beyond the law's range (rate.max_rate) the weights are
  // those at max_rate (math.md §5.7), and the sample is counted.
  T step(T x, T rate) noexcept {
    const T v = rate_in_law_range(rate, max_rate_);
    if (v != rate) ++beyond_range_;
    law_.weights(v, Span<T>(w_));
    pi_model_.pi().set_weights(Span<const T>(w_));
    rate_ = rate;
    if (creep_.empty()) return pi_model_.step(x);
    if (creep_pending_) relax_creep(x);
    const T y = pi_model_.pi().step(x) + creep_.step(x);  // K_k from x up to k - 1
    return pi_model_.dead_zone().apply(y);
  }
  // One sample, the rate from the configured source: `input`, the rate of x (this sample
  // included); `desired_output`, for a forward simulation the rate of the model's own
  // output over the previous samples (one sample behind: z depends on it); `external`,
  // the last rate given.
  T step(T x) noexcept {
    if (source_ == RateSource::input) return step(x, est_.update(x));
    if (source_ == RateSource::external) return step(x, rate_);
    const T z = step(x, est_.rate());
    (void)est_.update(z);
    return z;
  }

  T rate() const noexcept { return rate_; }
  T max_rate() const noexcept { return max_rate_; }
  // Samples since reset() whose rate was beyond the law's range (weights at max_rate).
  std::size_t beyond_range_samples() const noexcept { return beyond_range_; }
  Span<const T> weights() const noexcept { return {w_.data(), w_.size()}; }
  const PiModel<T, N, M>& model() const noexcept { return pi_model_; }
  const Law& law() const noexcept { return law_; }
  const CreepBank<T, K>& creep() const noexcept { return creep_; }

 private:
  PiModel<T, N, M> pi_model_{};
  CreepBank<T, K> creep_{};
  bool creep_pending_ = true;
  Law law_{};
  RateEstimator<T> est_{};
  RateSource source_ = RateSource::desired_output;
  Storage<T, N> w_{};
  T rate_ = T(0);
  T max_rate_ = std::numeric_limits<T>::infinity();
  std::size_t beyond_range_ = 0;
};

}  // namespace pihyst
