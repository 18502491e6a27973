#pragma once
// The sample period of a time column, for what needs one period per run (creep's
// coefficients, math.md §8.1): the mean step, accepted only when every step is within a
// relative tolerance of it (1 % by default). Tools only (reads a whole column).
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

namespace pihyst::text {

struct UniformPeriod {
  double period = std::numeric_limits<double>::quiet_NaN();  // mean step (s); NaN: fewer than 2 samples
  std::size_t bad = std::numeric_limits<std::size_t>::max();  // first i whose t[i] - t[i-1] is off, or none
  double bad_step = 0.0;                                      // that step
  bool uniform() const noexcept { return bad == std::numeric_limits<std::size_t>::max() && std::isfinite(period); }
};

inline UniformPeriod uniform_period(const std::vector<double>& t, double tolerance = 0.01) {
  UniformPeriod u;
  if (t.size() < 2) return u;
  u.period = (t.back() - t.front()) / static_cast<double>(t.size() - 1);
  for (std::size_t i = 1; i < t.size(); ++i) {
    const double dt = t[i] - t[i - 1];
    if (!(std::fabs(dt - u.period) <= tolerance * u.period)) {
      u.bad = i;
      u.bad_step = dt;
      break;
    }
  }
  return u;
}

}  // namespace pihyst::text
