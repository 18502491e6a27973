#include <gtest/gtest.h>

#include <pihyst/runtime/histogram.hpp>

using pihyst::runtime::LatencyHistogram;

namespace {

TEST(LatencyHistogram, BinsAreMonotoneAndCoverTheirValues) {
  std::size_t prev = 0;
  for (std::int64_t ns = 0; ns < 2000000000; ns = ns < 1000 ? ns + 100 : ns + ns / 97) {
    const std::size_t b = LatencyHistogram::bin_of(ns);
    EXPECT_GE(b, prev);
    EXPECT_LE(LatencyHistogram::lower_us(b), static_cast<double>(ns) / 1000.0 + 1e-9) << ns;
    if (b + 1 < LatencyHistogram::bins) {
      EXPECT_GT(LatencyHistogram::lower_us(b + 1), static_cast<double>(ns) / 1000.0 - 0.1) << ns;
    }
    prev = b;
  }
  EXPECT_EQ(LatencyHistogram::bin_of(-5), 0u);
}

// 1..10000 us, one sample each: the q-quantile is q x 10000 us, to the bins'
// resolution (0.2 % above 102.4 us).
TEST(LatencyHistogram, PercentilesOfAKnownSample) {
  LatencyHistogram h;
  for (int us = 1; us <= 10000; ++us) h.record(static_cast<std::int64_t>(us) * 1000);
  EXPECT_EQ(h.total(), 10000u);
  EXPECT_NEAR(h.percentile_us(0.5), 5000.0, 5000.0 * 0.002 + 1);
  EXPECT_NEAR(h.percentile_us(0.99), 9900.0, 9900.0 * 0.002 + 1);
  EXPECT_NEAR(h.percentile_us(0.999), 9990.0, 9990.0 * 0.002 + 1);
  EXPECT_DOUBLE_EQ(h.max_us(), 10000.0);
  h.reset();
  EXPECT_EQ(h.percentile_us(0.5), 0.0);
}

}  // namespace
