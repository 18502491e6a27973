#pragma once
// The sample period of a time column, for what needs one period per run (creep's
// coefficients, math.md §8.1): the mean step, accepted only when every step is within a
// relative tolerance of it (1 % by default). Tools only (reads a whole column).
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "pihyst/text/number_text.hpp"

namespace pihyst::text {

struct UniformPeriod {
  double period = std::numeric_limits<double>::quiet_NaN();  // mean step (s); NaN: fewer than 2 samples
  std::size_t bad = std::numeric_limits<std::size_t>::max();  // first i whose t[i] - t[i-1] is off, or none
  double bad_step = 0.0;                                      // that step
  double tolerance = 0.01;                                    // relative, as checked
  bool uniform() const noexcept { return bad == std::numeric_limits<std::size_t>::max() && std::isfinite(period); }
};

inline UniformPeriod uniform_period(const std::vector<double>& t, double tolerance = 0.01) {
  UniformPeriod u;
  u.tolerance = tolerance;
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

// The one wording of these refusals; the caller puts where (file and line, or sample) before
// it, e.g. "data.csv line 12, " + nonuniform_step_text(u, "--creep").
//   "column t: the step 0.002 s differs from the mean sample period 0.001 s by more than 1 %
//    (--creep needs a uniform time column)"
inline std::string nonuniform_step_text(const UniformPeriod& u, const std::string& why, const std::string& name = "t") {
  return "column " + name + ": the step " + number_text(u.bad_step) + " s differs from the mean sample period " +
         number_text(u.period) + " s by more than " + number_text(100.0 * u.tolerance) + " % (" + why +
         " needs a uniform time column)";
}
//   "column t: 0.5 is not after the previous t = 0.6 (time must increase)"
inline std::string time_not_after_text(double t, double previous, const std::string& name = "t") {
  return "column " + name + ": " + number_text_apart(t, previous) + " is not after the previous " + name + " = " +
         number_text_apart(previous, t) + " (time must increase)";
}

}  // namespace pihyst::text
