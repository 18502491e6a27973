#pragma once
// Linear algebra on small square matrices (a few axes), for configuration only: the
// singular values (one-sided Jacobi) and the inverse (Gauss-Jordan). The core depends
// on the standard library alone, so no Eigen here. Matrices are a x a, row-major, packed
// (entry (i, j) at i * a + j), in caller-owned storage; nothing allocates.
#include <cmath>
#include <cstddef>
#include <limits>

#include "pihyst/span.hpp"

namespace pihyst {

// The singular values of the a x a matrix in `work` (overwritten), into sigma[0..a), by
// one-sided Jacobi rotations (Hestenes): rotate column pairs until every pair is
// orthogonal to round-off; the singular values are then the column norms. Accurate to
// round-off relative to sigma_max, small ones too (no normal equations, which would
// square the condition number). At most `max_sweeps` sweeps; a few suffice for a <= 8.
template <class T>
void singular_values(Span<T> work, std::size_t a, Span<T> sigma, int max_sweeps = 64) noexcept {
  auto at = [&](std::size_t i, std::size_t j) -> T& { return work[i * a + j]; };
  const T eps = std::numeric_limits<T>::epsilon();
  for (int sweep = 0; sweep < max_sweeps; ++sweep) {
    bool rotated = false;
    for (std::size_t p = 0; p + 1 < a; ++p)
      for (std::size_t q = p + 1; q < a; ++q) {
        T alpha = 0, beta = 0, gamma = 0;
        for (std::size_t i = 0; i < a; ++i) {
          alpha += at(i, p) * at(i, p);
          beta += at(i, q) * at(i, q);
          gamma += at(i, p) * at(i, q);
        }
        if (!(std::fabs(gamma) > eps * std::sqrt(alpha * beta))) continue;  // orthogonal (or a zero column)
        rotated = true;
        const T zeta = (beta - alpha) / (2 * gamma);
        const T t = (zeta >= 0 ? T(1) : T(-1)) / (std::fabs(zeta) + std::sqrt(T(1) + zeta * zeta));
        const T c = T(1) / std::sqrt(T(1) + t * t), s = c * t;
        for (std::size_t i = 0; i < a; ++i) {
          const T up = at(i, p), uq = at(i, q);
          at(i, p) = c * up - s * uq;
          at(i, q) = s * up + c * uq;
        }
      }
    if (!rotated) break;
  }
  for (std::size_t j = 0; j < a; ++j) {
    T s = 0;
    for (std::size_t i = 0; i < a; ++i) s += at(i, j) * at(i, j);
    sigma[j] = std::sqrt(s);
  }
}

// The inverse of the a x a matrix in `work` (overwritten) into `inv`, by Gauss-Jordan
// elimination with partial pivoting. False when a pivot is exactly 0 (singular); the
// caller checks the condition number first, so the result is accurate to about
// cond x epsilon.
template <class T>
bool invert(Span<T> work, std::size_t a, Span<T> inv) noexcept {
  auto m = [&](std::size_t i, std::size_t j) -> T& { return work[i * a + j]; };
  auto v = [&](std::size_t i, std::size_t j) -> T& { return inv[i * a + j]; };
  for (std::size_t i = 0; i < a; ++i)
    for (std::size_t j = 0; j < a; ++j) v(i, j) = i == j ? T(1) : T(0);
  for (std::size_t c = 0; c < a; ++c) {
    std::size_t p = c;
    for (std::size_t r = c + 1; r < a; ++r)
      if (std::fabs(m(r, c)) > std::fabs(m(p, c))) p = r;
    if (m(p, c) == T(0)) return false;
    if (p != c)
      for (std::size_t j = 0; j < a; ++j) {
        const T t = m(p, j);
        m(p, j) = m(c, j);
        m(c, j) = t;
        const T u = v(p, j);
        v(p, j) = v(c, j);
        v(c, j) = u;
      }
    const T d = m(c, c);
    for (std::size_t j = 0; j < a; ++j) {
      m(c, j) /= d;
      v(c, j) /= d;
    }
    for (std::size_t r = 0; r < a; ++r) {
      if (r == c) continue;
      const T f = m(r, c);
      if (f == T(0)) continue;
      for (std::size_t j = 0; j < a; ++j) {
        m(r, j) -= f * m(c, j);
        v(r, j) -= f * v(c, j);
      }
    }
  }
  return true;
}

}  // namespace pihyst
