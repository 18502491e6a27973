#include "pihyst/runtime/trajectory_tools.hpp"

#include <random>
#include <stdexcept>

namespace pihyst::io {

std::vector<double> next_extremum_targets(const std::vector<double>& z) {
  std::vector<double> out(z.size());
  if (z.empty()) return out;
  // Walk backwards: the target of sample i is the last value of the monotone run that
  // contains the step i -> i+1.
  double target = z.back();
  int run_dir = 0;  // direction of the run after i
  out.back() = target;
  for (std::size_t i = z.size() - 1; i-- > 0;) {
    const double d = z[i + 1] - z[i];
    const int dir = d > 0 ? 1 : (d < 0 ? -1 : 0);
    if (dir != 0 && run_dir != 0 && dir != run_dir) target = z[i + 1];  // z[i+1] is a turning point
    if (dir != 0) run_dir = dir;
    out[i] = target;
  }
  return out;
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

}  // namespace pihyst::io
