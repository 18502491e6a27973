// The safety-limits stage on its own (safety_limits.hpp): clamp, slew limit and stop ramp,
// against numbers worked out by hand below (binary-exact where stated, else 1e-12 V).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>

#include <pihyst/runtime/safety_limits.hpp>

namespace {

using namespace pihyst::runtime;

SafetyConfig config(double safe, double lo, double hi, double slew, double ramp) {
  SafetyConfig c;
  c.safe_output_v = safe;
  c.output_min_v = lo;
  c.output_max_v = hi;
  c.slew_rate_v_per_s = slew;
  c.ramp_rate_v_per_s = ramp;
  return c;
}

TEST(SafetyLimits, ClampsToTheOutputRangeAndSaysWhichSide) {
  const SafetyLimits s(config(2.0, 1.0, 9.0, 1000.0, 100.0), 1e-3);
  std::uint32_t f = 0;
  EXPECT_EQ(s.clamp(12.0, f), 9.0);
  EXPECT_EQ(f, static_cast<std::uint32_t>(trace_clamped_high));
  f = 0;
  EXPECT_EQ(s.clamp(0.5, f), 1.0);
  EXPECT_EQ(f, static_cast<std::uint32_t>(trace_clamped_low));
  f = 0;
  EXPECT_EQ(s.clamp(5.25, f), 5.25);
  EXPECT_EQ(s.clamp(9.0, f), 9.0);  // the bounds themselves are inside
  EXPECT_EQ(s.clamp(1.0, f), 1.0);
  EXPECT_EQ(f, 0u);
}

TEST(SafetyLimits, SlewLimitsOneSampleToRateTimesPeriod) {
  // 1000 V/s over 1 ms: 1 V per sample (binary exact: 1000 * 0.001 rounds to 1.0).
  const SafetyLimits s(config(0.0, 0.0, 10.0, 1000.0, 100.0), 1e-3);
  EXPECT_EQ(s.slew_step_v(), 1000.0 * 1e-3);
  std::uint32_t f = 0;
  EXPECT_DOUBLE_EQ(s.limit_slew(3.5, 2.0, f), 3.0);
  EXPECT_EQ(f, static_cast<std::uint32_t>(trace_slew_limited));
  f = 0;
  EXPECT_DOUBLE_EQ(s.limit_slew(0.25, 2.0, f), 1.0);
  EXPECT_EQ(f, static_cast<std::uint32_t>(trace_slew_limited));
  f = 0;
  EXPECT_EQ(s.limit_slew(2.75, 2.0, f), 2.75);  // within the window: untouched
  EXPECT_EQ(s.limit_slew(1.25, 2.0, f), 1.25);
  EXPECT_EQ(f, 0u);
  // 300 V/s at 0.1 ms: 0.03 V per sample
  const SafetyLimits t(config(0.0, 0.0, 10.0, 300.0, 100.0), 1e-4);
  EXPECT_NEAR(t.limit_slew(5.0, 4.0, f), 4.03, 1e-12);
  EXPECT_NEAR(t.limit_slew(3.0, 4.0, f), 3.97, 1e-12);
}

// The stop ramp reaches the safe output in ceil(|x - safe| / (rate * period)) samples, moves
// by at most one ramp step per sample, never overshoots, and then stays there.
TEST(SafetyLimits, StopRampReachesTheSafeOutputInTheCountedSamples) {
  struct Row {
    double x, safe, rate, period;
    int samples;  // ceil(|x - safe| / (rate * period)), by hand
  } rows[] = {
      {7.3, 0.0, 500.0, 1e-3, 15},     // 7.3 / 0.5 = 14.6
      {2.0, 5.0, 400.0, 1e-3, 8},      // 3 / 0.4 = 7.5 (upwards)
      {9.996, 0.0, 100.0, 1e-4, 1000},  // 9.996 / 0.01 = 999.6
      {5.0, 5.0, 100.0, 1e-4, 0},      // already there
      {4.995, 5.0, 100.0, 1e-4, 1},    // within one step
  };
  for (const Row& r : rows) {
    const SafetyLimits s(config(r.safe, 0.0, 10.0, 1e4, r.rate), r.period);
    const double step = r.rate * r.period;
    double x = r.x;
    int n = 0;
    while (x != r.safe && n < 100000) {
      const double next = s.ramp(x);
      EXPECT_LE(std::fabs(next - x), step * (1 + 1e-12)) << r.x << " -> " << r.safe;
      EXPECT_LE(std::fabs(next - r.safe), std::fabs(x - r.safe)) << "no overshoot";
      x = next;
      ++n;
    }
    const int expected = static_cast<int>(std::ceil(std::fabs(r.x - r.safe) / step - 1e-9));
    EXPECT_EQ(expected, r.samples) << "the table's hand count";
    EXPECT_EQ(n, r.samples) << r.x << " -> " << r.safe << " at " << step << " V/sample";
    EXPECT_EQ(s.ramp(x), r.safe) << "stays at the safe output";
  }
}

}  // namespace
