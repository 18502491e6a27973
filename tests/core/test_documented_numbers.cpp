// Numbers the documentation states (docs/numbers.md) that no other test checked, each
// against an independent computation (the machine epsilon; eq (9) written out here from the
// paper, math.md §1-§2, without pihyst's operators) or math.md's reference values.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <pihyst/compensator.hpp>
#include <pihyst/conditioning.hpp>
#include <pihyst/offline/trajectory_tools.hpp>
#include <pihyst/model.hpp>
#include <pihyst/paper.hpp>

namespace {

// The paper's operators, written out independently of include/pihyst.
struct ReferencePi {
  std::vector<double> r, w, p;  // thresholds, weights, play states (virgin: 0)
  double step(double x) {       // eq (1)-(3)
    double y = 0;
    for (std::size_t k = 0; k < r.size(); ++k) {
      p[k] = std::max(x - r[k], std::min(x + r[k], p[k]));
      y += w[k] * p[k];
    }
    return y;
  }
};

double dead_zone(const std::vector<double>& d, const std::vector<double>& ws, double y) {  // eq (4)-(5)
  double z = 0;
  for (std::size_t j = 0; j < d.size(); ++j) z += ws[j] * (d[j] > 0 ? std::max(y - d[j], 0.0) : y);
  return z;
}

// eq (9): the inverse weights and thresholds of a set (plays or dead zones).
void eq9(const std::vector<double>& r, const std::vector<double>& w, std::vector<double>& r_inv,
         std::vector<double>& w_inv) {
  const std::size_t n = r.size();
  r_inv.assign(n, 0.0);
  w_inv.assign(n, 0.0);
  double s_prev = 0;
  for (std::size_t i = 0; i < n; ++i) {
    double s = 0;
    for (std::size_t j = 0; j <= i; ++j) {
      s += w[j];
      r_inv[i] += w[j] * (r[i] - r[j]);
    }
    w_inv[i] = i == 0 ? 1.0 / w[0] : -w[i] / (s * s_prev);
    s_prev = s;
  }
}

// The classical inverse of the Section III-D plant by eq (7) and (9), and the plant.
struct Sec3dReference {
  std::vector<double> r{pihyst::paper::sec3d_thresholds.begin(), pihyst::paper::sec3d_thresholds.end()};
  std::vector<double> w{pihyst::paper::sec3d_weights.begin(), pihyst::paper::sec3d_weights.end()};
  std::vector<double> d{pihyst::paper::sec3d_dz_thresholds.begin(), pihyst::paper::sec3d_dz_thresholds.end()};
  std::vector<double> ws{pihyst::paper::sec3d_dz_weights.begin(), pihyst::paper::sec3d_dz_weights.end()};
  ReferencePi plant{r, w, std::vector<double>(r.size(), 0.0)};
  ReferencePi inverse;
  std::vector<double> d_inv, ws_inv;
  Sec3dReference() {
    std::vector<double> r_inv, w_inv;
    eq9(r, w, r_inv, w_inv);
    inverse = {r_inv, w_inv, std::vector<double>(r.size(), 0.0)};
    eq9(d, ws, d_inv, ws_inv);
  }
  double z_of(double x) { return dead_zone(d, ws, plant.step(x)); }
  double x_for(double z) { return inverse.step(dead_zone(d_inv, ws_inv, z)); }  // eq (7), unclamped
};

// conditioning.hpp's default "S_k = 0" tolerance is 64 machine epsilons, stated as 1.4e-14
// (double) and 7.6e-6 (float): 64 * 2^-52 = 2^-46 = 1.42e-14, 64 * 2^-23 = 2^-17 = 7.63e-6.
TEST(DocumentedNumbers, ZeroToleranceIs64Epsilon) {
  EXPECT_EQ(pihyst::default_zero_tolerance<double>(), std::ldexp(1.0, -46));
  EXPECT_EQ(pihyst::default_zero_tolerance<float>(), std::ldexp(1.0f, -17));
  EXPECT_NEAR(std::ldexp(1.0, -46), 1.4e-14, 0.05e-14);  // the documented digits
  EXPECT_NEAR(std::ldexp(1.0, -17), 7.6e-6, 0.05e-6);
}

// Fig. 11-12 without the mapping: eq (9) on the ill-conditioned weights asks for inputs
// from 0.094 V to 10.046 V on the path 0->10->0->10->0->10->0 (steps of 1e-3), past the
// 10 V range, and tracks with rms 0.2411, max 0.4552 um (math.md §3.5). Both from this
// file's own eq (9); 3 decimals stated, so +-5e-4 V and +-5e-5 um.
TEST(DocumentedNumbers, Eq9WithoutMappingAsksPastTheRange) {
  Sec3dReference ref, truth;
  const pihyst::paper::TrianglePath path{10.0, 1e-3, 6};
  double x_lo = 1e9, x_hi = -1e9, sum_sq = 0, worst = 0;
  std::size_t samples = 0;
  for (std::size_t i = 0; i < path.size(); ++i) {
    const double z = truth.z_of(path[i]);
    const double x = ref.x_for(z);
    if (i > 0) {  // the first sample is the virgin 0 V
      x_lo = std::min(x_lo, x);
      x_hi = std::max(x_hi, x);
    }
    const double e = ref.z_of(x) - z;
    sum_sq += e * e;
    worst = std::max(worst, std::fabs(e));
    ++samples;
  }
  EXPECT_NEAR(x_lo, 0.094, 5e-4);
  EXPECT_NEAR(x_hi, 10.046, 5e-4);
  EXPECT_NEAR(std::sqrt(sum_sq / static_cast<double>(samples)), 0.2411, 5e-5);
  EXPECT_NEAR(worst, 0.4552, 5e-5);
}

// `pihyst repro nonperiodic --seed 1` (docs/numbers.md): ramps between 12 random extrema
// in [1.5, 14] um, 400 samples each, then 400 samples to 7.5 um; the classical inverse
// (eq 9 as is) tracks them with rms 0.2005 um, max 0.496 um. From this file's eq (9)
// (the trajectory never needs an input outside 0-10 V, so no clamp is involved);
// +-5e-5 and +-5e-4 um for the 4 and 3 decimals stated.
TEST(DocumentedNumbers, NonperiodicSeed1ClassicalError) {
  std::vector<double> z = pihyst::offline::random_ramps(1, 12, 1.5, 14.0, 0.0, 400, 1.0);
  const double last = z.back();
  for (int k = 1; k <= 400; ++k) z.push_back(last + (7.5 - last) * k / 400.0);
  ASSERT_EQ(z.size(), 5201u);  // the run's samples
  Sec3dReference ref;
  double sum_sq = 0, worst = 0, x_lo = 1e9, x_hi = -1e9;
  for (double zd : z) {
    const double x = ref.x_for(zd);
    x_lo = std::min(x_lo, x);
    x_hi = std::max(x_hi, x);
    const double e = ref.z_of(x) - zd;
    sum_sq += e * e;
    worst = std::max(worst, std::fabs(e));
  }
  EXPECT_GE(x_lo, 0.0);
  EXPECT_LE(x_hi, 10.0);
  EXPECT_NEAR(std::sqrt(sum_sq / static_cast<double>(z.size())), 0.2005, 5e-5);
  EXPECT_NEAR(worst, 0.496, 5e-4);
}

// Fig. 11-12 with the mapping: math.md's reference is rms 6.8e-15, max 3.7e-14 um, i.e.
// exact to rounding (z is about 30 um, whose spacing of doubles is 3.6e-15). Asserted at
// 1e-13 um, a few dozen of those spacings (PaperReproduction asserts 1e-9).
TEST(DocumentedNumbers, Fig11WithMappingExactToRounding) {
  const pihyst::paper::TrianglePath path{10.0, 1e-3, 6};
  pihyst::PiModel<double, 12, 3> reference, plant;
  pihyst::Compensator<double, 12, 3> comp;
  ASSERT_FALSE(reference.configure(pihyst::paper::sec3d_model()));
  ASSERT_FALSE(plant.configure(pihyst::paper::sec3d_model()));
  ASSERT_FALSE(comp.configure(pihyst::paper::sec3d_model()));
  double sum_sq = 0, worst = 0;
  for (std::size_t i = 0; i < path.size(); ++i) {
    const double z = reference.step(path[i]);
    const double e = plant.step(comp.step(z).x) - z;
    sum_sq += e * e;
    worst = std::max(worst, std::fabs(e));
  }
  EXPECT_LE(std::sqrt(sum_sq / static_cast<double>(path.size())), 1e-13);
  EXPECT_LE(worst, 1e-13);
}

}  // namespace
