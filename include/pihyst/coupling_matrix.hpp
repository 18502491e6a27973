#pragma once
// The static coupling map of a multi-axis stage, z = K g (math.md §9.1): g the axes' own
// displacements (each axis's hysteresis model), z what the sensors see, K an a x a matrix
// (typically 1-5 % off the diagonal). Validated once (math.md §9.3) and its inverse
// computed then, so a sample costs two small products and no solve. A is the capacity in
// axes (a <= A at run time), or dynamic_size for tools.
#include <cmath>
#include <cstddef>
#include <limits>
#include <utility>

#include "pihyst/error.hpp"
#include "pihyst/small_matrix.hpp"
#include "pihyst/span.hpp"

namespace pihyst {

// The largest condition number (2-norm) a coupling matrix may have (math.md §9.3); the
// text of Errc::ill_conditioned_matrix names it.
inline constexpr double max_coupling_condition = 1e6;

template <class T, std::size_t A = dynamic_size>
class CouplingMatrix {
  static constexpr std::size_t AA = A * A;  // dynamic_size stays dynamic

 public:
  // k: the a x a matrix, row-major (entry (i, j) at i * a + j), or empty for no coupling
  // (K = I). Refuses a wrong number of entries, a non-finite entry, a singular matrix and
  // a condition number above max_coupling_condition, each naming "coupling.matrix".
  [[nodiscard]] Error configure(Span<const T> k, std::size_t a) {
    if (a == 0) return make_error(Errc::empty, "axes");
    if (A != dynamic_size && a > A) return make_error(Errc::over_capacity, "axes", A, static_cast<double>(a));
    identity_ = true;
    condition_ = T(1);
    a_ = 0;
    if (k.empty()) {
      a_ = a;
      return {};
    }
    if (k.size() != a * a) return make_error(Errc::size_mismatch, "coupling.matrix", a * a, static_cast<double>(k.size()));
    T largest = 0;
    for (std::size_t i = 0; i < k.size(); ++i) {
      if (!std::isfinite(k[i])) return make_error(Errc::not_finite, "coupling.matrix", i, static_cast<double>(k[i]));
      largest = std::fmax(largest, std::fabs(k[i]));
    }
    const T inf = std::numeric_limits<T>::infinity();
    if (largest == T(0)) return make_error(Errc::singular_matrix, "coupling.matrix", no_index, static_cast<double>(inf));
    // The condition number does not depend on K's scale; scaled to max |k| = 1 no square overflows.
    Storage<T, AA> work{};
    Storage<T, A> sigma{};
    (void)resize_storage<T, AA>(work, a * a);
    (void)resize_storage<T, A>(sigma, a);
    for (std::size_t i = 0; i < a * a; ++i) work[i] = k[i] / largest;
    singular_values<T>(Span<T>(work), a, Span<T>(sigma));
    T hi = 0, lo = inf;
    for (std::size_t j = 0; j < a; ++j) {
      hi = std::fmax(hi, sigma[j]);
      lo = std::fmin(lo, sigma[j]);
    }
    const T cond = lo > T(0) ? hi / lo : inf;
    if (!(lo > T(64) * std::numeric_limits<T>::epsilon() * hi))
      return make_error(Errc::singular_matrix, "coupling.matrix", no_index, static_cast<double>(cond));
    if (static_cast<double>(cond) > max_coupling_condition)
      return make_error(Errc::ill_conditioned_matrix, "coupling.matrix", no_index, static_cast<double>(cond));
    (void)resize_storage<T, AA>(k_, a * a);
    (void)resize_storage<T, AA>(k_inv_, a * a);
    bool identity = true;
    for (std::size_t i = 0; i < a; ++i)
      for (std::size_t j = 0; j < a; ++j) {
        k_[i * a + j] = work[i * a + j] = k[i * a + j];
        identity = identity && k[i * a + j] == (i == j ? T(1) : T(0));
      }
    if (!invert<T>(Span<T>(work), a, Span<T>(k_inv_)))
      return make_error(Errc::singular_matrix, "coupling.matrix", no_index, static_cast<double>(cond));
    a_ = a;
    condition_ = cond;
    identity_ = identity;  // an exact identity costs nothing per sample
    return {};
  }

  std::size_t axes() const noexcept { return a_; }
  // No coupling: K = I, given as such or not at all. apply() and solve() then copy.
  bool identity() const noexcept { return identity_; }
  T condition_number() const noexcept { return condition_; }  // 2-norm; 1 for K = I
  T at(std::size_t i, std::size_t j) const noexcept { return identity_ ? T(i == j) : k_[i * a_ + j]; }
  T inverse_at(std::size_t i, std::size_t j) const noexcept { return identity_ ? T(i == j) : k_inv_[i * a_ + j]; }

  // z = K g (math.md §9.1): the coupled output of the axes' displacements g. z and g
  // must not overlap; both hold axes() values.
  void apply(const T* g, T* z) const noexcept {
    if (identity_) {
      for (std::size_t i = 0; i < a_; ++i) z[i] = g[i];
    } else {
      product(k_.data(), [g](std::size_t j) { return g[j]; }, z);
    }
  }
  // w = K^-1 z (math.md §9.2): the displacement each axis must make so that the
  // coupled output is z. w and z must not overlap.
  void solve(const T* z, T* w) const noexcept {
    solve([z](std::size_t j) { return z[j]; }, w);
  }
  // The same with z_j = z(j) (e.g. a member of each axis's input), read in place.
  template <class Z, class = decltype(std::declval<Z&>()(std::size_t{}))>
  void solve(Z&& z, T* w) const noexcept {
    if (identity_) {
      for (std::size_t i = 0; i < a_; ++i) w[i] = z(i);
    } else {
      product(k_inv_.data(), z, w);
    }
  }

 private:
  // y = M x, x_j = x(j); at the full capacity of a small fixed A with the size known to
  // the compiler, so the loops unroll (a third of the instructions for 3 axes).
  template <std::size_t S, class X>
  static void product_n(const T* m, std::size_t a, X& x, T* y) noexcept {
    const std::size_t n = S ? S : a;
    for (std::size_t i = 0; i < n; ++i) {
      T s = 0;
      for (std::size_t j = 0; j < n; ++j) s += m[i * n + j] * x(j);
      y[i] = s;
    }
  }
  template <class X>
  void product(const T* m, X&& x, T* y) const noexcept {
    if constexpr (A != dynamic_size && A <= 4) {
      if (a_ == A) return product_n<A>(m, a_, x, y);
    }
    product_n<0>(m, a_, x, y);
  }

  Storage<T, AA> k_{}, k_inv_{};
  std::size_t a_ = 0;
  bool identity_ = true;
  T condition_ = T(1);
};

}  // namespace pihyst
