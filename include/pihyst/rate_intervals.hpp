#pragma once
// The affine law's sign-pattern intervals (math.md §5.6). With w_k(v) = alpha_k + beta_k v
// (§5.1) every running sum S_k(v) = A_k + B_k v is affine in v, so the signs of S change
// only where v crosses a breakpoint -A_k / B_k: at most n breakpoints, n + 1 intervals. On
// one interval the sign pattern (§3.4) and Table I's path (eq 12) are fixed, and the points
// are affine in v: a_i(v) = a_i(alpha) + v a_i(beta) (eq 3 is linear in w), b_i likewise
// (eq 14 is linear in a, its c term constant). This table holds them per interval, derived
// once at configuration by the functions the compensator's per-sample derivation uses.
#include <cmath>
#include <cstddef>
#include <limits>
#include <utility>

#include "pihyst/conditioning.hpp"
#include "pihyst/error.hpp"
#include "pihyst/method.hpp"
#include "pihyst/singularity_free.hpp"
#include "pihyst/span.hpp"

namespace pihyst {

template <class T, std::size_t N = dynamic_size>
class RateIntervals {
  static constexpr std::size_t interval_capacity = N == dynamic_size ? dynamic_size : N + 1;

 public:
  // What the derivation finds for every rate inside one interval.
  struct Interval {
    SignPattern pattern = SignPattern::unsupported;  // of the interval's signs (§3.4)
    std::size_t first_zero = 0, first_positive = 0, offending = no_index;  // as in Conditioning
    bool invertible = false;       // the method inverts this pattern (and Table I's loop fits it)
    TableOnePoints<T> at_zero{};   // x_i, and a_i, b_i of the base weights alpha (with c)
    TableOnePoints<T> per_rate{};  // a_i, b_i of the slopes beta (c = 0): the parts times v
  };

  // alpha, beta: the law's base weights and slopes; r the play thresholds; the method
  // (classical, which inverts any pattern when accept_any, or singularity_free with c, its
  // major loop and the input range). Allocates for dynamic N only.
  [[nodiscard]] Error configure(Span<const T> alpha, Span<const T> beta, Span<const T> r, Method method,
                                bool accept_any, T c, MajorLoop<T> loop, T input_min, T input_max) {
    const std::size_t n = alpha.size();
    if (method != Method::classical && method != Method::singularity_free)
      return make_error(Errc::unsupported_method, "compensator.method", no_index, static_cast<double>(method));
    if (beta.size() != n || r.size() != n)
      return make_error(Errc::size_mismatch, "play.rate_slopes", n, static_cast<double>(beta.size()));
    if (!resize_storage<T, N>(bp_, n) || !resize_storage<std::size_t, N>(rank_, n) ||
        !resize_storage<T, N>(above_, n) || !resize_storage<Interval, interval_capacity>(iv_, n + 1))
      return make_error(Errc::over_capacity, "play.weights", N, static_cast<double>(n));
    // S_k = A_k + B_k v; its breakpoint, and its sign above it.
    Storage<std::size_t, N> order{};
    (void)resize_storage<std::size_t, N>(order, n);
    std::size_t count = 0;
    T a = 0, b = 0;
    for (std::size_t k = 0; k < n; ++k) {
      a += alpha[k];
      b += beta[k];
      const T at = -a / b;
      rank_[k] = no_index;
      if (b != T(0) && std::isfinite(at)) {
        bp_[k] = at;
        above_[k] = b > T(0) ? T(1) : T(-1);
        order[count++] = k;
      } else {  // one sign at every finite rate: sign() gives -above_ = sign(A_k) (+1 for 0)
        bp_[k] = std::numeric_limits<T>::infinity();
        above_[k] = a < T(0) ? T(1) : T(-1);
      }
    }
    for (std::size_t i = 1; i < count; ++i)  // by breakpoint (an insertion sort: n is small)
      for (std::size_t p = i; p > 0 && bp_[order[p]] < bp_[order[p - 1]]; --p) std::swap(order[p], order[p - 1]);
    Storage<T, N> sorted{};
    (void)resize_storage<T, N>(sorted, n);
    for (std::size_t i = 0; i < count; ++i) {
      sorted[i] = bp_[order[i]];
      rank_[order[i]] = i;
    }
    for (std::size_t i = 0; i < count; ++i) bp_[i] = sorted[i];
    count_ = count;
    // Each interval's signs, pattern and (singularity-free) path and points.
    Conditioning<T, N> cond{};
    TableOnePath<T, N> path{};
    if (!cond.prepare(n) || !path.prepare(n))
      return make_error(Errc::over_capacity, "play.weights", N, static_cast<double>(n));
    for (std::size_t j = 0; j <= count; ++j) {
      Interval& iv = iv_[j];
      for (std::size_t k = 0; k < n; ++k) cond.sign[k] = sign(k, j) > T(0) ? SlopeSign::positive : SlopeSign::negative;
      classify_sign_pattern(cond, n);
      iv.pattern = cond.pattern;
      iv.first_zero = cond.first_zero;
      iv.first_positive = cond.first_positive;
      iv.offending = cond.offending;
      if (method == Method::classical) {
        iv.invertible = accept_any || cond.pattern == SignPattern::well_conditioned;
      } else {
        iv.invertible = cond.pattern != SignPattern::unsupported &&
                        !compute_table_one_path<T, N>(r, cond, loop, input_min, input_max, path);
        if (iv.invertible) {
          table_one_points<T, N>(path, alpha, c, iv.at_zero);
          table_one_points<T, N>(path, beta, T(0), iv.per_rate);
        }
      }
    }
    return {};
  }

  // The interval of rate v: how many breakpoints lie at or below it (binary search over at
  // most n sorted values; a NaN rate gives 0).
  std::size_t find(T v) const noexcept {
    std::size_t lo = 0, hi = count_;
    while (lo < hi) {
      const std::size_t mid = lo + (hi - lo) / 2;
      if (bp_[mid] <= v) lo = mid + 1;
      else hi = mid;
    }
    return lo;
  }
  // S_k's sign (+1 or -1) inside interval j. At a breakpoint, or within round-off of one,
  // the S_k a sample computes may differ: the caller checks.
  T sign(std::size_t k, std::size_t j) const noexcept { return rank_[k] < j ? above_[k] : -above_[k]; }
  const Interval& interval(std::size_t j) const noexcept { return iv_[j]; }
  std::size_t size() const noexcept { return count_ + 1; }  // intervals
  // The sorted breakpoints -A_k / B_k.
  Span<const T> breakpoints() const noexcept { return {bp_.data(), count_}; }

 private:
  Storage<T, N> bp_{};               // sorted breakpoints (the first count_)
  Storage<std::size_t, N> rank_{};   // S_k's breakpoint's index in bp_ (no_index: none)
  Storage<T, N> above_{};            // S_k's sign above its breakpoint
  Storage<Interval, interval_capacity> iv_{};
  std::size_t count_ = 0;
};

}  // namespace pihyst
