#include "pihyst/io/trajectory_tools.hpp"

#include <random>
#include <stdexcept>

namespace pihyst::io {

ExtremumTargets next_extremum_targets(const std::vector<double>& z) {
  const std::size_t n = z.size();
  auto sign = [](double d) { return d > 0 ? 1 : (d < 0 ? -1 : 0); };
  std::vector<int> in_dir(n, 0), out_dir(n, 0);  // last nonzero step into i, first out of i
  for (std::size_t i = 1; i < n; ++i) {
    const int d = sign(z[i] - z[i - 1]);
    in_dir[i] = d != 0 ? d : in_dir[i - 1];
  }
  for (std::size_t i = n; i-- > 1;) {
    const int d = sign(z[i] - z[i - 1]);
    out_dir[i - 1] = d != 0 ? d : out_dir[i];
  }
  ExtremumTargets t;
  t.value.assign(n, n ? z.back() : 0.0);
  t.known.assign(n, 0);
  for (std::size_t i = n; i-- > 0;) {
    if (in_dir[i] != 0 && out_dir[i] != 0 && in_dir[i] != out_dir[i]) {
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

}  // namespace pihyst::io
