#include <gtest/gtest.h>

#include <array>
#include <random>
#include <vector>

#include <pihyst/text/error_text.hpp>
#include <pihyst/play_operator.hpp>

namespace {

template <class T>
class PlayOperatorTyped : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(PlayOperatorTyped, Scalars);

// eq (1): the output never leaves the band [x - r, x + r].
TYPED_TEST(PlayOperatorTyped, OutputStaysWithinBand) {
  using T = TypeParam;
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-5.0, 5.0);
  T p = 0;
  const T r = T(0.7);
  for (int i = 0; i < 10000; ++i) {
    const T x = static_cast<T>(u(rng));
    p = pihyst::play(x, r, p);
    EXPECT_LE(p, x + r);
    EXPECT_GE(p, x - r);
  }
}

// A play with r = 0 is the identity; a large input travel drags the output at x -+ r.
TYPED_TEST(PlayOperatorTyped, BacklashGeometry) {
  using T = TypeParam;
  EXPECT_EQ(pihyst::play(T(3), T(0), T(-8)), T(3));
  EXPECT_EQ(pihyst::play(T(3), T(1), T(0)), T(2));    // pushed from below
  EXPECT_EQ(pihyst::play(T(1.5), T(1), T(2)), T(2));  // inside the backlash: holds
  EXPECT_EQ(pihyst::play(T(0), T(1), T(2)), T(1));    // pushed from above
}

// eq (2): the first sample starts from y0, clipped into the band around x(0).
TEST(PlayBank, InitialConditionEq2) {
  pihyst::PlayBank<double, 3> bank;
  const std::array<double, 3> r{0, 1, 2};
  const std::array<double, 3> y0{5, 0.5, -9};
  ASSERT_FALSE(bank.configure(r, y0));
  bank.update(0.25);
  EXPECT_DOUBLE_EQ(bank.state()[0], 0.25);             // max(0.25, min(0.25, 5))
  EXPECT_DOUBLE_EQ(bank.state()[1], 0.5);              // inside [-0.75, 1.25]
  EXPECT_DOUBLE_EQ(bank.state()[2], 0.25 - 2.0);       // max(-1.75, min(2.25, -9))
  bank.reset();
  EXPECT_DOUBLE_EQ(bank.state()[0], 5.0);
}

// Rate independence: inserting intermediate samples of a monotone segment does not change
// the result.
TEST(PlayBank, RateIndependent) {
  const std::vector<double> r{0, 0.3, 1.1, 2.0};
  pihyst::PlayBank<double> coarse, fine;
  ASSERT_FALSE(coarse.configure(r));
  ASSERT_FALSE(fine.configure(r));
  const std::vector<double> turns{0, 4, 1.5, 3, -2, 5};
  for (std::size_t s = 1; s < turns.size(); ++s) {
    coarse.update(turns[s]);
    for (int i = 1; i <= 1000; ++i) fine.update(turns[s - 1] + (turns[s] - turns[s - 1]) * i / 1000.0);
    for (std::size_t k = 0; k < r.size(); ++k) EXPECT_NEAR(coarse.state()[k], fine.state()[k], 1e-12);
  }
}

TEST(PlayBank, FixedAndDynamicAgree) {
  const std::array<double, 4> r{0, 0.5, 1, 2};
  pihyst::PlayBank<double, 4> a;
  pihyst::PlayBank<double> b;
  ASSERT_FALSE(a.configure(r));
  ASSERT_FALSE(b.configure(r));
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-3, 3);
  for (int i = 0; i < 1000; ++i) {
    const double x = u(rng);
    a.update(x);
    b.update(x);
    for (std::size_t k = 0; k < 4; ++k) ASSERT_EQ(a.state()[k], b.state()[k]);
  }
}

TEST(PlayBank, RefusesBadInput) {
  pihyst::PlayBank<double, 3> bank;
  // 3 is a capacity: 2 plays fit, 4 do not
  const std::array<double, 2> two{0, 1};
  EXPECT_FALSE(bank.configure(two));
  EXPECT_EQ(bank.size(), 2u);
  const std::array<double, 4> four{0, 1, 2, 3};
  pihyst::Error e = bank.configure(four);
  EXPECT_EQ(e.code, pihyst::Errc::over_capacity);
  EXPECT_EQ(pihyst::text::to_string(e), "play.thresholds has 4 elements, more than the capacity 3 this type was compiled for");
  const std::array<double, 3> nan_r{0, std::nan(""), 1};
  e = bank.configure(nan_r);
  EXPECT_EQ(e.code, pihyst::Errc::not_finite);
  EXPECT_EQ(e.index, 1u);
  pihyst::PlayBank<double> dyn;
  EXPECT_EQ(dyn.configure({}).code, pihyst::Errc::empty);
}

TEST(PiOperator, WeightedSumOfPlays) {
  pihyst::PiOperator<double> pi;
  const std::vector<double> r{0, 1}, w{2, -0.5};
  ASSERT_FALSE(pi.configure(r, w));
  // x = 3 from the virgin state: p0 = 3, p1 = 2 -> y = 6 - 1 = 5
  EXPECT_DOUBLE_EQ(pi.step(3.0), 5.0);
  // back to 2.5: p0 = 2.5, p1 holds 2 -> y = 5 - 1 = 4
  EXPECT_DOUBLE_EQ(pi.step(2.5), 4.0);
}

}  // namespace
