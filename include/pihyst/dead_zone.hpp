#pragma once
// One-sided dead-zone operators and their weighted set, eq (4)-(5).
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

#include "pihyst/error.hpp"
#include "pihyst/lanes.hpp"
#include "pihyst/span.hpp"

namespace pihyst {

// eq (4): S_d[y] = max(y - d, 0) for d > 0, and y itself for d = 0.
template <class T>
constexpr T dead_zone(T y, T d) noexcept {
  return d > T(0) ? std::max(y - d, T(0)) : y;
}

// z = ws^T S_d[y], eq (5). Memoryless. Thresholds are only checked for finiteness
// (the model checks their order); the inverse set is of the same form.
template <class T, std::size_t M = dynamic_size>
class DeadZoneSet {
 public:
  [[nodiscard]] Error configure(Span<const T> thresholds, Span<const T> weights) {
    const std::size_t m = thresholds.size();
    if (m == 0) return make_error(Errc::empty, "dead_zone.thresholds");
    if (!resize_storage<T, M>(d_, m))
      return make_error(Errc::over_capacity, "dead_zone.thresholds", M, static_cast<double>(m));
    if (weights.size() != m)
      return make_error(Errc::size_mismatch, "dead_zone.weights", m, static_cast<double>(weights.size()));
    (void)resize_storage<T, M>(ws_, m);
    (void)resize_storage<T, M>(shift_, m);
    (void)resize_storage<T, M>(floor_, m);
    for (std::size_t j = 0; j < m; ++j) {
      if (!std::isfinite(thresholds[j]))
        return make_error(Errc::not_finite, "dead_zone.thresholds", j, static_cast<double>(thresholds[j]));
      if (!std::isfinite(weights[j]))
        return make_error(Errc::not_finite, "dead_zone.weights", j, static_cast<double>(weights[j]));
      d_[j] = thresholds[j];
      ws_[j] = weights[j];
      // eq (4) without a branch per sample: max(y - shift, floor) is max(y - d, 0) for
      // d > 0 and exactly y (y - 0, max with -inf) otherwise.
      const bool zone = thresholds[j] > T(0);
      shift_[j] = zone ? thresholds[j] : T(0);
      floor_[j] = zone ? T(0) : -std::numeric_limits<T>::infinity();
    }
    return {};
  }

  T apply(T y) const noexcept {
    if constexpr (M != dynamic_size)
      if (d_.size() == M) return apply_n(y, M);  // a set filled to its capacity: unrolled
    return apply_n(y, d_.size());
  }

  std::size_t size() const noexcept { return d_.size(); }
  Span<const T> thresholds() const noexcept { return {d_.data(), d_.size()}; }
  Span<const T> weights() const noexcept { return {ws_.data(), ws_.size()}; }
  // apply()'s branch-free form of eq (4): max(y - shift_j, floor_j) (a lane-parallel
  // caller, e.g. compensator_bank.hpp, evaluates the same terms in the same order).
  Span<const T> shifts() const noexcept { return {shift_.data(), shift_.size()}; }
  Span<const T> floors() const noexcept { return {floor_.data(), floor_.size()}; }

 private:
  T apply_n(T y, std::size_t m) const noexcept {
    T z = 0;
    for (std::size_t j = 0; j < m; ++j) z = mul_add(ws_[j], std::max(y - shift_[j], floor_[j]), z);
    return z;
  }

  Storage<T, M> d_{};
  Storage<T, M> ws_{};
  Storage<T, M> shift_{};  // d where d > 0, else 0
  Storage<T, M> floor_{};  // 0 where d > 0, else -inf
};

}  // namespace pihyst
