// pihyst repro table2 with other play-threshold layouts (docs/numbers.md): the structure of
// the identified model decides whether the mapping matters. The references are the paper's
// statements, not numbers from this code: the transform has no effect on a well-conditioned
// model (Section III-C, math.md §3), and Table I is built for one major loop, so off it the
// mapping is an approximation (Section V, math.md §3.3).
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include <pihyst/repro/table2.hpp>

namespace {

using pihyst::repro::Table2Options;
using pihyst::repro::Table2Result;

double rms(const Table2Result& r, const char* motion, const char* method) {
  const auto* row = r.row(motion, method);
  EXPECT_TRUE(row) << motion << " " << method;
  return row ? row->loop.rmse_um : NAN;
}

Table2Result with_thresholds(double (*r_k)(double k)) {
  Table2Options o;
  o.play_thresholds.clear();
  for (int k = 0; k < 12; ++k) o.play_thresholds.push_back(r_k(k));
  return pihyst::repro::table2(o);
}

// r_k = 5k/11: the first interval averages the plant's negative initial slope away; the
// model is well-conditioned at every rate and the mapping changes nothing (the same error,
// to rounding: 1e-9 relative).
TEST(Table2Layouts, OneSidedLayoutIsWellConditionedAndTheMappingChangesNothing) {
  const Table2Result r = with_thresholds([](double k) { return 5.0 * k / 11.0; });
  EXPECT_EQ(r.sign_pattern_slow, std::string(12, '+'));
  EXPECT_EQ(r.sign_pattern_fast, std::string(12, '+'));
  for (const char* motion : {"triangle", "nonperiodic", "sines"}) {
    const double without = rms(r, motion, "without-mapping"), with = rms(r, motion, "with-mapping");
    EXPECT_NEAR(with, without, 1e-9 * without) << motion;
  }
}

// r_k = 5 (k/11)^2: S_0 < 0 at every rate. On the triangle, the loop Table I is built for,
// the mapping more than halves the error; on the non-periodic ramps, off that loop, it does
// not reduce it by even 10 %.
TEST(Table2Layouts, QuadraticLayoutTheMappingHelpsOnTheLoopOnly) {
  const Table2Result r = with_thresholds([](double k) { return 5.0 * (k / 11.0) * (k / 11.0); });
  EXPECT_EQ(r.sign_pattern_slow.substr(0, 1), "-");
  EXPECT_EQ(r.sign_pattern_fast.substr(0, 1), "-");
  EXPECT_LT(rms(r, "triangle", "with-mapping"), 0.5 * rms(r, "triangle", "without-mapping"));
  EXPECT_GT(rms(r, "nonperiodic", "with-mapping"), 0.9 * rms(r, "nonperiodic", "without-mapping"));
}

}  // namespace
