// The numerics at the edges: tolerances relative to the model's scale,
// turns robust to round-off on flats, overshoots at the range end, unreachable
// set-points flagged, magnitudes that would overflow refused. The expectations are
// properties (scale invariance, the plant's own output tracked to round-off) or the
// paper's numbers, not values taken from the code.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>
#include <vector>

#include <pihyst/compensator.hpp>
#include <pihyst/text/error_text.hpp>
#include <pihyst/offline/trajectory_tools.hpp>
#include <pihyst/paper.hpp>
#include <pihyst/reachable_range.hpp>

#include "test_support.hpp"

namespace {

using pihyst::paper::TrianglePath;
using pihyst::test::plant_output;

// The Section III-D model with z in another unit: z = ws^T S_d[y] with ws x s gives
// z' = s z exactly (d is on the y axis and stays).
struct ScaledModel {
  std::vector<double> d, ws;
  pihyst::ModelParams<double> p;
  explicit ScaledModel(double s) : d(pihyst::paper::sec3d_dz_thresholds.begin(), pihyst::paper::sec3d_dz_thresholds.end()),
                                   ws(pihyst::paper::sec3d_dz_weights.begin(), pihyst::paper::sec3d_dz_weights.end()) {
    p = pihyst::paper::sec3d_model();
    for (double& w : ws) w *= s;
    p.dz_thresholds = d;
    p.dz_weights = ws;
  }
};

std::vector<double> path_samples(const TrianglePath& path) {
  std::vector<double> x;
  for (std::size_t i = 0; i < path.size(); ++i) x.push_back(path[i]);
  return x;
}

// Preview's counters do not depend on the unit of z: the same trajectory in other
// units gives the same reversals, inexact samples and infeasible segments.
TEST(NumericEdges, PreviewCountersDoNotDependOnTheUnitOfZ) {
  std::vector<double> x;  // random input extrema over 0..10 V, so the desired is reachable
  std::mt19937_64 rng(7);
  double from = 0;
  for (int e = 0; e < 12; ++e) {
    const double to = std::uniform_real_distribution<double>(0.0, 10.0)(rng);
    for (int k = 1; k <= 300; ++k) x.push_back(from + (to - from) * k / 300.0);
    from = to;
  }
  std::uint64_t turns = 0;
  for (std::size_t i = 2; i < x.size(); ++i) turns += (x[i] - x[i - 1]) * (x[i - 1] - x[i - 2]) < 0;
  pihyst::PreviewStatus first{};
  for (double s : {1e-12, 1e-6, 1.0, 1e6}) {
    const ScaledModel m(s);
    const std::vector<double> z = plant_output(m.p, x);
    const auto targets = pihyst::offline::next_extremum_targets(z);
    pihyst::CompensatorOptions<double> opt;
    opt.method = pihyst::Method::preview;
    pihyst::Compensator<double> comp;
    ASSERT_FALSE(comp.configure(m.p, opt));
    for (std::size_t i = 0; i < z.size(); ++i) (void)comp.step({z[i], targets.value[i], targets.known[i] != 0});
    const pihyst::PreviewStatus st = comp.preview_status();
    std::printf("[ info ] scale %g: reversals %llu, inexact %llu, infeasible %llu, late %llu\n", s,
                static_cast<unsigned long long>(st.reversals), static_cast<unsigned long long>(st.inexact_samples),
                static_cast<unsigned long long>(st.infeasible_segments), static_cast<unsigned long long>(st.late_reversals));
    if (s == 1e-12) {
      first = st;
      EXPECT_EQ(st.reversals, turns);  // one reversal per turning point of the input path
    }
    EXPECT_EQ(st.reversals, first.reversals) << "scale " << s;
    EXPECT_EQ(st.inexact_samples, first.inexact_samples) << "scale " << s;
    EXPECT_EQ(st.infeasible_segments, first.infeasible_segments) << "scale " << s;
    EXPECT_EQ(st.late_reversals, first.late_reversals) << "scale " << s;
  }
}

// Round-off wiggles on a flat stretch are no turning points.
TEST(NumericEdges, WigglesOnAFlatAreNoTurns) {
  std::vector<double> z;
  for (int i = 0; i <= 100; ++i) z.push_back(0.1 * i);                  // rise to 10
  for (int i = 0; i < 200; ++i) z.push_back(10.0 + (i % 2 ? 5e-17 : -5e-17) * 10);  // a flat with wiggles
  for (int i = 1; i <= 100; ++i) z.push_back(10.0 - 0.1 * i);           // fall to 0
  for (int i = 1; i <= 50; ++i) z.push_back(0.1 * i);                   // rise to 5
  const auto t = pihyst::offline::next_extremum_targets(z);
  // exactly two real turning points: the top (somewhere on the flat) and the bottom
  std::vector<double> turn_values;
  for (std::size_t i = 0; i + 1 < z.size(); ++i)
    if (t.known[i] && t.value[i] == z[i] && (t.value[i + 1] != t.value[i] || !t.known[i + 1])) turn_values.push_back(z[i]);
  ASSERT_EQ(turn_values.size(), 2u);
  EXPECT_NEAR(turn_values[0], 10.0, 1e-14);
  EXPECT_NEAR(turn_values[1], 0.0, 1e-14);
  EXPECT_EQ(t.known.back(), 0);  // the last run ends in no turn
}

// Singularity-free on the plant's own output: a first set-point of 1e-16 instead of 0 is
// round-off, not a turn of the virgin dip (it used to mirror the dip: 0.078 um).
TEST(NumericEdges, SingularityFreeIgnoresARoundOffFirstSetPoint) {
  const pihyst::ModelParams<double> p = pihyst::paper::sec3d_model();
  std::vector<double> z = plant_output(p, path_samples(TrianglePath{10.0, 1e-3, 4}));
  for (double first : {0.0, 1e-16, -1e-16}) {
    z[0] = first;
    pihyst::Compensator<double> comp;
    ASSERT_FALSE(comp.configure(p));
    pihyst::PiModel<double> plant;
    ASSERT_FALSE(plant.configure(p));
    double worst = 0;
    for (double zi : z) worst = std::max(worst, std::fabs(plant.step(comp.step(zi).x) - zi));
    EXPECT_LT(worst, 1e-12) << "first set-point " << first;  // math.md §3: max 3.7e-14
  }
}

// A trajectory that ends inside the top overshoot (0 -> 10 -> 9.95 V on the Section
// III-D plant): reachable only by reversing at the range end; preview does that and
// tracks it to round-off except at the reversal sample (within one sample's step).
TEST(NumericEdges, PreviewReversesAtTheRangeEndIntoAnOvershoot) {
  const pihyst::ModelParams<double> p = pihyst::paper::sec3d_model();
  std::vector<double> x;
  for (int i = 0; i <= 1000; ++i) x.push_back(0.01 * i);
  for (int i = 1; i <= 5; ++i) x.push_back(10.0 - 0.01 * i);
  const std::vector<double> z = plant_output(p, x);
  ASSERT_GT(z.back(), z[1000]);  // the overshoot: falling input, rising output
  const auto targets = pihyst::offline::next_extremum_targets(z);
  pihyst::CompensatorOptions<double> opt;
  opt.method = pihyst::Method::preview;
  pihyst::Compensator<double> comp;
  ASSERT_FALSE(comp.configure(p, opt));
  pihyst::PiModel<double> plant;
  ASSERT_FALSE(plant.configure(p));
  double max_step = 0;
  for (std::size_t i = 1; i < z.size(); ++i) max_step = std::max(max_step, std::fabs(z[i] - z[i - 1]));
  std::size_t inexact = 0;
  for (std::size_t i = 0; i < z.size(); ++i) {
    const auto r = comp.step({z[i], targets.value[i], targets.known[i] != 0});
    EXPECT_GE(r.x_request, -1e-9) << i;
    EXPECT_LE(r.x_request, 10.0 + 1e-9) << i;  // never asks for more than the range
    const double e = std::fabs(plant.step(r.x) - z[i]);
    EXPECT_LE(e, max_step + 1e-12) << i;
    inexact += e > 1e-9;
  }
  EXPECT_LE(inexact, 3u);  // the virgin start and the reversal at 10 V
  EXPECT_LT(std::fabs(plant.output() - z.back()), 1e-9);
}

// A set-point beyond the model's reachable outputs (above the top of the overshoot) is
// flagged, for every method; inside the range it is not.
TEST(NumericEdges, UnreachableSetPointsAreFlagged) {
  const pihyst::ModelParams<double> p = pihyst::paper::sec3d_model();
  // the reachable top: the plant's own maximum over its major loop, overshoot included
  std::vector<double> x;
  for (int c = 0; c < 2; ++c) {
    for (int i = 0; i <= 10000; ++i) x.push_back(1e-3 * i);
    for (int i = 1; i <= 10000; ++i) x.push_back(10.0 - 1e-3 * i);
  }
  const std::vector<double> z = plant_output(p, x);
  const double top = *std::max_element(z.begin(), z.end()), bottom = *std::min_element(z.begin(), z.end());
  for (pihyst::Method method : {pihyst::Method::singularity_free, pihyst::Method::preview, pihyst::Method::classical}) {
    pihyst::CompensatorOptions<double> opt;
    opt.method = method;
    opt.allow_ill_conditioned = true;
    pihyst::Compensator<double> comp;
    ASSERT_FALSE(comp.configure(p, opt));
    EXPECT_NEAR(comp.reachable_z().hi, top, 1e-9);
    EXPECT_NEAR(comp.reachable_z().lo, bottom, 1e-9);
    EXPECT_EQ(comp.step(top - 1e-6).flags & pihyst::step_unreachable, 0u);
    EXPECT_NE(comp.step(top + 0.01).flags & pihyst::step_unreachable, 0u) << pihyst::method_name(method);
    EXPECT_NE(comp.step(bottom - 0.01).flags & pihyst::step_unreachable, 0u) << pihyst::method_name(method);
  }
}

// Weights whose sums, eq (9) products or squared outputs overflow are refused, naming
// the field; so are thresholds that would.
TEST(NumericEdges, MagnitudesThatOverflowAreRefused) {
  std::vector<double> w(pihyst::paper::sec3d_weights.begin(), pihyst::paper::sec3d_weights.end());
  pihyst::ModelParams<double> p = pihyst::paper::sec3d_model();
  w[3] = 1e200;
  p.play_weights = w;
  pihyst::Compensator<double> comp;
  pihyst::Error e = comp.configure(p);
  EXPECT_EQ(e.code, pihyst::Errc::overflows);
  EXPECT_EQ(std::string(e.field), "play.weights");
  EXPECT_EQ(e.index, 3u);
  pihyst::PiModel<double> model;
  EXPECT_EQ(model.configure(p).code, pihyst::Errc::overflows);
  // a large but safe unit of z is taken (outputs ~1e150, squares ~1e300)
  const ScaledModel big(1e149);
  EXPECT_FALSE(comp.configure(big.p));
  EXPECT_TRUE(std::isfinite(comp.reachable_z().hi));
  const ScaledModel huge(1e160);
  e = comp.configure(huge.p);
  EXPECT_EQ(e.code, pihyst::Errc::overflows);
  EXPECT_EQ(std::string(e.field), "dead_zone.weights");
  std::vector<double> r(pihyst::paper::sec3d_thresholds.begin(), pihyst::paper::sec3d_thresholds.end());
  r.back() = 1e300;
  p = pihyst::paper::sec3d_model();
  p.play_thresholds = r;
  e = comp.configure(p);
  EXPECT_EQ(e.code, pihyst::Errc::overflows);
  EXPECT_EQ(std::string(e.field), "play.thresholds");
}

// The classical refusal says what "S_k > 0" means when S_k is positive but within the
// zero tolerance.
TEST(NumericEdges, ClassicalRefusalExplainsTheZeroTolerance) {
  std::vector<double> w{1e-12, 100.0, 1.0};
  std::vector<double> r{0, 1, 2}, d{0}, ws{1};
  pihyst::ModelParams<double> p;
  p.play_thresholds = r;
  p.play_weights = w;
  p.dz_thresholds = d;
  p.dz_weights = ws;
  pihyst::CompensatorOptions<double> opt;
  opt.method = pihyst::Method::classical;
  pihyst::Compensator<double> comp;
  const pihyst::Error e = comp.configure(p, opt);
  ASSERT_EQ(e.code, pihyst::Errc::not_well_conditioned);
  EXPECT_NE(pihyst::text::to_string(e).find("S_k > zero_tolerance x max |S_k|"), std::string::npos) << pihyst::text::to_string(e);
}

}  // namespace
