#pragma once
// Conditioning of a PI model: the cumulative sums S_k = sum_{j<=k} w_j are the slopes
// of every branch (plays join in index order), so their sign pattern decides which
// inverse exists. Allocation-free for fixed N, so it can run every sample when the
// weights depend on the rate.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

#include "pihyst/error.hpp"
#include "pihyst/span.hpp"

namespace pihyst {

enum class SlopeSign : std::uint8_t { negative, zero, positive };

enum class SignPattern : std::uint8_t {
  well_conditioned,    // every S_k > 0: eq (9) inverts the model
  nonpositive_prefix,  // S_k < 0 for k < z, S_k = 0 for z <= k < m, S_k > 0 for k >= m
  unsupported,         // anything else (several turning points, or no positive slope)
};

// Default relative tolerance for "S_k = 0": |S_k| <= tol * max_k |S_k|.
// 64 machine epsilons: 1.4e-14 for double, 7.6e-6 for float.
template <class T>
constexpr T default_zero_tolerance() noexcept {
  return T(64) * std::numeric_limits<T>::epsilon();
}

template <class T, std::size_t N = dynamic_size>
struct Conditioning {
  Storage<T, N> cumulative{};       // S
  Storage<SlopeSign, N> sign{};
  SignPattern pattern = SignPattern::unsupported;
  std::size_t first_zero = 0;      // z: first S_k = 0 before m (== m when none)
  std::size_t first_positive = 0;  // m: first S_k > 0 of the positive tail (== size when none)
  std::size_t offending = no_index;  // first index that breaks the supported pattern
  T zero_threshold = T(0);          // absolute threshold used for "S_k = 0"

  bool well_conditioned() const noexcept { return pattern == SignPattern::well_conditioned; }
  std::size_t size() const noexcept { return cumulative.size(); }
  // Sizes the storage (configuration time, dynamic size only).
  bool prepare(std::size_t n) {
    return resize_storage<T, N>(cumulative, n) && resize_storage<SlopeSign, N>(sign, n);
  }
};

// The pattern, z, m and the offending index from the first n signs already in `out`: the
// walk of analyse_conditioning, and how a rate law's intervals (rate_intervals.hpp) classify
// the signs S has on each of them.
template <class T, std::size_t N>
void classify_sign_pattern(Conditioning<T, N>& out, std::size_t n) noexcept {
  // Walk the expected order: negatives, then zeros, then positives to the end.
  std::size_t k = 0;
  while (k < n && out.sign[k] == SlopeSign::negative) ++k;
  out.first_zero = k;
  while (k < n && out.sign[k] == SlopeSign::zero) ++k;
  out.first_positive = k;
  while (k < n && out.sign[k] == SlopeSign::positive) ++k;
  if (n == 0 || out.first_positive == n) {
    out.pattern = SignPattern::unsupported;
    out.offending = n == 0 ? no_index : n - 1;
    out.first_positive = n;
  } else if (k != n) {
    out.pattern = SignPattern::unsupported;
    out.offending = k;
  } else {
    out.pattern = out.first_positive == 0 ? SignPattern::well_conditioned : SignPattern::nonpositive_prefix;
    out.offending = no_index;
  }
}

// Fills `out` (already prepared to w.size()). rel_tol is the relative zero tolerance.
template <class T, std::size_t N>
void analyse_conditioning(Span<const T> w, T rel_tol, Conditioning<T, N>& out) noexcept {
  const std::size_t n = out.cumulative.size() < w.size() ? out.cumulative.size() : w.size();
  T s = 0;
  T max_abs = 0;
  for (std::size_t k = 0; k < n; ++k) {
    s += w[k];
    out.cumulative[k] = s;
    max_abs = std::fabs(s) > max_abs ? std::fabs(s) : max_abs;
  }
  out.zero_threshold = rel_tol * max_abs;
  // zero where |S_k| <= threshold, else positive or negative (NaN: negative), without
  // a branch per element (this runs every sample for a rate law).
  static_assert(static_cast<int>(SlopeSign::zero) == 1 && static_cast<int>(SlopeSign::positive) == 2);
  for (std::size_t k = 0; k < n; ++k) {
    const T v = out.cumulative[k];
    const bool zero = std::fabs(v) <= out.zero_threshold;
    const bool positive = !zero && v > T(0);
    out.sign[k] = static_cast<SlopeSign>(static_cast<int>(zero) + 2 * static_cast<int>(positive));
  }
  classify_sign_pattern(out, n);
}

// The first k whose S_k is not positive (size() when every S_k > 0): where eq (9) fails.
template <class T, std::size_t N>
std::size_t first_nonpositive(const Conditioning<T, N>& c) noexcept {
  std::size_t k = 0;
  while (k < c.size() && c.sign[k] == SlopeSign::positive) ++k;
  return k;
}

// The refusal of eq (9) for a model that is not well conditioned (no error when it is).
template <class T, std::size_t N>
Error not_well_conditioned_error(const Conditioning<T, N>& c) noexcept {
  if (c.well_conditioned()) return {};
  const std::size_t k = first_nonpositive(c);
  return make_error(Errc::not_well_conditioned, "play.weights (S_k)", k,
                    k < c.size() ? static_cast<double>(c.cumulative[k]) : 0.0);
}

// The refusal for a pattern the mappings cannot handle (no error when supported).
template <class T, std::size_t N>
Error sign_pattern_error(const Conditioning<T, N>& c) noexcept {
  if (c.pattern != SignPattern::unsupported) return {};
  const std::size_t k = c.offending;
  return make_error(Errc::unsupported_sign_pattern, "play.weights (S_k)", k,
                    k < c.size() ? static_cast<double>(c.cumulative[k]) : 0.0);
}

}  // namespace pihyst
