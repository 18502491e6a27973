#pragma once
// The outputs a rate-independent PI model can reach (math.md §1, §4): the envelope of
// the major loop. Along a monotone input segment every play is piecewise linear in x
// and starts to move at x = p_k +- r_k, so y = w^T H_r[x] (eq 3) takes its extremes at
// those points or at the segment's ends; the path start -> max -> min -> max -> min ->
// max visits every branch of the major loop, including the overshoots after each
// reversal at a range end (the turning points of an ill-conditioned model). The dead
// zone (eq 5) is increasing (its cumulative weights are > 0), so z's range is S_d of
// y's. Exact for the models of the paper (2 r_n <= the input span, so a sweep pins
// every play); an envelope of the major loop otherwise. Configuration time: O(n^2);
// for a rate law the compensator evaluates it once, at the initial weights.
#include <algorithm>
#include <cmath>
#include <cstddef>

#include "pihyst/creep.hpp"
#include "pihyst/dead_zone.hpp"
#include "pihyst/play_operator.hpp"
#include "pihyst/span.hpp"

namespace pihyst {

template <class T>
struct ReachableRange {
  T lo = T(0);
  T hi = T(0);
  T span() const noexcept { return hi - lo; }
};

// y range of w^T H_r over the major loop of [x_min, x_max] from the play states p0.
template <class T, std::size_t N>
ReachableRange<T> reachable_pi_range(Span<const T> r, Span<const T> w, Span<const T> p0, T x_min, T x_max) {
  const std::size_t n = r.size();
  Storage<T, N> p{};
  (void)resize_storage<T, N>(p, n);
  for (std::size_t k = 0; k < n; ++k) p[k] = p0.empty() ? T(0) : p0[k];
  ReachableRange<T> out;
  out.lo = out.hi = weighted_sum<T>(w, Span<const T>(p.data(), n));
  T x = p.size() ? p[0] : T(0);  // play 0 has threshold 0: its state is the last input
  const T ends[5] = {x_max, x_min, x_max, x_min, x_max};
  Storage<T, N> bp{};
  (void)resize_storage<T, N>(bp, n);
  for (T end : ends) {
    const T dir = end >= x ? T(1) : T(-1);
    // Where each play starts to move on this segment (fixed until it does: a play that
    // moves is behind the input), visited in the direction of motion, then the end.
    std::size_t count = 0;
    for (std::size_t k = 0; k < n; ++k) {
      const T b = p[k] + dir * r[k];
      if (dir * (b - x) > T(0) && dir * (b - end) < T(0)) bp[count++] = b;
    }
    std::sort(bp.begin(), bp.begin() + static_cast<std::ptrdiff_t>(count), [dir](T a, T b) { return dir * a < dir * b; });
    for (std::size_t i = 0; i <= count; ++i) {
      x = i < count ? bp[i] : end;
      for (std::size_t k = 0; k < n; ++k) p[k] = play(x, r[k], p[k]);
      const T y = weighted_sum<T>(w, Span<const T>(p.data(), n));
      out.lo = y < out.lo ? y : out.lo;
      out.hi = y > out.hi ? y : out.hi;
    }
  }
  return out;
}

// z range of the model: the dead zone applied to y's range.
template <class T, std::size_t M>
ReachableRange<T> reachable_output_range(const ReachableRange<T>& y, const DeadZoneSet<T, M>& dz) noexcept {
  return {dz.apply(y.lo), dz.apply(y.hi)};
}

// The input a model rests at before its first sample (the compensator's reset, a creep
// stage's rest): the point of the input range nearest 0.
template <class T>
constexpr T rest_input(T x_min, T x_max) noexcept {
  return x_min > T(0) ? x_min : (x_max < T(0) ? x_max : T(0));
}

// The interval of the creep operator's output K[x] (math.md §8.2) for inputs in
// [x_min, x_max] from rest at x0: each state c_ji stays between its start d_rj(x0) and
// [x_min + r_j, x_max - r_j] (it only moves towards x within the dead band r_j, §8.1), so
// K's interval is the weighted sum of those bounds. Configuration time: O(n_r n_tau).
template <class T>
ReachableRange<T> creep_output_interval(const CreepParams<T>& k, T x_min, T x_max, T x0) noexcept {
  ReachableRange<T> out;
  const std::size_t nr = k.thresholds.size(), nt = k.time_constants.size();
  if (nr == 0 || nt == 0) return out;
  const bool per_tau = k.weights.size() == nr * nt;
  for (std::size_t j = 0; j < nr; ++j) {
    const T r = k.thresholds[j], c0 = creep_dead_band(x0, r);
    const T lo = std::min(c0, x_min + r), hi = std::max(c0, x_max - r);
    for (std::size_t i = 0; i < (per_tau ? nt : 1); ++i) {
      const T u = per_tau ? k.weights[j * nt + i] : k.weights[j];
      out.lo += std::min(u * lo, u * hi);
      out.hi += std::max(u * lo, u * hi);
    }
  }
  return out;
}

// z range of the compound model z = S[H[x] + K[x]] (math.md §8.3) over its major loop,
// with creep from rest at rest_input: S of y's range widened by K's interval (an envelope;
// without creep, reachable_output_range's).
template <class T, std::size_t N, std::size_t M>
ReachableRange<T> reachable_model_range(Span<const T> r, Span<const T> w, Span<const T> p0, T x_min, T x_max,
                                        const DeadZoneSet<T, M>& dz, const CreepParams<T>& creep) {
  ReachableRange<T> y = reachable_pi_range<T, N>(r, w, p0, x_min, x_max);
  const ReachableRange<T> k = creep_output_interval(creep, x_min, x_max, rest_input(x_min, x_max));
  y = {y.lo + std::min(k.lo, T(0)), y.hi + std::max(k.hi, T(0))};
  return reachable_output_range(y, dz);
}

}  // namespace pihyst
