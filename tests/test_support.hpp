#pragma once
// Shared helpers for the tests: random well-conditioned models, input paths, error norms.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <random>
#include <utility>
#include <vector>

#include <pihyst/model.hpp>

namespace pihyst::test {

// Owning model for tests.
struct OwnedModel {
  std::vector<double> r, w, y0, d, ws;
  double input_min = 0.0, input_max = 10.0;
  ModelParams<double> params() const {
    ModelParams<double> p;
    p.play_thresholds = r;
    p.play_weights = w;
    p.play_initial = y0;
    p.dz_thresholds = d;
    p.dz_weights = ws;
    p.input_min = input_min;
    p.input_max = input_max;
    return p;
  }
};

// A PI model without dead zone (identity: d = [0], ws = [1]), input 0-10 V.
inline OwnedModel pi_only(std::vector<double> r, std::vector<double> w) {
  OwnedModel om;
  om.r = std::move(r);
  om.w = std::move(w);
  om.d = {0.0};
  om.ws = {1.0};
  return om;
}
// S = [-0.2, 0, 0.3, 0.5, 0.7, 0.9]: an exact zero slope after a negative one.
inline const OwnedModel& zero_slope_model() {
  static const OwnedModel om = pi_only({0, 1, 2, 3, 4, 5}, {-0.2, 0.2, 0.3, 0.2, 0.2, 0.2});
  return om;
}
// S = [0.5, 0.7, -0.3, 0.7]: two turning points, a pattern Table I and preview refuse.
inline const OwnedModel& two_turning_points_model() {
  static const OwnedModel om = pi_only({0, 1, 2, 3}, {0.5, 0.2, -1.0, 1.0});
  return om;
}

// Random model with every S_k > 0 (some individual weights negative), a dead-zone set
// with positive cumulative weights and, when asked, random initial play states.
inline OwnedModel random_well_conditioned(std::mt19937& rng, std::size_t n, std::size_t m, bool initial_states) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  OwnedModel om;
  double r = 0;
  for (std::size_t k = 0; k < n; ++k) {
    om.r.push_back(r);
    r += 0.05 + 0.6 * u(rng);
  }
  double s = 0;
  for (std::size_t k = 0; k < n; ++k) {
    // target cumulative sum in [0.2, 3]; the weight is its increment (may be negative)
    const double target = 0.2 + 2.8 * u(rng);
    om.w.push_back(target - s);
    s = target;
  }
  if (initial_states) {  // a reachable state: 1-Lipschitz in the threshold
    om.y0.push_back(-1.0 + 2.0 * u(rng));
    for (std::size_t k = 1; k < n; ++k) om.y0.push_back(om.y0.back() + (om.r[k] - om.r[k - 1]) * (2.0 * u(rng) - 1.0));
  }
  double d = 0, cs = 0;
  for (std::size_t j = 0; j < m; ++j) {
    om.d.push_back(d);
    d += 2.0 + 6.0 * u(rng);
    const double target = 0.3 + 0.7 * u(rng);
    om.ws.push_back(j == 0 ? target : target - cs);
    cs = target;
  }
  return om;
}

// Random walk in [lo, hi] with random reversals, `samples` long, starting at `start`.
inline std::vector<double> random_path(std::mt19937& rng, std::size_t samples, double lo, double hi, double start) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> x;
  double v = start, dir = 1.0;
  for (std::size_t i = 0; i < samples; ++i) {
    if (u(rng) < 0.01) dir = -dir;
    v += dir * (hi - lo) * 0.004 * u(rng);
    if (v > hi) { v = hi; dir = -1.0; }
    if (v < lo) { v = lo; dir = 1.0; }
    x.push_back(v);
  }
  return x;
}

inline double rms(const std::vector<double>& e) {
  double s = 0;
  for (double v : e) s += v * v;
  return e.empty() ? 0.0 : std::sqrt(s / static_cast<double>(e.size()));
}
inline double max_abs(const std::vector<double>& e) {
  double m = 0;
  for (double v : e) m = std::max(m, std::fabs(v));
  return m;
}

}  // namespace pihyst::test
