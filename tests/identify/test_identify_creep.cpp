// Creep in the identification (math.md §8): eq (6) with creep regressors, the weight
// forms, the constrained variant and the checks of the records' time column and length.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <pihyst/identify/fit.hpp>
#include <pihyst/paper.hpp>
#include <pihyst/rate_model.hpp>

#include "test_support.hpp"

namespace {

namespace id = pihyst::identify;
using pihyst::paper::sec3d_dz_weights;
using pihyst::paper::sec3d_thresholds;
using pihyst::paper::sec3d_weights;
using pihyst::test::legs;

constexpr double kPeriod = 1e-4;  // 10 kHz

// A record of the Section III-D plant plus creep: its input legs at 1e-3 V per sample
// (1 s per 10 V), with holds, time column at kPeriod.
id::Record creep_record(const std::vector<double>& creep_r, const std::vector<double>& tau, const std::vector<double>& u,
                        unsigned variant) {
  std::vector<double> x = legs(variant == 0 ? std::vector<double>{10, 0, 10, 0} : std::vector<double>{7, 2, 9, 4, 6, 1},
                               1e-3);
  // holds: 0.5 s at the end of each record, where only the creep moves
  for (int i = 0; i < 5000; ++i) x.push_back(x.back());
  std::vector<double> x2 = legs({8}, 1e-3);
  for (int i = 0; i < 8000; ++i) x2.push_back(8.0);
  for (double v : x2) x.push_back(v);
  pihyst::RateModelParams<double> p;
  p.model = pihyst::paper::sec3d_model();
  p.rate.source = pihyst::RateSource::external;
  p.creep = {creep_r, tau, u, kPeriod};
  pihyst::RateDependentPiModel<double> g;
  EXPECT_FALSE(g.configure(p));
  id::Record r;
  r.source = "creep" + std::to_string(variant) + ".csv";
  r.x = x;
  for (std::size_t i = 0; i < x.size(); ++i) {
    r.t.push_back(static_cast<double>(i) * kPeriod);
    r.z.push_back(g.step(x[i], 0.0));
  }
  return r;
}

id::FitOptions options(const std::vector<double>& creep_r, const std::vector<double>& tau, bool averaged) {
  id::FitOptions o;
  o.play_thresholds.assign(sec3d_thresholds.begin(), sec3d_thresholds.end());
  const double* ws = sec3d_dz_weights.data();
  o.dz_output_thresholds = {0.0, ws[0] * 8.0, ws[0] * 12.0 + ws[1] * (12.0 - 8.0)};
  o.dead_zone_first_weight = sec3d_dz_weights[0];
  o.creep.thresholds = creep_r;
  o.creep.time_constants = tau;
  o.creep.averaged = averaged;
  o.creep.ridge = 0.0;  // noise-free: the exact solution
  return o;
}

// Noise-free data of the model class: the fit recovers the creep weights and the plays'
// (the shadow-play columns give back what they absorbed), per tau and averaged.
TEST(CreepFit, RecoversPlantAndCreepWeightsNoiseFree) {
  const std::vector<double> cr{0.0, 0.4, 1.6};  // plays 0, 4 and 7 of the layout
  const std::vector<double> tau{0.01, 0.3};
  for (bool averaged : {false, true}) {
    const std::vector<double> u = averaged ? std::vector<double>{0.3, 0.2, 0.1}
                                           : std::vector<double>{0.3, 0.1, 0.2, 0.05, 0.1, 0.15};
    const std::vector<id::Record> recs{creep_record(cr, tau, u, 0), creep_record(cr, tau, u, 1)};
    const id::FittedModel m = id::fit_equation_error(recs, options(cr, tau, averaged));
    ASSERT_EQ(m.creep_weights.size(), u.size());
    for (std::size_t k = 0; k < u.size(); ++k) EXPECT_NEAR(m.creep_weights[k], u[k], 1e-6 * 0.3) << averaged << " " << k;
    for (std::size_t k = 0; k < 12; ++k)
      EXPECT_NEAR(m.play_weights[k], sec3d_weights[k], 1e-6 * std::fabs(sec3d_weights[k])) << averaged << " " << k;
    EXPECT_LT(m.report.rms_error, 1e-8);
    EXPECT_EQ(m.creep_time_constants, tau);
    EXPECT_TRUE(m.report.warnings.empty());
  }
}

// Without creep regressors the same records leave an error the creep explains.
TEST(CreepFit, WithoutCreepRegressorsTheErrorStays) {
  const std::vector<double> cr{0.0, 0.4, 1.6}, tau{0.01, 0.3}, u{0.3, 0.1, 0.2, 0.05, 0.1, 0.15};
  const std::vector<id::Record> recs{creep_record(cr, tau, u, 0), creep_record(cr, tau, u, 1)};
  id::FitOptions o = options(cr, tau, false);
  o.creep = {};
  const id::FittedModel m = id::fit_equation_error(recs, o);
  EXPECT_GT(m.report.rms_error, 1e-3);
}

// The constrained variant: creep weights >= 0 and an H the classical inverse accepts,
// even where the least-squares weights are negative.
TEST(CreepFit, ConstrainedKeepsCreepWeightsNonNegative) {
  const std::vector<double> cr{0.0, 0.4, 1.6}, tau{0.01, 0.3};
  const std::vector<double> u{0.3, -0.1, 0.2, 0.05, -0.1, 0.15};  // two negative
  const std::vector<id::Record> recs{creep_record(cr, tau, u, 0), creep_record(cr, tau, u, 1)};
  for (id::Constraints c : {id::Constraints::invertibility, id::Constraints::kuhnen}) {
    id::FitOptions o = options(cr, tau, false);
    o.constraints = c;
    const id::FittedModel m = id::fit_constrained(recs, o);
    for (std::size_t k = 0; k < m.creep_weights.size(); ++k) EXPECT_GE(m.creep_weights[k], 0.0) << k;
    EXPECT_TRUE(m.report.well_conditioned);
    pihyst::ClassicalInverse<double> inv;
    EXPECT_FALSE(inv.configure(m.params()));
  }
}

TEST(CreepFit, RefusesANonUniformTimeColumnNamingTheLine) {
  const std::vector<double> cr{0.0}, tau{0.01}, u{0.1};
  std::vector<id::Record> recs{creep_record(cr, tau, u, 0)};
  recs[0].lines.resize(recs[0].x.size());
  for (std::size_t i = 0; i < recs[0].lines.size(); ++i) recs[0].lines[i] = i + 2;
  recs[0].t[500] += 0.5 * kPeriod;  // steps 499->500 and 500->501 off by 50 %
  try {
    (void)id::fit_equation_error(recs, options(cr, tau, false));
    FAIL() << "a non-uniform time column was accepted";
  } catch (const id::FitError& e) {
    EXPECT_NE(std::string(e.what()).find("creep0.csv line 502, column t"), std::string::npos) << e.what();
  }
}

// Records shorter than the slowest tau: a warning naming tau and the length; shorter
// than tau / 100: refused.
TEST(CreepFit, ShortRecordsAreWarnedOrRefusedNamingTauAndLength) {
  const std::vector<double> cr{0.0, 0.4, 1.6}, tau{0.01, 0.3}, u{0.3, 0.1, 0.2, 0.05, 0.1, 0.15};
  const std::vector<id::Record> recs{creep_record(cr, tau, u, 0), creep_record(cr, tau, u, 1)};  // 6.1001 s, 5.2001 s
  {
    const id::FittedModel m = id::fit_equation_error(recs, options(cr, {0.01, 0.3, 20.0}, false));
    ASSERT_EQ(m.report.warnings.size(), 1u);
    EXPECT_NE(m.report.warnings[0].find("creep time constant 20 s"), std::string::npos) << m.report.warnings[0];
    EXPECT_NE(m.report.warnings[0].find("creep0.csv, 6.1001 s long"), std::string::npos) << m.report.warnings[0];
  }
  try {
    (void)id::fit_equation_error(recs, options(cr, {0.01, 1000.0}, false));
    FAIL() << "a record 200 times shorter than tau was accepted";
  } catch (const id::FitError& e) {
    EXPECT_EQ(e.field(), "creep.time_constants");
    EXPECT_NE(std::string(e.what()).find("creep time constant 1000 s"), std::string::npos) << e.what();
  }
  EXPECT_THROW((void)id::fit_equation_error(recs, options(cr, {0.01, -1.0}, false)), id::FitError);
}

// Creep from the holds (math.md §8.5): on a plant without creep the holds show none, so the
// creep weights are 0 even where H's layout is not the plant's; the joint fit of the same
// records lets its creep columns patch that layout error (the class this source removes).
TEST(CreepFromHolds, FindsNoCreepWhereThereIsNone) {
  const std::vector<double> none_r{0.0}, none_tau{0.01}, none_u{0.0};
  const std::vector<id::Record> recs{creep_record(none_r, none_tau, none_u, 0), creep_record(none_r, none_tau, none_u, 1)};
  id::FitOptions o = options({}, {}, false);
  o.play_thresholds = id::play_thresholds(id::Layout::uniform, 12, 0.0, 10.0);  // not the plant's layout
  o.creep.thresholds = o.play_thresholds;
  o.creep.time_constants = {0.01, 0.1, 1.0};
  o.creep.ridge = 1e-4;
  o.creep.source = id::CreepFitOptions::Source::holds;
  const id::FittedModel held = id::fit_equation_error(recs, o);
  EXPECT_EQ(held.report.creep_source, "holds");
  EXPECT_EQ(held.report.creep_holds, 4u);  // two per record: 0.5 s and 0.8 s, less the 10 ms settle
  EXPECT_NEAR(held.report.creep_hold_seconds, 2 * (0.5 + 0.8 - 2 * 0.01), 2 * 4 * kPeriod);
  ASSERT_EQ(held.creep_weights.size(), 36u);
  // noise-free: z is exactly constant in every hold, so the right-hand side is 0 up to rounding
  for (double u : held.creep_weights) EXPECT_LT(std::fabs(u), 1e-9);
  o.creep.source = id::CreepFitOptions::Source::joint;
  const id::FittedModel joint = id::fit_equation_error(recs, o);
  EXPECT_EQ(joint.report.creep_source, "joint");
  double largest = 0;
  for (double u : joint.creep_weights) largest = std::fmax(largest, std::fabs(u));
  EXPECT_GT(largest, 1e-3);  // the joint fit's creep columns took up the layout's error
}

// A creep in proportion to the hysteresis (u_ji = theta_j g_i, theta the relaxed play
// weights) is what the holds fit assumes; on noise-free data of that class, with the plant's
// layout, the spectrum g comes back. The profile comes from a fit without creep, whose
// weights lie between the instantaneous and the relaxed ones (1 - sum g = 95 % apart), so
// the recovery is not exact: within 5 % of each g_i, the creep's whole share.
TEST(CreepFromHolds, RecoversAProportionalCreepSpectrum) {
  const std::vector<double> r(sec3d_thresholds.begin(), sec3d_thresholds.end());
  const std::vector<double> tau{0.05, 0.5}, g{0.02, 0.03};
  std::vector<double> u;
  for (std::size_t j = 0; j < r.size(); ++j)
    for (double gi : g) u.push_back(sec3d_weights[j] / (1 - g[0] - g[1]) * gi);  // theta_j g_i, theta = w / (1 - sum g)
  const std::vector<id::Record> recs{creep_record(r, tau, u, 0), creep_record(r, tau, u, 1)};
  id::FitOptions o = options(r, tau, false);
  o.creep.ridge = 1e-8;
  o.creep.source = id::CreepFitOptions::Source::holds;
  const id::FittedModel m = id::fit_equation_error(recs, o);
  ASSERT_EQ(m.creep_weights.size(), 24u);
  double theta = 0;
  for (std::size_t j = 0; j < 12; ++j) theta += m.play_weights[j] + m.creep_weights[2 * j] + m.creep_weights[2 * j + 1];
  for (std::size_t t = 0; t < 2; ++t) {
    double s = 0;
    for (std::size_t j = 0; j < 12; ++j) s += m.creep_weights[2 * j + t];
    EXPECT_NEAR(s / theta, g[t], 0.05 * g[t]) << "tau " << tau[t];
  }
}

TEST(CreepFromHolds, RefusesWithoutHoldsOrWithThresholdsThatAreNotThePlays) {
  const std::vector<double> cr{0.0, 0.3}, tau{0.05};  // 0.3 V is no play's threshold
  const std::vector<double> u{0.01, 0.01};
  id::Record rec = creep_record(cr, tau, u, 0);
  id::FitOptions o = options(cr, tau, false);
  o.creep.source = id::CreepFitOptions::Source::holds;
  try {
    (void)id::fit_equation_error({rec}, o);
    FAIL() << "creep thresholds that are not the plays' were accepted";
  } catch (const id::FitError& e) {
    EXPECT_EQ(e.field(), "creep.source");
    EXPECT_NE(std::string(e.what()).find("must be the plays'"), std::string::npos) << e.what();
  }
  o.creep.thresholds = o.play_thresholds;
  for (auto* v : {&rec.x, &rec.z, &rec.t}) v->resize(30000);  // inside the legs 10, 0, 10, 0 (1e-3 V a sample): no hold
  try {
    (void)id::fit_equation_error({rec}, o);
    FAIL() << "records without a hold were accepted";
  } catch (const id::FitError& e) {
    EXPECT_EQ(e.field(), "creep.source");
    EXPECT_NE(std::string(e.what()).find("hold their input nowhere"), std::string::npos) << e.what();
  }
}

}  // namespace
