#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <vector>

#include <pihyst/compensator.hpp>
#include <pihyst/paper.hpp>
#include <pihyst/singularity_free.hpp>

#include "test_support.hpp"

namespace {

pihyst::Conditioning<double, 12> sec3d_conditioning() {
  pihyst::Conditioning<double, 12> c;
  pihyst::analyse_conditioning<double, 12>(pihyst::paper::sec3d_weights, pihyst::default_zero_tolerance<double>(), c);
  return c;
}

pihyst::Error sec3d_table(pihyst::TableOnePoints<double>& pts, pihyst::MajorLoop<double> loop = {}) {
  return pihyst::compute_table_one<double, 12>(pihyst::paper::sec3d_thresholds, pihyst::paper::sec3d_weights,
                                              sec3d_conditioning(), loop, 1.0, 0.0, 10.0, pts);
}

// eq (13) with c = 1 on Section III-D (math.md reference w2).
TEST(SingularityFree, Eq13Sec3dTransformedWeights) {
  const std::array<double, 12> ref{1.603,  -1.0582, 4.3923, -3.2764, 0.7664, 0.1845,
                                   0.2283, 0.3222,  0.3515, 0.2176,  0.1358, -0.3989};
  std::array<double, 12> w2{};
  pihyst::transform_weights<double, 12>(sec3d_conditioning(), 1.0, w2);
  for (std::size_t k = 0; k < 12; ++k) EXPECT_NEAR(w2[k], ref[k], 5e-5) << k;
}

// eq (12), the a_i and eq (14) for Section III-D (math.md reference, 4 decimals).
TEST(SingularityFree, Eq12Eq14Sec3dPoints) {
  const std::array<double, 9> x_ref{0, 0.05, 0.05, 10, 9.9, 9.9, 0, 0.1, 0.1};
  const std::array<double, 9> a_ref{0, -0.0802, -0.0802, 33.4574, 33.6177, 33.6177, 1.2236, 1.0633, 1.0633};
  const std::array<double, 9> b_ref{0, 0.0802, 0.0802, 33.6177, 33.4574, 33.4574, 1.0633, 1.2236, 1.2236};
  pihyst::TableOnePoints<double> pts;
  ASSERT_FALSE(sec3d_table(pts));
  for (std::size_t i = 0; i < 9; ++i) {
    EXPECT_NEAR(pts.x[i], x_ref[i], 1e-12) << "x" << i;
    EXPECT_NEAR(pts.a[i], a_ref[i], 5e-5) << "a" << i;
    EXPECT_NEAR(pts.b[i], b_ref[i], 5e-5) << "b" << i;
  }
}

// eq (14) agrees with the y1-domain model evaluated at x_i along the same path.
TEST(SingularityFree, Eq14AgreesWithY1Model) {
  const auto cond = sec3d_conditioning();
  std::array<double, 12> w2{};
  pihyst::transform_weights<double, 12>(cond, 1.0, w2);
  pihyst::TableOnePoints<double> pts;
  ASSERT_FALSE(sec3d_table(pts));
  pihyst::PiOperator<double, 12> y1;
  ASSERT_FALSE(y1.configure(pihyst::paper::sec3d_thresholds, w2));
  for (std::size_t i = 0; i < 9; ++i) EXPECT_NEAR(y1.step(pts.x[i]), pts.b[i], 1e-12) << "b" << i;
}

// Total variation of y over a monotone input move from the bank's state to x: y is
// piecewise linear in x with a kink where each play starts to move (p_k +- r_k), so
// evaluating y at those kinks in order gives it exactly.
double total_variation(pihyst::PiOperator<double, 12> y, double x_from, double x) {
  std::vector<double> kinks;
  const auto& bank = y.bank();
  for (std::size_t k = 0; k < bank.size(); ++k) {
    const double start = x > x_from ? bank.state()[k] + bank.thresholds()[k] : bank.state()[k] - bank.thresholds()[k];
    if ((start - x_from) * (x - start) > 0) kinks.push_back(start);
  }
  std::sort(kinks.begin(), kinks.end());
  if (x < x_from) std::reverse(kinks.begin(), kinks.end());
  kinks.push_back(x);
  double tv = 0, prev = y.output();
  for (double k : kinks) {
    const double v = y.step(k);
    tv += std::fabs(v - prev);
    prev = v;
  }
  return tv;
}

// The y1-domain model advances by the total variation of y on every branch (its
// slope magnitude equals |S_k|), sample by sample along a random path.
TEST(SingularityFree, Y1AdvancesByTotalVariationOfY) {
  const auto cond = sec3d_conditioning();
  std::array<double, 12> w2{};
  pihyst::transform_weights<double, 12>(cond, 1.0, w2);
  pihyst::PiOperator<double, 12> y, y1;
  ASSERT_FALSE(y.configure(pihyst::paper::sec3d_thresholds, pihyst::paper::sec3d_weights));
  ASSERT_FALSE(y1.configure(pihyst::paper::sec3d_thresholds, w2));
  std::mt19937 rng(7);
  double x_prev = 0, py1 = 0;
  for (double x : pihyst::test::random_path(rng, 5000, 0.0, 10.0, 0.0)) {
    const double tv = total_variation(y, x_prev, x);
    y.step(x);
    const double vy1 = y1.step(x);
    ASSERT_NEAR(std::fabs(vy1 - py1), tv, 1e-9);
    ASSERT_GE((vy1 - py1) * (x - x_prev), 0.0);  // y1 moves with the input
    py1 = vy1;
    x_prev = x;
  }
}

TEST(SingularityFree, ZeroSlopeUsesConstantC) {
  // S = [-0.2, 0, 0.3, 0.5, 0.7, 0.9]: x1 = r_1 = 1, x2 = r_2 = 2.
  const std::vector<double> r{0, 1, 2, 3, 4, 5}, w{-0.2, 0.2, 0.3, 0.2, 0.2, 0.2};
  pihyst::Conditioning<double> cond;
  cond.prepare(6);
  pihyst::analyse_conditioning<double>(w, pihyst::default_zero_tolerance<double>(), cond);
  ASSERT_EQ(cond.sign[1], pihyst::SlopeSign::zero);
  std::vector<double> w2(6);
  pihyst::transform_weights<double, 0>(cond, 0.5, pihyst::Span<double>(w2));
  EXPECT_NEAR(w2[0], 0.2, 1e-15);
  EXPECT_NEAR(w2[1], 0.5 - 0.2, 1e-15);
  EXPECT_NEAR(w2[2], 0.3 - 0.5, 1e-15);
  pihyst::TableOnePoints<double> pts;
  ASSERT_FALSE((pihyst::compute_table_one<double, 0>(r, w, cond, {}, 0.5, 0.0, 10.0, pts)));
  const std::array<double, 9> x_ref{0, 1, 2, 10, 8, 6, 0, 2, 4};
  for (std::size_t i = 0; i < 9; ++i) EXPECT_NEAR(pts.x[i], x_ref[i], 1e-12);
  EXPECT_NEAR(pts.b[2] - pts.b[1], 0.5 * (2 - 1), 1e-12);
  EXPECT_NEAR(pts.b[4] - pts.b[5], 2 * 0.5 * (2 - 1), 1e-12);
}

TEST(SingularityFree, MajorLoopIsValidated) {
  pihyst::TableOnePoints<double> pts;
  pihyst::MajorLoop<double> loop;
  loop.top = 12.0;  // above input.max
  EXPECT_EQ(sec3d_table(pts, loop).code, pihyst::Errc::bad_major_loop);
  loop.top = 0.08;  // top - bottom < 2 x2
  EXPECT_EQ(sec3d_table(pts, loop).code, pihyst::Errc::bad_major_loop);
}

// Table I is a state machine: the same y maps to different y1 on the rising and on the
// falling branch.
TEST(TableOneMapping, RowDependsOnHistory) {
  pihyst::TableOnePoints<double> pts;
  ASSERT_FALSE(sec3d_table(pts));
  pihyst::TableOneMapping<double> map;
  map.configure(pts);
  using Row = pihyst::TableOneMapping<double>::Row;
  EXPECT_NEAR(map.map(-0.04), 0.04, 1e-15);  // virgin fall: y1 = -y
  EXPECT_EQ(map.row(), Row::virgin_fall);
  EXPECT_NEAR(map.map(10.0), 10.0 + pts.b[2] - pts.a[2], 1e-12);
  EXPECT_EQ(map.row(), Row::virgin_rise);
  map.map(33.5);  // past a3: overshoot while x falls
  EXPECT_EQ(map.row(), Row::top_overshoot);
  map.map(33.0);  // falling branch
  EXPECT_EQ(map.row(), Row::fall);
  EXPECT_NEAR(map.map(10.0), 10.0 + pts.b[5] - pts.a[5], 1e-12);
  map.map(1.1);  // below a6: undershoot
  EXPECT_EQ(map.row(), Row::bottom_undershoot);
  map.map(1.2);  // turns up: rising branch of the loop
  EXPECT_EQ(map.row(), Row::rise);
}

}  // namespace
