// Identification from simulated records of the paper's Section III-D plant.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <optional>
#include <random>
#include <vector>

#include <pihyst/classical_inverse.hpp>
#include <pihyst/conditioning.hpp>
#include <pihyst/identify/fit.hpp>
#include <pihyst/identify/layout.hpp>
#include <pihyst/model.hpp>
#include <pihyst/paper.hpp>

#include "test_support.hpp"

namespace {

namespace id = pihyst::identify;
using pihyst::paper::sec3d_dz_weights;
using pihyst::paper::sec3d_thresholds;
using pihyst::paper::sec3d_weights;

using pihyst::test::legs;
using pihyst::test::plant_output;

// Triangles 0 -> 10 -> 0 twice, then 14 random extrema in [0, 10] (non-periodic).
std::vector<double> excitation(unsigned seed, double step) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> ext{10, 0, 10, 0};
  double lo = 0, hi = 10;
  for (int i = 0; i < 14; ++i) {
    if (i % 2 == 0) {
      hi = lo + (10 - lo) * (0.3 + 0.7 * u(rng));
      ext.push_back(hi);
    } else {
      lo = hi * 0.8 * u(rng);
      ext.push_back(lo);
    }
  }
  return legs(ext, step);
}

// d' of the plant's inverse dead zone, eq (9) written out: d'_j = sum_{i<=j} ws_i (d_j - d_i).
std::vector<double> sec3d_inverse_dz_thresholds() {
  const double* ws = sec3d_dz_weights.data();
  return {0.0, ws[0] * 8.0, ws[0] * 12.0 + ws[1] * (12.0 - 8.0)};
}

id::FitOptions sec3d_options() {
  id::FitOptions o;
  o.play_thresholds.assign(sec3d_thresholds.begin(), sec3d_thresholds.end());
  o.dz_output_thresholds = sec3d_inverse_dz_thresholds();
  o.dead_zone_first_weight = sec3d_dz_weights[0];  // the normalisation that matches the paper's scale
  return o;
}

void expect_relative(const std::vector<double>& got, const double* want, std::size_t n, double tol, const char* what) {
  ASSERT_EQ(got.size(), n) << what;
  for (std::size_t k = 0; k < n; ++k)
    EXPECT_LE(std::fabs(got[k] - want[k]), tol * std::fabs(want[k])) << what << "[" << k << "] = " << got[k]
                                                                       << ", want " << want[k];
}

TEST(Layout, UniformAndOneSided) {
  const auto u = id::play_thresholds(id::Layout::uniform, 4, 0.0, 10.0);
  const std::vector<double> ue{0, 1.25, 2.5, 3.75};  // k * 10 / (2 * 4)
  for (std::size_t k = 0; k < 4; ++k) EXPECT_DOUBLE_EQ(u[k], ue[k]);
  const auto o = id::play_thresholds(id::Layout::one_sided, 6, 0.0, 10.0);
  const std::vector<double> oe{0, 1, 2, 3, 4, 5};  // r_n = 10 / 2, the paper's Section II layout
  for (std::size_t k = 0; k < 6; ++k) EXPECT_DOUBLE_EQ(o[k], oe[k]);
  const auto d = id::dead_zone_output_thresholds(3, 15.0);
  EXPECT_DOUBLE_EQ(d[1], 5.0);
  EXPECT_DOUBLE_EQ(d[2], 10.0);
  EXPECT_THROW(id::play_thresholds(id::Layout::uniform, 0, 0.0, 10.0), id::FitError);
}

// Noise-free: eq (6) recovers the plant, negative weights included, to 1e-6 relative.
TEST(EquationError, RecoversSec3dPlantWeightsNoiseFree) {
  std::vector<id::Record> recs(2);
  recs[0].x = legs({10, 0, 10, 0}, 2e-3);                 // triangles
  recs[1].x = excitation(7, 2e-3);                        // non-periodic
  for (auto& r : recs) r.z = plant_output(pihyst::paper::sec3d_model(), r.x);
  const id::FittedModel m = id::fit_equation_error(recs, sec3d_options());
  expect_relative(m.play_weights, sec3d_weights.data(), 12, 1e-6, "w");
  expect_relative(m.dz_weights, sec3d_dz_weights.data(), 3, 1e-6, "ws");
  const double d[3] = {0, 8, 12};
  EXPECT_NEAR(m.dz_thresholds[1], d[1], 1e-6 * 8);
  EXPECT_NEAR(m.dz_thresholds[2], d[2], 1e-6 * 12);
  EXPECT_LT(m.report.rms_error, 1e-9);
  EXPECT_FALSE(m.report.well_conditioned);
  EXPECT_EQ(m.report.sign_pattern, "-+++++++++++");  // math.md §3: S_0 = -1.603, the rest > 0
  double worst = 0;
  for (std::size_t k = 0; k < 12; ++k) worst = std::max(worst, std::fabs(m.play_weights[k] / sec3d_weights[k] - 1));
  std::printf("[ info ] noise-free eq (6): max relative weight error %.3g, condition %.3g, rms %.3g um, %zu samples\n",
              worst, m.report.condition_number, m.report.rms_error, m.report.samples);
}

// The paper's hardware: 16-bit D/A on 0-10 V, a 0.08 um interferometer resolution
// (Gaussian noise of 0.04 um rms, then rounded to the 0.08 um grid) and a 16-bit A/D over
// 0-20 um. Fitted on one record, checked on a fresh one (another seed).
struct Noisy {
  std::vector<double> x, z_true, z_meas;
};
Noisy noisy_record(unsigned seed) {
  Noisy n;
  const double dac = 10.0 / 65535.0, adc = 20.0 / 65535.0, res = 0.08;
  for (double v : excitation(seed, 2e-3)) n.x.push_back(std::round(v / dac) * dac);
  n.z_true = plant_output(pihyst::paper::sec3d_model(), n.x);
  std::mt19937 rng(seed + 1000);
  std::normal_distribution<double> noise(0.0, 0.04);
  for (double z : n.z_true) {
    const double s = std::round((z + noise(rng)) / res) * res;
    n.z_meas.push_back(std::round(s / adc) * adc);
  }
  return n;
}

TEST(EquationError, NoisyFitPredictsFreshRecord) {
  const Noisy train = noisy_record(11), fresh = noisy_record(12);
  std::vector<id::Record> recs(1);
  recs[0].x = train.x;
  recs[0].z = train.z_meas;
  for (id::FitMethod method : {id::FitMethod::equation_error, id::FitMethod::constrained, id::FitMethod::output_error}) {
    const id::FittedModel m = id::fit(method, recs, sec3d_options());
    id::Record f;
    f.x = fresh.x;
    const auto zp = id::predict(m, f);
    std::vector<double> e_true, e_meas;
    for (std::size_t i = 0; i < zp.size(); ++i) {
      e_true.push_back(zp[i] - fresh.z_true[i]);
      e_meas.push_back(zp[i] - fresh.z_meas[i]);
    }
    const double rt = pihyst::test::rms(e_true), rm = pihyst::test::rms(e_meas);
    std::printf("[ info ] %s: fit rms %.4f um; fresh record rms vs truth %.4f um, vs measured %.4f um; %s\n",
                id::fit_method_name(method), m.report.rms_error, rt, rm, m.report.solver.c_str());
    // Stated bounds: within half the sensor resolution of the truth, and within the
    // resolution (0.08 um) of the fresh measurement.
    EXPECT_LT(rt, 0.04) << id::fit_method_name(method);
    EXPECT_LT(rm, 0.08) << id::fit_method_name(method);
  }
}

// The constrained fits never give a model the classical inverse refuses, even for this
// ill-conditioned plant (its unconstrained fit has S_0 < 0), with either constraint set.
TEST(Constrained, NeverYieldsNonInvertibleModel) {
  for (unsigned seed : {21u, 22u, 23u}) {
    const Noisy rec = noisy_record(seed);
    std::vector<id::Record> recs(1);
    recs[0].x = rec.x;
    recs[0].z = rec.z_meas;
    for (id::Constraints c : {id::Constraints::kuhnen, id::Constraints::invertibility}) {
      id::FitOptions o = sec3d_options();
      o.constraints = c;
      const id::FittedModel m = id::fit_constrained(recs, o);
      EXPECT_TRUE(m.report.well_conditioned) << m.report.sign_pattern;
      pihyst::ClassicalInverse<double> inv;
      EXPECT_FALSE(inv.configure(m.params())) << "seed " << seed;
      if (c == id::Constraints::kuhnen) {
        EXPECT_GT(m.play_weights[0], 0.0);
        for (std::size_t k = 1; k < 12; ++k) EXPECT_GE(m.play_weights[k], 0.0) << k;
      }
      for (double s : m.report.cumulative) EXPECT_GT(s, 0.0);
    }
  }
}

// Many dead zones on noisy records: the constrained and output-error fits keep every
// cumulative forward dead-zone slope within [1/10, 10] x ws_0 (FitOptions::
// dead_zone_slope_ratio), so no relay (a slope near 0, then a jump), and the fit predicts
// a fresh record better than the least-squares straight line through it (computed here).
TEST(Constrained, DeadZoneSlopesStayBoundedAndBeatAStraightLine) {
  for (unsigned seed : {31u, 32u}) {
    Noisy train = noisy_record(seed);
    std::mt19937 rng(seed + 77);
    std::normal_distribution<double> extra(0.0, 0.3);  // a noisier sensor than the paper's
    for (double& z : train.z_meas) z += extra(rng);
    std::vector<id::Record> recs(1);
    recs[0].x = train.x;
    recs[0].z = train.z_meas;
    id::FitOptions o;
    o.play_thresholds = id::play_thresholds(id::Layout::one_sided, 12, 0.0, 10.0);
    double zmax = 0;
    for (double z : train.z_meas) zmax = std::max(zmax, z);
    o.dz_output_thresholds = id::dead_zone_output_thresholds(10, zmax);
    o.max_evaluations = 300;
    const Noisy fresh = noisy_record(seed + 100);
    // the straight line z = a x + b fitted to the fresh record's truth
    double sx = 0, sz = 0, sxx = 0, sxz = 0;
    const double nn = static_cast<double>(fresh.x.size());
    for (std::size_t i = 0; i < fresh.x.size(); ++i)
      sx += fresh.x[i], sz += fresh.z_true[i], sxx += fresh.x[i] * fresh.x[i], sxz += fresh.x[i] * fresh.z_true[i];
    const double a = (nn * sxz - sx * sz) / (nn * sxx - sx * sx), b = (sz - a * sx) / nn;
    std::vector<double> e_line;
    for (std::size_t i = 0; i < fresh.x.size(); ++i) e_line.push_back(a * fresh.x[i] + b - fresh.z_true[i]);
    const double line = pihyst::test::rms(e_line);
    for (id::FitMethod method : {id::FitMethod::constrained, id::FitMethod::output_error}) {
      const id::FittedModel m = id::fit(method, recs, o);
      ASSERT_EQ(m.dz_weights.size(), 10u);
      double cs = 0;
      for (std::size_t j = 0; j < m.dz_weights.size(); ++j) {
        cs += m.dz_weights[j];
        EXPECT_GE(cs, m.dz_weights[0] / 10.0 * (1 - 1e-9)) << id::fit_method_name(method) << " seed " << seed << " j " << j;
        EXPECT_LE(cs, m.dz_weights[0] * 10.0 * (1 + 1e-9)) << id::fit_method_name(method) << " seed " << seed << " j " << j;
      }
      id::Record f;
      f.x = fresh.x;
      const auto zp = id::predict(m, f);
      std::vector<double> e;
      for (std::size_t i = 0; i < zp.size(); ++i) e.push_back(zp[i] - fresh.z_true[i]);
      const double r = pihyst::test::rms(e);
      std::printf("[ info ] seed %u %s, 10 dead zones: fresh rms vs truth %.4f um, straight line %.4f um\n", seed,
                  id::fit_method_name(method), r, line);
      EXPECT_LT(r, line) << id::fit_method_name(method) << " seed " << seed;
    }
  }
}

// Output error with free thresholds keeps them strictly increasing and does not lose
// accuracy against the equation-error start on noise-free data from a coarser layout.
TEST(OutputError, FreeThresholdsStayIncreasingAndImprove) {
  std::vector<id::Record> recs(1);
  recs[0].x = excitation(5, 1e-2);
  recs[0].z = plant_output(pihyst::paper::sec3d_model(), recs[0].x);
  id::FitOptions o;
  o.play_thresholds = id::play_thresholds(id::Layout::one_sided, 6, 0.0, 10.0);
  o.dz_output_thresholds = id::dead_zone_output_thresholds(2, 15.0);
  o.constraints = id::Constraints::none;
  const id::FittedModel ls = id::fit_equation_error(recs, o);
  o.free_thresholds = true;
  o.max_evaluations = 400;
  const id::FittedModel oe = id::fit_output_error(recs, o);
  std::printf("[ info ] 6 plays, 2 dead zones: equation error rms %.4f um, output error (free thresholds) %.4f um; %s\n",
              ls.report.rms_error, oe.report.rms_error, oe.report.solver.c_str());
  EXPECT_LE(oe.report.rms_error, ls.report.rms_error);
  EXPECT_EQ(oe.play_thresholds[0], 0.0);
  for (std::size_t k = 1; k < oe.play_thresholds.size(); ++k) EXPECT_GT(oe.play_thresholds[k], oe.play_thresholds[k - 1]);
  for (std::size_t j = 1; j < oe.dz_thresholds.size(); ++j) EXPECT_GT(oe.dz_thresholds[j], oe.dz_thresholds[j - 1]);
}

// A rate-dependent plant with a known affine law; triangle records at 3 velocities
// (weights constant within each record). The joint fit recovers alpha and beta.
TEST(RateFit, RecoversAffineLawFromThreeVelocities) {
  std::vector<double> alpha(sec3d_weights.begin(), sec3d_weights.end()), beta(12);
  for (std::size_t k = 0; k < 12; ++k) beta[k] = 0.01 * (static_cast<double>(k % 4) - 1.5) * (1 + 0.1 * static_cast<double>(k));
  const double T = 1e-4;  // s
  std::vector<id::Record> recs;
  for (double v : {20.0, 50.0, 100.0}) {  // V/s; every leg a whole number of samples
    id::Record r;
    r.x = legs({10, 0, 10, 0, 6, 2, 8, 0}, v * T);
    std::vector<double> w(12);
    for (std::size_t k = 0; k < 12; ++k) w[k] = alpha[k] + beta[k] * v;
    pihyst::ModelParams<double> p = pihyst::paper::sec3d_model();
    p.play_weights = w;
    r.z = plant_output(p, r.x);
    for (std::size_t i = 0; i < r.x.size(); ++i) r.t.push_back(static_cast<double>(i) * T);  // the record's own time column
    recs.push_back(r);
  }
  id::FitOptions o = sec3d_options();
  o.rate_signal = id::RateSignal::input;  // velocities estimated from x (the triangles' rate)
  const id::FittedModel m = id::fit_rate(recs, o);
  ASSERT_EQ(m.report.record_velocities.size(), 3u);
  EXPECT_NEAR(m.report.record_velocities[0], 20.0, 20.0 * 1e-9);
  EXPECT_NEAR(m.report.record_velocities[2], 100.0, 100.0 * 1e-9);
  expect_relative(m.play_weights, alpha.data(), 12, 1e-6, "alpha");
  double worst = 0;
  for (std::size_t k = 0; k < 12; ++k) {
    EXPECT_NEAR(m.rate_slopes[k], beta[k], 1e-6 * std::fabs(beta[k])) << k;
    worst = std::max(worst, std::fabs(m.rate_slopes[k] / beta[k] - 1));
  }
  expect_relative(m.dz_weights, sec3d_dz_weights.data(), 3, 1e-6, "ws");
  // S_k(v) = S_k(0) + v sum_{j<=k} beta_j: the lowest positive root, computed here
  double a = 0, b = 0, first = HUGE_VAL;
  for (std::size_t k = 0; k < 12; ++k) {
    a += alpha[k];
    b += beta[k];
    if (b != 0 && -a / b > 0) first = std::min(first, -a / b);
  }
  EXPECT_NEAR(m.report.sign_change_velocity, first, 1e-6 * first);
  std::printf("[ info ] rate fit: max relative slope error %.3g, rms %.3g um, condition %.3g, v = %.17g %.17g %.17g\n", worst,
              m.report.rms_error, m.report.condition_number, m.report.record_velocities[0], m.report.record_velocities[1],
              m.report.record_velocities[2]);
}

// The FitError a fit throws (every identification failure is one), or none.
template <class F>
std::optional<id::FitError> thrown(F&& f) {
  try {
    (void)f();
  } catch (const id::FitError& e) {
    return e;
  }
  return std::nullopt;
}

// Its sentence, checking that it is of the kind wanted.
template <class F>
std::string fit_error(F&& f, id::FitError::Kind want = id::FitError::Kind::data) {
  const std::optional<id::FitError> e = thrown(f);
  if (!e) {
    ADD_FAILURE() << "the fit did not fail";
    return {};
  }
  EXPECT_EQ(static_cast<int>(e->kind()), static_cast<int>(want)) << e->what();
  return e->what();
}

TEST(FitErrors, SayWhy) {
  id::FitOptions o = sec3d_options();
  {  // input never above 2 V: plays with r > 2 never move from the virgin state... the
     // dead zone above 3.88 um is never reached either
    std::vector<id::Record> recs(1);
    recs[0].x = legs({2, 0, 1.5, 0.5, 2, 0}, 1e-3);
    recs[0].z = plant_output(pihyst::paper::sec3d_model(), recs[0].x);
    const std::string e = fit_error([&] { return id::fit_equation_error(recs, o); });
    EXPECT_NE(e.find("rank-deficient"), std::string::npos) << e;
  }
  {  // NaN in the data names the record and the line
    std::vector<id::Record> recs(1);
    recs[0].source = "rec.csv";
    recs[0].x = legs({10, 0}, 1e-2);
    recs[0].z = plant_output(pihyst::paper::sec3d_model(), recs[0].x);
    recs[0].lines.resize(recs[0].x.size());
    for (std::size_t i = 0; i < recs[0].lines.size(); ++i) recs[0].lines[i] = i + 2;
    recs[0].z[100] = std::nan("");
    const std::string e = fit_error([&] { return id::fit_equation_error(recs, o); });
    EXPECT_NE(e.find("rec.csv line 102, column z"), std::string::npos) << e;
  }
  {  // too few samples for 14 parameters
    std::vector<id::Record> recs(1);
    recs[0].x = {0, 1, 2, 3, 4};
    recs[0].z = {0, 1, 2, 3, 4};
    const std::string e = fit_error([&] { return id::fit_equation_error(recs, o); });
    EXPECT_NE(e.find("too few samples"), std::string::npos) << e;
  }
  {  // rate fit at one velocity only
    std::vector<id::Record> recs(2);
    for (auto& r : recs) {
      r.x = legs({10, 0, 10}, 1e-2);
      r.z = plant_output(pihyst::paper::sec3d_model(), r.x);
      r.velocity = 5.0;
    }
    const std::string e = fit_error([&] { return id::fit_rate(recs, o); });
    EXPECT_NE(e.find("different velocities"), std::string::npos) << e;
  }
}

// Every identification failure is a FitError with the core Error's shape: the record
// column, the sample and the value (the sentence names the record and its line); the
// layout's options by the model's own validation, under model.hpp's field names.
TEST(FitErrors, CarryFieldIndexAndValue) {
  const id::FitOptions o = sec3d_options();
  std::vector<id::Record> recs(1);
  recs[0].source = "rec.csv";
  recs[0].x = legs({10, 0}, 1e-2);
  recs[0].z = plant_output(pihyst::paper::sec3d_model(), recs[0].x);
  recs[0].x[7] = 11.0;  // above input_max = 10
  const auto range = thrown([&] { return id::fit_equation_error(recs, o); });
  ASSERT_TRUE(range) << "x = 11 V outside [0, 10] was accepted";
  EXPECT_EQ(range->kind(), id::FitError::Kind::data);
  EXPECT_EQ(range->field(), "x");
  EXPECT_EQ(range->index(), 7u);
  EXPECT_EQ(range->value(), 11.0);
  EXPECT_STREQ(range->what(), "rec.csv sample 7, column x: 11 V is outside the input range [0, 10]");
  id::FitOptions bad = o;
  bad.play_thresholds[3] = bad.play_thresholds[2];  // not increasing
  recs[0].x[7] = 0.0;
  const auto layout = thrown([&] { return id::fit_constrained(recs, bad); });
  ASSERT_TRUE(layout) << "a repeated threshold was accepted";
  EXPECT_EQ(layout->kind(), id::FitError::Kind::options);
  EXPECT_EQ(layout->field(), "play.thresholds");
  EXPECT_EQ(layout->index(), 3u);
  EXPECT_EQ(layout->value(), bad.play_thresholds[3]);
  const auto none = thrown([] { return id::dead_zone_output_thresholds(0, 15.0); });
  ASSERT_TRUE(none) << "zero dead zones were accepted";
  EXPECT_EQ(none->kind(), id::FitError::Kind::options);
  EXPECT_EQ(none->field(), "dead_zones");
}

// Record::t is the record's own time column: checked with the record (one time per
// sample, strictly increasing), and what a rate fit estimates each velocity from.
TEST(Records, TimeColumnIsCheckedAndGivesTheVelocity) {
  const id::FitOptions o = sec3d_options();
  std::vector<id::Record> recs(1);
  recs[0].source = "rec.csv";
  recs[0].x = legs({10, 0, 10, 0}, 1e-2);
  recs[0].z = plant_output(pihyst::paper::sec3d_model(), recs[0].x);
  for (std::size_t i = 0; i < recs[0].x.size(); ++i) recs[0].t.push_back(1e-3 * static_cast<double>(i));
  recs[0].lines.resize(recs[0].x.size());
  for (std::size_t i = 0; i < recs[0].lines.size(); ++i) recs[0].lines[i] = i + 2;
  // x moves 1e-2 V per 1e-3 s: 10 V/s, total variation 40 V over the duration
  const double duration = 1e-3 * static_cast<double>(recs[0].x.size() - 1);
  EXPECT_NEAR(id::record_velocity(recs[0], id::RateSignal::input), 40.0 / duration, 1e-12 * 40.0 / duration);
  {
    std::vector<id::Record> r = recs;
    r[0].t[50] = r[0].t[49];
    const std::string e = fit_error([&] { return id::fit_equation_error(r, o); });
    EXPECT_NE(e.find("rec.csv line 52, column t: 0.049 is not after the previous"), std::string::npos) << e;
  }
  {
    std::vector<id::Record> r = recs;
    r[0].t.pop_back();
    const std::string e = fit_error([&] { return id::fit_equation_error(r, o); });
    // four legs of 10 V in steps of 0.01 V: 4 x 1000 + 1 samples
    EXPECT_NE(e.find("rec.csv: t has 4000 samples, x has 4001"), std::string::npos) << e;
  }
  {  // a rate fit without t nor velocity cannot know the record's velocity
    std::vector<id::Record> r(2, recs[0]);
    for (auto& x : r) x.t.clear();
    const std::string e = fit_error([&] { return id::fit_rate(r, o); });
    EXPECT_NE(e.find("the record's velocity is unknown"), std::string::npos) << e;
  }
}

}  // namespace
