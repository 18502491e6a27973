#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <vector>

#include <pihyst/classical_inverse.hpp>
#include <pihyst/text/error_text.hpp>
#include <pihyst/model.hpp>
#include <pihyst/paper.hpp>

#include "test_support.hpp"

namespace {

// eq (9) on the Section II example (math.md errata): w' = [-5, -5, 20, -6.6667, -1.3333,
// -0.5714], r' = [0, -0.2, -0.3, -0.2, 0.1, 0.6]. Exact fractions: -20/3, -4/3, -4/7.
TEST(ClassicalInverse, Eq9Sec2Example) {
  std::array<double, 6> w_inv{}, r_inv{};
  pihyst::inverse_weights<double>(pihyst::paper::sec2_weights, pihyst::paper::sec2_thresholds, w_inv, r_inv);
  const std::array<double, 6> w_ref{-5, -5, 20, -20.0 / 3, -4.0 / 3, -4.0 / 7};
  const std::array<double, 6> r_ref{0, -0.2, -0.3, -0.2, 0.1, 0.6};
  for (std::size_t k = 0; k < 6; ++k) {
    EXPECT_NEAR(w_inv[k], w_ref[k], 1e-12) << k;
    EXPECT_NEAR(r_inv[k], r_ref[k], 1e-12) << k;
  }
}

// eq (9) in place (outputs that are the inputs, in either pairing) gives the Section II
// example's values above, bit for bit what separate outputs give; outputs that overlap
// an input otherwise, or each other, are all NaN (a refusal the callers' finiteness
// checks see), never the garbage the two-pass running sums would leave.
TEST(ClassicalInverse, Eq9InPlaceAndOverlappingOutputs) {
  const std::vector<double> w0(pihyst::paper::sec2_weights.begin(), pihyst::paper::sec2_weights.end());
  const std::vector<double> r0(pihyst::paper::sec2_thresholds.begin(), pihyst::paper::sec2_thresholds.end());
  const std::size_t n = w0.size();
  std::vector<double> w_sep(n), r_sep(n);
  pihyst::inverse_weights<double>(w0, r0, w_sep, r_sep);
  const std::array<double, 6> w_ref{-5, -5, 20, -20.0 / 3, -4.0 / 3, -4.0 / 7};
  const std::array<double, 6> r_ref{0, -0.2, -0.3, -0.2, 0.1, 0.6};
  {
    std::vector<double> w = w0, r = r0;  // w' over w, r' over r
    pihyst::inverse_weights<double>(w, r, w, r);
    for (std::size_t k = 0; k < n; ++k) {
      EXPECT_EQ(w[k], w_sep[k]) << k;
      EXPECT_EQ(r[k], r_sep[k]) << k;
      EXPECT_NEAR(w[k], w_ref[k], 1e-12) << k;
      EXPECT_NEAR(r[k], r_ref[k], 1e-12) << k;
    }
  }
  {
    std::vector<double> w = w0, r = r0;  // crossed: w' over r, r' over w
    pihyst::inverse_weights<double>(w, r, r, w);
    for (std::size_t k = 0; k < n; ++k) {
      EXPECT_EQ(r[k], w_sep[k]) << k;
      EXPECT_EQ(w[k], r_sep[k]) << k;
    }
  }
  {
    std::vector<double> w(2 * n), r = r0, r_out(n);  // w' one element into w
    std::copy(w0.begin(), w0.end(), w.begin());
    pihyst::inverse_weights<double>(pihyst::Span<const double>(w.data(), n), r,
                                    pihyst::Span<double>(w.data() + 1, n), r_out);
    for (std::size_t k = 0; k < n; ++k) {
      EXPECT_TRUE(std::isnan(w[1 + k])) << k;
      EXPECT_TRUE(std::isnan(r_out[k])) << k;
    }
  }
  {
    std::vector<double> out(n + 1);  // w' and r' sharing all but one element
    pihyst::inverse_weights<double>(w0, r0, pihyst::Span<double>(out.data(), n), pihyst::Span<double>(out.data() + 1, n));
    for (double v : out) EXPECT_TRUE(std::isnan(v));
  }
}

// Fig. 5: eq (9) applied to the ill-conditioned Section II weights is not an inverse:
// max |G^-1(G(x)) - x| = 7.3333 over 0->10->0->10->0 in steps of 1e-3 (math.md).
TEST(ClassicalInverse, Fig5FailureOnNegativeSlopes) {
  pihyst::PiModel<double> model;
  pihyst::ClassicalInverse<double> inv;
  ASSERT_FALSE(model.configure(pihyst::paper::sec2_model()));
  EXPECT_EQ(inv.configure(pihyst::paper::sec2_model()).code, pihyst::Errc::not_well_conditioned);
  ASSERT_FALSE(inv.configure_unchecked(pihyst::paper::sec2_model()));
  const pihyst::paper::TrianglePath path{10.0, 1e-3, 4};
  double worst = 0;
  for (std::size_t i = 0; i < path.size(); ++i) worst = std::max(worst, std::fabs(inv.step(model.step(path[i])) - path[i]));
  EXPECT_NEAR(worst, 7.3333, 5e-5);
}

TEST(ClassicalInverse, RefusalSaysWhy) {
  pihyst::ClassicalInverse<double, 12, 3> inv;
  const pihyst::Error e = inv.configure(pihyst::paper::sec3d_model());
  EXPECT_EQ(pihyst::text::to_string(e), std::string("play.weights (S_k)[0] = -1.603: ") + pihyst::describe(pihyst::Errc::not_well_conditioned));
}

// y'0 (eq 9) maps forward states to inverse states; with p = 0 it gives 0, and it is
// the triangular linear map S_k p_k + sum_{j>k} w_j p_j.
TEST(ClassicalInverse, InverseStatesFormula) {
  const std::array<double, 3> w{1.0, 0.5, -0.25}, p{0.3, -0.2, 0.7};
  std::array<double, 3> q{};
  pihyst::inverse_states<double>(w, p, q);
  EXPECT_NEAR(q[0], 1.0 * 0.3 + 0.5 * -0.2 + -0.25 * 0.7, 1e-15);
  EXPECT_NEAR(q[1], 1.5 * -0.2 + -0.25 * 0.7, 1e-15);
  EXPECT_NEAR(q[2], 1.25 * 0.7, 1e-15);
}

// Seeded property: for random well-conditioned models (negative individual weights,
// dead zones, random initial states), G^-1 o G and G o G^-1 are the identity to 1e-9.
TEST(ClassicalInverse, RandomModelsRoundTripBothWays) {
  std::mt19937 rng(20260101);
  for (int trial = 0; trial < 40; ++trial) {
    const std::size_t n = 2 + static_cast<std::size_t>(trial % 17);
    const std::size_t m = 1 + static_cast<std::size_t>(trial % 4);
    const auto om = pihyst::test::random_well_conditioned(rng, n, m, trial % 2 == 0);
    pihyst::PiModel<double> g;
    pihyst::ClassicalInverse<double> ginv;
    ASSERT_FALSE(g.configure(om.params()));
    ASSERT_FALSE(ginv.configure(om.params()));
    const auto xs = pihyst::test::random_path(rng, 3000, -2.0, 12.0, 0.0);
    double worst = 0;
    for (double x : xs) worst = std::max(worst, std::fabs(ginv.step(g.step(x)) - x));
    EXPECT_LT(worst, 1e-9) << "inverse o model, trial " << trial;

    g.reset();
    ginv.reset();
    const auto zs = pihyst::test::random_path(rng, 3000, -3.0, 20.0, 0.0);
    worst = 0;
    for (double z : zs) worst = std::max(worst, std::fabs(g.step(ginv.step(z)) - z));
    EXPECT_LT(worst, 1e-9) << "model o inverse, trial " << trial;
  }
}

}  // namespace
