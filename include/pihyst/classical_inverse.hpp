#pragma once
// Kuhnen's closed-form inverse, eq (7) and (9). The inverse of a PI operator is again a
// PI operator (thresholds r', weights w', initial states y'0); the inverse of a
// dead-zone set is a dead-zone set (d', ws'). Valid only when every S_k > 0.
#include <cmath>
#include <cstddef>
#include <functional>
#include <limits>

#include "pihyst/conditioning.hpp"
#include "pihyst/dead_zone.hpp"
#include "pihyst/error.hpp"
#include "pihyst/model.hpp"
#include "pihyst/play_operator.hpp"
#include "pihyst/span.hpp"

namespace pihyst {

namespace detail {
// Whether [a, a + n) and [b, b + n) share an element (std::less: a total order on pointers).
template <class T>
bool ranges_overlap(const T* a, const T* b, std::size_t n) noexcept {
  const std::less<const T*> lt;
  return n != 0 && lt(a, b + n) && lt(b, a + n);
}
}  // namespace detail

// eq (9) for play k >= 1 from the running sums S_k, S_{k-1} and sum_{j<=k} w_j r_j (play 0:
// w'_0 = 1/w_0, r'_0 = 0): the one home of its arithmetic, for inverse_weights below and a
// rate law's fused per-sample derivation (compensator.hpp).
template <class T>
constexpr T inverse_weight(T w_k, T s_k, T s_prev) noexcept {
  return -w_k / (s_k * s_prev);
}
template <class T>
constexpr T inverse_threshold(T s_k, T r_k, T wr_k) noexcept {
  return s_k * r_k - wr_k;
}

// eq (9): w'_0 = 1/w_0, w'_k = -w_k / (S_k S_{k-1}), r'_k = sum_{j<=k} w_j (r_k - r_j).
// Computed as written, whatever the signs (the paper's failure example needs that);
// a zero S_k gives a non-finite weight, which callers must check. O(n), no allocation.
// All spans have the size of w. An output may be an input (in place: the same first
// element); outputs that overlap an input otherwise, or each other, get NaN, which the
// callers' finiteness checks refuse.
template <class T>
void inverse_weights(Span<const T> w, Span<const T> r, Span<T> w_inv, Span<T> r_inv) noexcept {
  const std::size_t n = w.size();
  const T* in[2] = {w.data(), r.data()};
  const T* out[2] = {w_inv.data(), r_inv.data()};
  bool in_place = false, tangled = detail::ranges_overlap(out[0], out[1], n);
  for (const T* o : out)
    for (const T* i : in) {
      if (o == i && n != 0) in_place = true;
      else if (detail::ranges_overlap(o, i, n)) tangled = true;
    }
  if (tangled) {
    for (std::size_t k = 0; k < n; ++k) w_inv[k] = r_inv[k] = std::numeric_limits<T>::quiet_NaN();
    return;
  }
  if (in_place) {
    // One pass, each w_k and r_k read before its place is written.
    T s = 0, wr = 0;
    for (std::size_t k = 0; k < n; ++k) {
      const T wk = w[k], rk = r[k], s_prev = s;
      s += wk;
      wr += wk * rk;
      w_inv[k] = k == 0 ? T(1) / wk : inverse_weight(wk, s, s_prev);
      r_inv[k] = k == 0 ? T(0) : inverse_threshold(s, rk, wr);
    }
    return;
  }
  // Two passes: the running sums S_k and sum_{j<=k} w_j r_j (serial), parked in the
  // outputs (which is why they must not be the inputs here), then the divisions, which
  // do not depend on each other (they vectorise).
  T s = 0;
  T wr = 0;
  for (std::size_t k = 0; k < n; ++k) {
    s += w[k];
    wr += w[k] * r[k];
    w_inv[k] = s;   // S_k
    r_inv[k] = wr;  // sum_{j<=k} w_j r_j
  }
  for (std::size_t k = n; k-- > 1;) {
    const T s_k = w_inv[k];
    r_inv[k] = inverse_threshold(s_k, r[k], r_inv[k]);
    w_inv[k] = inverse_weight(w[k], s_k, w_inv[k - 1]);
  }
  if (n != 0) {
    w_inv[0] = T(1) / w[0];
    r_inv[0] = T(0);  // exactly, r'_0 = w_0 (r_0 - r_0)
  }
}

// eq (9): y'0_k = S_k y0_k + sum_{j>k} w_j y0_j, the inverse's play states that
// correspond to forward play states y0. The same map keeps an inverse in step with a
// forward model at any time, not only at t = 0.
template <class T>
void inverse_states(Span<const T> w, Span<const T> p, Span<T> q) noexcept {
  const std::size_t n = w.size();
  T tail = 0;  // sum_{j>k} w_j p_j
  T s = 0;
  for (std::size_t k = 0; k < n; ++k) s += w[k];
  for (std::size_t i = n; i-- > 0;) {
    q[i] = s * p[i] + tail;
    tail += w[i] * p[i];
    s -= w[i];
  }
}

// The inverse of a dead-zone set: y = ws'^T S_d'[z]. Needs cumulative ws > 0.
template <class T, std::size_t M>
[[nodiscard]] Error invert_dead_zone(const DeadZoneSet<T, M>& dz, DeadZoneSet<T, M>& out) {
  Storage<T, M> w_inv{}, d_inv{};
  (void)resize_storage<T, M>(w_inv, dz.size());
  (void)resize_storage<T, M>(d_inv, dz.size());
  T s = 0;
  for (std::size_t j = 0; j < dz.size(); ++j) {
    s += dz.weights()[j];
    if (!(s > T(0))) return make_error(Errc::dead_zone_not_invertible, "dead_zone.weights", j, static_cast<double>(s));
  }
  inverse_weights<T>(dz.weights(), dz.thresholds(), w_inv, d_inv);
  return out.configure(Span<const T>(d_inv), Span<const T>(w_inv));
}

// Gamma^{-1}[z] = w'^T H_r'[ ws'^T S_d'[z], y'0 ], eq (7).
template <class T, std::size_t N = dynamic_size, std::size_t M = dynamic_size>
class ClassicalInverse {
 public:
  // Refuses a model whose S is not all positive (the inverse does not exist there).
  [[nodiscard]] Error configure(const ModelParams<T>& p, T zero_tolerance = default_zero_tolerance<T>()) {
    if (Error e = validate_model(p)) return e;
    Conditioning<T, N> cond;
    if (!cond.prepare(p.play_weights.size()))
      return make_error(Errc::over_capacity, "play.weights", N, static_cast<double>(p.play_weights.size()));
    analyse_conditioning<T, N>(p.play_weights, zero_tolerance, cond);
    if (Error e = not_well_conditioned_error(cond)) return e;
    return configure_unchecked(p);
  }

  // eq (9) applied whatever the sign pattern: reproduces the paper's Fig. 5 failure.
  // Only a non-finite inverse weight (an exactly zero S_k) is refused.
  [[nodiscard]] Error configure_unchecked(const ModelParams<T>& p) {
    if (Error e = validate_model(p)) return e;
    if (Error e = check_reachable_initial(p)) return e;
    DeadZoneSet<T, M> dz;
    if (Error e = dz.configure(p.dz_thresholds, p.dz_weights)) return e;
    if (Error e = invert_dead_zone(dz, dz_inv_)) return e;
    const std::size_t n = p.play_weights.size();
    Storage<T, N> w_inv{}, r_inv{}, q0{}, p0{};
    if (!resize_storage<T, N>(w_inv, n))
      return make_error(Errc::over_capacity, "play.weights", N, static_cast<double>(n));
    (void)resize_storage<T, N>(r_inv, n);
    (void)resize_storage<T, N>(q0, n);
    (void)resize_storage<T, N>(p0, n);
    for (std::size_t k = 0; k < n; ++k) p0[k] = p.play_initial.empty() ? T(0) : p.play_initial[k];
    inverse_weights<T>(p.play_weights, p.play_thresholds, w_inv, r_inv);
    inverse_states<T>(p.play_weights, p0, q0);
    for (std::size_t k = 0; k < n; ++k)
      if (!std::isfinite(w_inv[k])) return make_error(Errc::not_well_conditioned, "play.weights (S_k)", k, 0.0);
    return pi_inv_.configure(r_inv, w_inv, q0);
  }

  void reset() noexcept { pi_inv_.reset(); }
  // One sample: desired displacement z -> input x.
  T step(T z) noexcept { return pi_inv_.step(dz_inv_.apply(z)); }
  // The two halves, for pipelines that map y in between (singularity-free).
  T dead_zone_inverse(T z) const noexcept { return dz_inv_.apply(z); }

  const PiOperator<T, N>& pi_inverse() const noexcept { return pi_inv_; }
  const DeadZoneSet<T, M>& dead_zone_inverse() const noexcept { return dz_inv_; }

 private:
  DeadZoneSet<T, M> dz_inv_{};
  PiOperator<T, N> pi_inv_{};
};

}  // namespace pihyst
