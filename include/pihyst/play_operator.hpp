#pragma once
// The play (backlash) operator, eq (1)-(2), and a bank of plays sharing one input.
#include <algorithm>
#include <cmath>
#include <cstddef>

#include "pihyst/error.hpp"
#include "pihyst/lanes.hpp"
#include "pihyst/span.hpp"

// No-alias qualifier of the per-sample kernels' pointers (GCC, Clang and MSVC spell it so).
#ifndef PIHYST_RESTRICT
#define PIHYST_RESTRICT __restrict
#endif

namespace pihyst {

// eq (1): p(t) = max(x(t) - r, min(x(t) + r, p(t - T))). With p(t - T) = y0 this is
// also the initial condition eq (2).
template <class T>
constexpr T play(T x, T r, T previous) noexcept {
  return std::max(x - r, std::min(x + r, previous));
}

namespace detail {
// The bodies of weighted_sum and update_plays_and_sum, for a count known at compile time
// (Fixed > 0) or at run time (Fixed = 0, count n). The order of additions (lanes.hpp):
// two W-lane partials a0, a1 over blocks of 2W elements, then one more W block into a0,
// then one W/2 block into h (W >= 4), the last elements serially into t;
// total = pairwise(a0 + a1) + (pairwise(h) + t). The reduction
// stays in registers (scalar writes into a vector's lanes, read back as a vector, would
// stall store forwarding).
template <class T, std::size_t W>
inline T pairwise(T (&v)[W]) noexcept {
  for (std::size_t h = W / 2; h > 0; h /= 2)
    for (std::size_t l = 0; l < h; ++l) v[l] += v[l + h];
  return v[0];
}

template <class T, std::size_t Fixed>
inline T dot(const T* w, const T* p, std::size_t n) noexcept {
  constexpr std::size_t W = vector_lanes<T>, H = W / 2;
  const std::size_t count = Fixed != 0 ? Fixed : n;
  std::size_t k = 0;
  T t = 0;
  T lanes[W];
#if defined(__GNUC__)
  if constexpr (simd_lanes<T>) {
    simd::V<T> a0{}, a1{};
    for (; k + 2 * W <= count; k += 2 * W) {
      a0 = simd::mul_add<T>(simd::load(w + k), simd::load(p + k), a0);
      a1 = simd::mul_add<T>(simd::load(w + k + W), simd::load(p + k + W), a1);
    }
    if (k + W <= count) {
      a0 = simd::mul_add<T>(simd::load(w + k), simd::load(p + k), a0);
      k += W;
    }
    T half[H] = {};
    if constexpr (H >= 2) {
      if (k + H <= count) {
        const simd::Half<T> h = simd::product<T>(simd::load_half(w + k), simd::load_half(p + k));
        std::memcpy(half, &h, sizeof h);
        k += H;
      }
    }
    for (; k < count; ++k) t = mul_add(w[k], p[k], t);
    const simd::V<T> v = a0 + a1;
    std::memcpy(lanes, &v, sizeof v);
    return pairwise(lanes) + (pairwise(half) + t);
  }
#endif
  T a0[W] = {}, a1[W] = {};
  for (; k + 2 * W <= count; k += 2 * W)
    for (std::size_t l = 0; l < W; ++l) {
      a0[l] = mul_add(w[k + l], p[k + l], a0[l]);
      a1[l] = mul_add(w[k + W + l], p[k + W + l], a1[l]);
    }
  if (k + W <= count) {
    for (std::size_t l = 0; l < W; ++l) a0[l] = mul_add(w[k + l], p[k + l], a0[l]);
    k += W;
  }
  T half[H] = {};
  if (H >= 2 && k + H <= count) {
    for (std::size_t l = 0; l < H; ++l) half[l] = product(w[k + l], p[k + l]);
    k += H;
  }
  for (; k < count; ++k) t = mul_add(w[k], p[k], t);
  for (std::size_t l = 0; l < W; ++l) lanes[l] = a0[l] + a1[l];
  return pairwise(lanes) + (pairwise(half) + t);
}

template <class T, std::size_t Fixed>
inline T plays_and_sum(T x, const T* PIHYST_RESTRICT r, T* PIHYST_RESTRICT s, const T* PIHYST_RESTRICT w,
                       std::size_t n) noexcept {
  constexpr std::size_t W = vector_lanes<T>, H = W / 2;
  const std::size_t count = Fixed != 0 ? Fixed : n;
  std::size_t k = 0;
  T t = 0;
  T lanes[W];
#if defined(__GNUC__)
  if constexpr (simd_lanes<T>) {
    // Explicit vectors: after inlining into a class the compiler cannot prove that the
    // states alias none of the thresholds and weights, and would stay scalar.
    using V = simd::V<T>;
    const V xv = V{} + x;
    V a0{}, a1{};
    auto block = [&](std::size_t i, V& a) {
      const V rv = simd::load(r + i);
      const V p = simd::max<T>(xv - rv, simd::min<T>(xv + rv, simd::load(s + i)));  // eq (1)
      simd::store(s + i, p);
      a = simd::mul_add<T>(simd::load(w + i), p, a);
    };
    for (; k + 2 * W <= count; k += 2 * W) {
      block(k, a0);
      block(k + W, a1);
    }
    if (k + W <= count) {
      block(k, a0);
      k += W;
    }
    T half[H] = {};
    if constexpr (H >= 2) {
      if (k + H <= count) {  // e.g. plays 8-11 of 12 floats with 8-float vectors
        using HV = simd::Half<T>;
        const HV xh = HV{} + x;
        const HV rv = simd::load_half(r + k);
        const HV p = simd::max<T>(xh - rv, simd::min<T>(xh + rv, simd::load_half(s + k)));  // eq (1)
        std::memcpy(s + k, &p, sizeof p);
        const HV h = simd::product<T>(simd::load_half(w + k), p);
        std::memcpy(half, &h, sizeof h);
        k += H;
      }
    }
    for (; k < count; ++k) {
      const T p = play(x, r[k], s[k]);
      s[k] = p;
      t = mul_add(w[k], p, t);
    }
    const V v = a0 + a1;
    std::memcpy(lanes, &v, sizeof v);
    return pairwise(lanes) + (pairwise(half) + t);
  }
#endif
  T a0[W] = {}, a1[W] = {};
  auto block = [&](std::size_t i, T (&a)[W]) {
    for (std::size_t l = 0; l < W; ++l) {
      const T p = play(x, r[i + l], s[i + l]);
      s[i + l] = p;
      a[l] = mul_add(w[i + l], p, a[l]);
    }
  };
  for (; k + 2 * W <= count; k += 2 * W) {
    block(k, a0);
    block(k + W, a1);
  }
  if (k + W <= count) {
    block(k, a0);
    k += W;
  }
  T half[H] = {};
  if (H >= 2 && k + H <= count) {
    for (std::size_t l = 0; l < H; ++l) {
      const T p = play(x, r[k + l], s[k + l]);
      s[k + l] = p;
      half[l] = product(w[k + l], p);
    }
    k += H;
  }
  for (; k < count; ++k) {
    const T p = play(x, r[k], s[k]);
    s[k] = p;
    t = mul_add(w[k], p, t);
  }
  for (std::size_t l = 0; l < W; ++l) lanes[l] = a0[l] + a1[l];
  return pairwise(lanes) + (pairwise(half) + t);
}
}  // namespace detail

// Weighted sum of play states: the PI operator output, eq (3), in the order of
// detail::dot (identical to the fused update below). Cap as for update_plays_and_sum.
template <class T, std::size_t Cap = dynamic_size>
inline T weighted_sum(Span<const T> w, Span<const T> p) noexcept {
  if constexpr (Cap != dynamic_size)
    if (w.size() == Cap) return detail::dot<T, Cap>(w.data(), p.data(), Cap);
  return detail::dot<T, 0>(w.data(), p.data(), w.size());
}

// n plays with thresholds r and states s advanced by x (eq 1), returning sum_k w_k s_k
// (eq 3) in the order of weighted_sum: the per-sample kernel of every PI operator.
// Cap is the storage's capacity: a bank filled to it (the usual fixed-size case) runs
// a loop of compile-time length. r, s and w must not overlap.
template <class T, std::size_t Cap = dynamic_size>
inline T update_plays_and_sum(T x, const T* r, T* s, const T* w, std::size_t n) noexcept {
  if constexpr (Cap != dynamic_size)
    if (n == Cap) return detail::plays_and_sum<T, Cap>(x, r, s, w, Cap);
  return detail::plays_and_sum<T, 0>(x, r, s, w, n);
}

// N plays driven by the same input. Thresholds are only checked for finiteness here:
// the inverse of an ill-conditioned model has unordered (even negative) thresholds,
// which the paper's failure example needs; PiModel checks the model's own ordering.
template <class T, std::size_t N = dynamic_size>
class PlayBank {
 public:
  // Empty `initial` means every play starts at 0.
  [[nodiscard]] Error configure(Span<const T> thresholds, Span<const T> initial = {}) {
    const std::size_t n = thresholds.size();
    if (n == 0) return make_error(Errc::empty, "play.thresholds");
    if (!resize_storage<T, N>(r_, n))
      return make_error(Errc::over_capacity, "play.thresholds", N, static_cast<double>(n));
    if (!initial.empty() && initial.size() != n)
      return make_error(Errc::size_mismatch, "play.initial", n, static_cast<double>(initial.size()));
    (void)resize_storage<T, N>(initial_, n);
    (void)resize_storage<T, N>(state_, n);
    for (std::size_t k = 0; k < n; ++k) {
      if (!std::isfinite(thresholds[k]))
        return make_error(Errc::not_finite, "play.thresholds", k, static_cast<double>(thresholds[k]));
      r_[k] = thresholds[k];
      const T y0 = initial.empty() ? T(0) : initial[k];
      if (!std::isfinite(y0)) return make_error(Errc::not_finite, "play.initial", k, static_cast<double>(y0));
      initial_[k] = y0;
    }
    reset();
    return {};
  }

  // Back to the initial states (the next update applies eq (2)).
  void reset() noexcept { state_ = initial_; }

  void update(T x) noexcept {
    for (std::size_t k = 0; k < r_.size(); ++k) state_[k] = play(x, r_[k], state_[k]);
  }

  // update(x) fused with the weighted sum of the new states (eq 3), one pass over the
  // plays; and with two sums (w_a, w_b). Same order of additions as weighted_sum.
  T update_and_sum(T x, const T* w) noexcept { return update_plays_and_sum<T, N>(x, r_.data(), state_.data(), w, r_.size()); }
  void update_and_sum(T x, const T* w_a, const T* w_b, T& sum_a, T& sum_b) noexcept {
    sum_a = update_and_sum(x, w_a);
    sum_b = weighted_sum<T, N>(Span<const T>(w_b, r_.size()), state());
  }

  // Overwrite the states (same size as the bank). Used to resynchronise an inverse.
  void set_state(Span<const T> s) noexcept {
    for (std::size_t k = 0; k < state_.size() && k < s.size(); ++k) state_[k] = s[k];
  }

  // Overwrite the thresholds (same size as the bank), keeping the states: a rate-dependent
  // inverse re-derives r' every sample. No allocation, no validation (the caller checks
  // finiteness); used by the Compensator with a rate law.
  void set_thresholds(Span<const T> r) noexcept {
    for (std::size_t k = 0; k < r_.size() && k < r.size(); ++k) r_[k] = r[k];
  }

  std::size_t size() const noexcept { return r_.size(); }
  Span<const T> thresholds() const noexcept { return {r_.data(), r_.size()}; }
  Span<const T> state() const noexcept { return {state_.data(), state_.size()}; }
  Span<const T> initial() const noexcept { return {initial_.data(), initial_.size()}; }

 private:
  Storage<T, N> r_{};
  Storage<T, N> initial_{};
  Storage<T, N> state_{};
};

// The Prandtl-Ishlinskii operator y = w^T H_r[x, y0], eq (3).
template <class T, std::size_t N = dynamic_size>
class PiOperator {
 public:
  [[nodiscard]] Error configure(Span<const T> thresholds, Span<const T> weights,
                                Span<const T> initial = {}) {
    if (Error e = bank_.configure(thresholds, initial)) return e;
    if (weights.size() != thresholds.size())
      return make_error(Errc::size_mismatch, "play.weights", thresholds.size(),
                        static_cast<double>(weights.size()));
    (void)resize_storage<T, N>(w_, weights.size());
    for (std::size_t k = 0; k < weights.size(); ++k) {
      if (!std::isfinite(weights[k])) return make_error(Errc::not_finite, "play.weights", k, static_cast<double>(weights[k]));
      w_[k] = weights[k];
    }
    return {};
  }

  void reset() noexcept { bank_.reset(); }
  T step(T x) noexcept { return bank_.update_and_sum(x, w_.data()); }  // one pass
  T output() const noexcept { return weighted_sum<T>(weights(), bank_.state()); }

  // Overwrite the weights (same size), keeping the play states. No allocation, no
  // validation (the caller checks finiteness); used by rate-dependent models.
  void set_weights(Span<const T> w) noexcept {
    for (std::size_t k = 0; k < w_.size() && k < w.size(); ++k) w_[k] = w[k];
  }

  Span<const T> weights() const noexcept { return {w_.data(), w_.size()}; }
  PlayBank<T, N>& bank() noexcept { return bank_; }
  const PlayBank<T, N>& bank() const noexcept { return bank_; }

 private:
  PlayBank<T, N> bank_{};
  Storage<T, N> w_{};
};

}  // namespace pihyst
