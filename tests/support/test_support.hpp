#pragma once
// Shared helpers for the tests: random well-conditioned models, input paths, error norms.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <random>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include <pihyst/model.hpp>
#include <pihyst/owned_model.hpp>

namespace pihyst::test {

using OwnedModel = pihyst::OwnedModel<double>;

// A PI model without dead zone (identity: d = [0], ws = [1]), input 0-10 V.
inline OwnedModel pi_only(std::vector<double> r, std::vector<double> w) {
  OwnedModel om;
  om.play_thresholds = std::move(r);
  om.play_weights = std::move(w);
  om.dz_thresholds = {0.0};
  om.dz_weights = {1.0};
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
    om.play_thresholds.push_back(r);
    r += 0.05 + 0.6 * u(rng);
  }
  double s = 0;
  for (std::size_t k = 0; k < n; ++k) {
    // target cumulative sum in [0.2, 3]; the weight is its increment (may be negative)
    const double target = 0.2 + 2.8 * u(rng);
    om.play_weights.push_back(target - s);
    s = target;
  }
  if (initial_states) {  // a reachable state: 1-Lipschitz in the threshold
    om.play_initial.push_back(-1.0 + 2.0 * u(rng));
    for (std::size_t k = 1; k < n; ++k) om.play_initial.push_back(om.play_initial.back() + (om.play_thresholds[k] - om.play_thresholds[k - 1]) * (2.0 * u(rng) - 1.0));
  }
  double d = 0, cs = 0;
  for (std::size_t j = 0; j < m; ++j) {
    om.dz_thresholds.push_back(d);
    d += 2.0 + 6.0 * u(rng);
    const double target = 0.3 + 0.7 * u(rng);
    om.dz_weights.push_back(j == 0 ? target : target - cs);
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

// Monotone legs through the extrema, `step` volts per sample (at most), from 0 V.
inline std::vector<double> legs(const std::vector<double>& extrema, double step) {
  std::vector<double> x{0.0};
  double at = 0.0;
  for (double e : extrema) {
    const auto n = static_cast<std::size_t>(std::ceil(std::fabs(e - at) / step - 1e-9));
    for (std::size_t i = 1; i <= n; ++i) x.push_back(at + (e - at) * static_cast<double>(i) / static_cast<double>(n));
    at = e;
  }
  return x;
}

// The output z of the model p driven by the inputs x from its initial states (eq 3, 5):
// a plant's record for the identification and compensator tests.
inline std::vector<double> plant_output(const pihyst::ModelParams<double>& p, const std::vector<double>& x) {
  pihyst::PiModel<double> m;
  EXPECT_FALSE(m.configure(p));
  std::vector<double> z;
  for (double v : x) z.push_back(m.step(v));
  return z;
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
