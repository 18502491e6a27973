#pragma once
// Creep: Kuhnen's elementary creep operators and their weighted sum (math.md §8, after
// Krejci & Kuhnen 2001). The one home of the discrete creep equation: the compound model,
// the compensator's inverse stage, the identification regressors and the simulated plant
// all advance their creep states with creep_update().
#include <cmath>
#include <cstddef>
#include <initializer_list>
#include <limits>

#include "pihyst/error.hpp"
#include "pihyst/span.hpp"

namespace pihyst {

// The creep capacity of a type with play capacity N: eight time constants per play
// threshold (dynamic_size stays dynamic).
constexpr std::size_t default_creep_capacity(std::size_t plays) noexcept { return 8 * plays; }

// The dead band of half-width r, d_r(u) = max(u - r, min(u + r, 0)) (math.md §8.1).
template <class T>
constexpr T creep_dead_band(T u, T r) noexcept {
  const T lo = u + r < T(0) ? u + r : T(0);
  return u - r > lo ? u - r : lo;
}

// The discrete coefficient 1 - e^(-T/tau) of a time constant tau at sample period T
// (math.md §8.1; exact for r = 0 with x held over the sample).
template <class T>
T creep_coefficient(T sample_period, T tau) noexcept {
  return -std::expm1(-sample_period / tau);
}

// math.md §8.1: c_k = c_(k-1) + a d_r(x_(k-1) - c_(k-1)), a = creep_coefficient(T, tau).
template <class T>
constexpr T creep_update(T c, T x_previous, T r, T a) noexcept {
  return c + a * creep_dead_band(x_previous - c, r);
}

// The creep operator K[x] = sum_j sum_i u_ji c_(r_j, tau_i)[x] (math.md §8.2). Weights
// are per (threshold, tau), thresholds-major (u_ji at j * n_tau + i), or per threshold
// with the tau averaged (u_j applies to (1/n_tau) sum_i c_(r_j, tau_i), Kuhnen's form):
// the form follows from the number of weights (n_r, or n_r n_tau). No operators (every
// span empty) is no creep. The coefficients come from the run's sample period.
template <class T>
struct CreepParams {
  Span<const T> thresholds;      // r_j >= 0, strictly increasing (input axis, volts)
  Span<const T> time_constants;  // tau_i > 0, finite (s)
  Span<const T> weights;         // u: n_r (tau averaged) or n_r n_tau (per tau)
  T sample_period = std::numeric_limits<T>::quiet_NaN();  // s; required with operators

  bool empty() const noexcept { return thresholds.empty() && time_constants.empty() && weights.empty(); }
  std::size_t operators() const noexcept { return thresholds.size() * time_constants.size(); }
  bool averaged() const noexcept { return time_constants.size() > 1 && weights.size() == thresholds.size(); }
};

// Everything a creep operator must satisfy, checked once at configuration: thresholds
// finite, >= 0 and strictly increasing, time constants finite and > 0, weights finite
// and as many as n_r or n_r n_tau, and a finite sample period > 0.
template <class T>
[[nodiscard]] Error validate_creep(const CreepParams<T>& p) noexcept {
  if (p.empty()) return {};
  if (p.thresholds.empty()) return make_error(Errc::empty, "creep.thresholds");
  if (p.time_constants.empty()) return make_error(Errc::empty, "creep.time_constants");
  for (std::size_t j = 0; j < p.thresholds.size(); ++j) {
    const T r = p.thresholds[j];
    if (!std::isfinite(r)) return make_error(Errc::not_finite, "creep.thresholds", j, static_cast<double>(r));
    if (!(r >= T(0))) return make_error(Errc::negative_threshold, "creep.thresholds", j, static_cast<double>(r));
    if (j > 0 && !(r > p.thresholds[j - 1]))
      return make_error(Errc::thresholds_not_increasing, "creep.thresholds", j, static_cast<double>(r));
  }
  for (std::size_t i = 0; i < p.time_constants.size(); ++i) {
    const T tau = p.time_constants[i];
    if (!(std::isfinite(tau) && tau > T(0)))
      return make_error(Errc::bad_time_constant, "creep.time_constants", i, static_cast<double>(tau));
  }
  const std::size_t nr = p.thresholds.size(), nw = p.weights.size();
  if (nw != nr && nw != p.operators())
    return make_error(Errc::size_mismatch, "creep.weights", p.operators(), static_cast<double>(nw));
  for (std::size_t k = 0; k < nw; ++k)
    if (!std::isfinite(p.weights[k])) return make_error(Errc::not_finite, "creep.weights", k, static_cast<double>(p.weights[k]));
  if (!(std::isfinite(p.sample_period) && p.sample_period > T(0)))
    return make_error(Errc::bad_sample_period, "creep.sample_period", no_index, static_cast<double>(p.sample_period));
  return {};
}

// The elementary creep operators of one CreepParams (n_r n_tau states), their weighted
// sum K and their update. N is the capacity in operators (dynamic_size: tools). Sample k:
// output() is K_k, which depends on x up to k - 1 only; advance(x_k) then moves the
// states. relax(x) puts every state at rest at x (d_r(x - c) = 0).
template <class T, std::size_t N = dynamic_size>
class CreepBank {
 public:
  [[nodiscard]] Error configure(const CreepParams<T>& p) {
    if (Error e = validate_creep(p)) return e;
    const std::size_t nr = p.thresholds.size(), nt = p.time_constants.size(), n = p.operators();
    if (!resize_storage<T, N>(r_, n)) return make_error(Errc::over_capacity, "creep.weights", N, static_cast<double>(n));
    for (Storage<T, N>* s : {&a_, &u_, &c_}) (void)resize_storage<T, N>(*s, n);
    const bool avg = p.weights.size() == nr && nt > 1;
    for (std::size_t j = 0; j < nr; ++j)
      for (std::size_t i = 0; i < nt; ++i) {
        const std::size_t k = j * nt + i;
        r_[k] = p.thresholds[j];
        a_[k] = creep_coefficient(p.sample_period, p.time_constants[i]);
        u_[k] = avg ? p.weights[j] / static_cast<T>(nt) : p.weights[k];
      }
    relax(T(0));
    return {};
  }

  std::size_t size() const noexcept { return c_.size(); }
  bool empty() const noexcept { return c_.size() == 0; }

  // Every state at rest at x as reached from 0 long ago (the plays' virgin state):
  // c = max(x - r, min(x + r, 0)) = d_r(x), the state a virgin play of threshold r has
  // after x, so the creep states agree with the plays they shadow (c_(r, tau) -> p_r at rest).
  void relax(T x) noexcept {
    for (std::size_t k = 0; k < c_.size(); ++k) c_[k] = creep_dead_band(x, r_[k]);
  }
  // K_k = sum u c (the states before this sample's input).
  T output() const noexcept {
    T s = 0;
    for (std::size_t k = 0; k < c_.size(); ++k) s += u_[k] * c_[k];
    return s;
  }
  // The states after input x was held for one sample.
  void advance(T x) noexcept {
    for (std::size_t k = 0; k < c_.size(); ++k) c_[k] = creep_update(c_[k], x, r_[k], a_[k]);
  }
  // K_k, then advance with x_k.
  T step(T x) noexcept {
    const T k = output();
    advance(x);
    return k;
  }

  Span<const T> state() const noexcept { return {c_.data(), c_.size()}; }
  void set_state(Span<const T> s) noexcept {
    for (std::size_t k = 0; k < c_.size() && k < s.size(); ++k) c_[k] = s[k];
  }
  Span<const T> weights() const noexcept { return {u_.data(), u_.size()}; }  // per operator
  Span<const T> coefficients() const noexcept { return {a_.data(), a_.size()}; }

 private:
  Storage<T, N> r_{}, a_{}, u_{}, c_{};
};

}  // namespace pihyst
