#include <gtest/gtest.h>

#include <array>
#include <vector>

#include <pihyst/classical_inverse.hpp>
#include <pihyst/dead_zone.hpp>
#include <pihyst/paper.hpp>

namespace {

// eq (4)
TEST(DeadZone, OneSidedOperator) {
  EXPECT_EQ(pihyst::dead_zone(5.0, 0.0), 5.0);
  EXPECT_EQ(pihyst::dead_zone(-5.0, 0.0), -5.0);  // d = 0 passes negative values too
  EXPECT_EQ(pihyst::dead_zone(5.0, 8.0), 0.0);
  EXPECT_EQ(pihyst::dead_zone(10.0, 8.0), 2.0);
}

// eq (5) on the Section III-D set, by hand: z(20) = 0.48538*20 - 0.02548*12 - 0.01384*8.
TEST(DeadZoneSet, Eq5Sec3dByHand) {
  pihyst::DeadZoneSet<double, 3> dz;
  ASSERT_FALSE(dz.configure(pihyst::paper::sec3d_dz_thresholds, pihyst::paper::sec3d_dz_weights));
  EXPECT_NEAR(dz.apply(20.0), 0.48538 * 20 - 0.02548 * 12 - 0.01384 * 8, 1e-12);
  EXPECT_NEAR(dz.apply(4.0), 0.48538 * 4, 1e-12);
  EXPECT_NEAR(dz.apply(-1.0), -0.48538, 1e-12);
}

// The inverse set of eq (9) is the exact inverse of the piecewise-linear dead-zone map.
TEST(DeadZoneSet, InverseIsExact) {
  pihyst::DeadZoneSet<double, 3> dz, inv;
  ASSERT_FALSE(dz.configure(pihyst::paper::sec3d_dz_thresholds, pihyst::paper::sec3d_dz_weights));
  ASSERT_FALSE(pihyst::invert_dead_zone(dz, inv));
  // d'_1 = z(8) = 0.48538*8
  EXPECT_NEAR(inv.thresholds()[1], 0.48538 * 8, 1e-12);
  for (double y = -5; y <= 40; y += 0.01) EXPECT_NEAR(inv.apply(dz.apply(y)), y, 1e-12);
}

TEST(DeadZoneSet, NonInvertibleSetIsRefused) {
  const std::array<double, 2> d{0, 1}, ws{0.5, -0.6};  // cumulative -0.1 above y = 1
  pihyst::DeadZoneSet<double, 2> dz, inv;
  ASSERT_FALSE(dz.configure(d, ws));
  const pihyst::Error e = pihyst::invert_dead_zone(dz, inv);
  EXPECT_EQ(e.code, pihyst::Errc::dead_zone_not_invertible);
  EXPECT_EQ(e.index, 1u);
}

}  // namespace
