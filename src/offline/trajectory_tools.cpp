#include "pihyst/offline/trajectory_tools.hpp"


#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include "pihyst/play_operator.hpp"

namespace pihyst::offline {

ExtremumTargets next_extremum_targets(const std::vector<double>& z, double tolerance) {
  const std::size_t n = z.size();
  ExtremumTargets t;
  t.value.assign(n, n ? z.back() : 0.0);
  t.known.assign(n, 0);
  if (n == 0) return t;
  if (!(tolerance >= 0)) {
    const auto [lo, hi] = std::minmax_element(z.begin(), z.end());
    tolerance = default_turn_tolerance * std::fmax(*hi - *lo, std::fmax(std::fabs(*lo), std::fabs(*hi)));
  }
  // Zig-zag: a turning point is an extremum that the set-points then leave by more than
  // the tolerance, so round-off wiggles on a flat stretch are no turns; on a plateau
  // the turn is its last sample (the samples before it target the same value).
  std::vector<unsigned char> turn(n, 0);
  int dir = 0;
  std::size_t cand = 0;
  for (std::size_t i = 1; i < n; ++i) {
    if (dir == 0) {
      if (std::fabs(z[i] - z[0]) > tolerance) {
        dir = z[i] > z[0] ? 1 : -1;
        cand = i;
      }
    } else if (dir * (z[i] - z[cand]) >= 0) {
      cand = i;
    } else if (dir * (z[cand] - z[i]) > tolerance) {
      turn[cand] = 1;
      dir = -dir;
      cand = i;
    }
  }
  for (std::size_t i = n; i-- > 0;) {
    if (turn[i]) {
      t.value[i] = z[i];
      t.known[i] = 1;
    } else if (i + 1 < n) {
      t.value[i] = t.value[i + 1];
      t.known[i] = t.known[i + 1];
    }
  }
  return t;
}

std::vector<double> random_ramps(std::uint64_t seed, std::size_t extrema, double lo, double hi, double start,
                                 std::size_t samples_per_ramp, double min_swing) {
  if (!(hi - lo > 2 * min_swing) || samples_per_ramp == 0) throw std::invalid_argument("random_ramps: bad range");
  std::mt19937_64 rng(seed);
  std::vector<double> z{start};
  double from = start;
  int dir = 1;
  for (std::size_t e = 0; e < extrema; ++e) {
    // the next extremum in direction dir, at least min_swing away (flip if no room)
    if ((dir > 0 && hi - from < min_swing) || (dir < 0 && from - lo < min_swing)) dir = -dir;
    const double a = dir > 0 ? from + min_swing : lo, b = dir > 0 ? hi : from - min_swing;
    const double to = std::uniform_real_distribution<double>(a, b)(rng);
    for (std::size_t k = 1; k <= samples_per_ramp; ++k)
      z.push_back(from + (to - from) * static_cast<double>(k) / static_cast<double>(samples_per_ramp));
    from = to;
    dir = -dir;
  }
  return z;
}

std::size_t memory_wiped_at(const std::vector<double>& x, double r_max) {
  if (x.empty() || !(r_max > 0)) return 0;
  double lo = x[0] - r_max, hi = x[0] + r_max;
  const double tol = 2e-3 * r_max;
  for (std::size_t i = 0; i < x.size(); ++i) {
    lo = play(x[i], r_max, lo);
    hi = play(x[i], r_max, hi);
    if (std::fabs(hi - lo) <= tol) return i;
  }
  return x.size();
}

RecordStart record_start(const std::vector<double>& t, const std::vector<double>& x, double r_max, double skip_start) {
  RecordStart s;
  if (!std::isnan(skip_start)) {
    while (skip_start > 0 && s.fit_from < t.size() && t[s.fit_from] - t[0] < skip_start) ++s.fit_from;
    s.rule = "given";
  } else if (!x.empty() && x[0] != 0.0) {
    const std::size_t i = memory_wiped_at(x, std::max(r_max, 0.0));
    s.fit_from = i < x.size() ? i : 0;
    s.rule = i < x.size() ? "memory wiped" : "never wiped";
  }
  return s;
}

}  // namespace pihyst::offline
