#include <gtest/gtest.h>

#include <array>
#include <vector>

#include <pihyst/conditioning.hpp>
#include <pihyst/paper.hpp>

namespace {

using pihyst::SignPattern;
using pihyst::SlopeSign;

pihyst::Conditioning<double> analyse(const std::vector<double>& w) {
  pihyst::Conditioning<double> c;
  c.prepare(w.size());
  pihyst::analyse_conditioning<double>(w, pihyst::default_zero_tolerance<double>(), c);
  return c;
}

// math.md section 3 reference S for the Section III-D plant (4 decimals given).
TEST(Conditioning, Sec3dCumulativeSums) {
  const std::array<double, 12> ref{-1.603, 0.5448, 4.9371, 1.6607, 2.4271, 2.6116,
                                   2.8399, 3.1621, 3.5136, 3.7312, 3.867,  3.4681};
  pihyst::Conditioning<double, 12> c;
  pihyst::analyse_conditioning<double, 12>(pihyst::paper::sec3d_weights, 1e-12, c);
  for (std::size_t k = 0; k < 12; ++k) EXPECT_NEAR(c.cumulative[k], ref[k], 5e-5) << k;
  EXPECT_EQ(c.pattern, SignPattern::nonpositive_prefix);
  EXPECT_EQ(c.first_positive, 1u);
  EXPECT_EQ(c.first_zero, 1u);  // no zero slope
}

// Section II: S = [-0.2, -0.1, 0.1, 0.3, 0.5, 0.7], two negative slopes.
TEST(Conditioning, Sec2TwoNegativeSlopes) {
  const auto c = analyse({-0.2, 0.1, 0.2, 0.2, 0.2, 0.2});
  EXPECT_EQ(c.pattern, SignPattern::nonpositive_prefix);
  EXPECT_EQ(c.first_positive, 2u);
  EXPECT_EQ(c.sign[0], SlopeSign::negative);
  EXPECT_EQ(c.sign[1], SlopeSign::negative);
  EXPECT_NEAR(c.cumulative[1], -0.1, 1e-15);
}

TEST(Conditioning, WellConditioned) {
  const auto c = analyse({1.0, -0.2, 0.3});
  EXPECT_TRUE(c.well_conditioned());
  EXPECT_EQ(c.first_positive, 0u);
}

// -0.3 + 0.1 + 0.2 = 2.8e-17 in binary: zero within the default tolerance (64 eps of max|S|).
TEST(Conditioning, RoundoffZeroIsDetectedWithTolerance) {
  const auto c = analyse({-0.3, 0.1, 0.2, 0.5, 0.5});
  EXPECT_NE(c.cumulative[2], 0.0);
  EXPECT_EQ(c.sign[2], SlopeSign::zero);
  EXPECT_EQ(c.first_zero, 2u);
  EXPECT_EQ(c.first_positive, 3u);
  EXPECT_EQ(c.pattern, SignPattern::nonpositive_prefix);
  // With a zero tolerance the same slope counts as positive.
  pihyst::Conditioning<double> strict;
  strict.prepare(5);
  const std::vector<double> w{-0.3, 0.1, 0.2, 0.5, 0.5};
  pihyst::analyse_conditioning<double>(w, 0.0, strict);
  EXPECT_EQ(strict.sign[2], SlopeSign::positive);
}

// Patterns Table I cannot handle: a negative slope after a positive one (two turning
// points), a zero before a negative, and no positive slope at all.
TEST(Conditioning, UnsupportedPatternsNameTheOffendingIndex) {
  auto c = analyse({0.5, 0.2, -1.0, 1.0});  // S = [0.5, 0.7, -0.3, 0.7]
  EXPECT_EQ(c.pattern, SignPattern::unsupported);
  EXPECT_EQ(c.offending, 2u);
  c = analyse({0.0, -0.5, 1.0});  // S = [0, -0.5, 0.5]
  EXPECT_EQ(c.pattern, SignPattern::unsupported);
  EXPECT_EQ(c.offending, 1u);
  c = analyse({-1.0, 0.5});  // S = [-1, -0.5]
  EXPECT_EQ(c.pattern, SignPattern::unsupported);
}

}  // namespace
