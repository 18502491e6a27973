// The rate-dependent model and compensator (math.md §5).
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <limits>
#include <cmath>
#include <cstdlib>
#include <new>
#include <random>
#include <utility>
#include <vector>

#include <pihyst/compensator.hpp>
#include <pihyst/paper.hpp>
#include <pihyst/rate_model.hpp>

#include "test_support.hpp"

#include "allocation_counter.hpp"

using pihyst::test::g_allocations;

namespace {

using pihyst::paper::TrianglePath;

// One sample at a rate given by the caller.
pihyst::StepInput<double> at_rate(double z, double v) {
  pihyst::StepInput<double> in;
  in.z = z;
  in.rate = v;
  return in;
}

// Section III-D plant whose first weight follows w_0(v) = 0.5 - 0.05 v (v in V/s): it
// turns negative above v = 10 V/s. The other weights drift by 0.2 % per V/s... of 1 V/s.
struct Law {
  std::vector<double> alpha, beta;
  Law() {
    alpha.assign(pihyst::paper::sec3d_weights.begin(), pihyst::paper::sec3d_weights.end());
    alpha[0] = 0.5;
    beta.assign(12, 0.0);
    beta[0] = -0.05;
    for (std::size_t k = 1; k < 12; ++k) beta[k] = 0.002 * alpha[k];
  }
  std::vector<double> at(double v) const {
    std::vector<double> w(12);
    for (std::size_t k = 0; k < 12; ++k) w[k] = alpha[k] + beta[k] * v;
    return w;
  }
};

pihyst::RateModelParams<double> rate_params(const Law& law, pihyst::RateSource source, double period, double initial) {
  pihyst::RateModelParams<double> p;
  p.model = pihyst::paper::sec3d_model();
  p.model.play_weights = law.alpha;
  p.rate_slopes = law.beta;
  p.rate.source = source;
  p.rate.sample_period = period;
  p.rate.initial_rate = initial;
  return p;
}

TEST(RateEstimator, RampAndFilterStepResponse) {
  pihyst::RateEstimator<double> est;
  pihyst::RateOptions<double> o;
  o.sample_period = 1e-3;
  ASSERT_FALSE(est.configure(o));
  EXPECT_EQ(est.update(1.0), 0.0);  // primes: the initial rate
  for (int i = 1; i <= 10; ++i) EXPECT_NEAR(est.update(1.0 - 0.25 * i), 250.0, 1e-9);  // |slope| of the ramp
  // First-order filter: a ramp of slope 100 from rest; after k samples the estimate is
  // 100 (1 - (1 - a)^k), a = 1 - exp(-T / tau).
  o.time_constant = 5e-3;
  ASSERT_FALSE(est.configure(o));
  const double a = 1.0 - std::exp(-1e-3 / 5e-3);
  (void)est.update(0.0);
  for (int k = 1; k <= 20; ++k) EXPECT_NEAR(est.update(0.1 * k), 100.0 * (1.0 - std::pow(1.0 - a, k)), 1e-9) << k;
  o.sample_period = 0;
  EXPECT_TRUE(est.configure(o));
}

// At constant velocity the rate-dependent model is the rate-independent one with the
// law's weights, sample by sample.
TEST(RateDependentModel, ConstantVelocityEqualsLawWeights) {
  const Law law;
  for (double v : {0.0, 4.0, 25.0}) {
    pihyst::RateDependentPiModel<double, 12, 3> rd;
    ASSERT_FALSE(rd.configure(rate_params(law, pihyst::RateSource::external, 1e-4, 0.0)));
    const auto w = law.at(v);
    pihyst::ModelParams<double> p = pihyst::paper::sec3d_model();
    p.play_weights = w;
    pihyst::PiModel<double, 12, 3> ri;
    ASSERT_FALSE(ri.configure(p));
    std::mt19937 rng(3);
    const auto x = pihyst::test::random_path(rng, 20000, 0.0, 10.0, 0.0);
    double worst = 0;
    for (double xi : x) worst = std::max(worst, std::fabs(rd.step(xi, v) - ri.step(xi)));
    EXPECT_LE(worst, 1e-12) << "v = " << v;
  }
}

// ... and so is the compensator: with the rate held at v it gives the inputs of the
// Compensator configured with w(v) (ill-conditioned at v = 25 V/s).
TEST(RateCompensator, ConstantVelocityEqualsRateIndependentCompensator) {
  const Law law;
  for (double v : {4.0, 25.0}) {
    pihyst::RateCompensator<double, 12, 3> rd;
    ASSERT_FALSE(rd.configure(rate_params(law, pihyst::RateSource::external, 1e-4, v)));
    const auto w = law.at(v);
    pihyst::ModelParams<double> p = pihyst::paper::sec3d_model();
    p.play_weights = w;
    pihyst::Compensator<double, 12, 3> ri;
    ASSERT_FALSE(ri.configure(p));
    pihyst::PiModel<double, 12, 3> plant;
    ASSERT_FALSE(plant.configure(p));
    const TrianglePath path{10.0, 2e-3, 4};
    double worst = 0;
    for (std::size_t i = 0; i < path.size(); ++i) {
      const double z = plant.step(path[i]);
      const auto a = rd.step(at_rate(z, v));
      const auto b = ri.step(z);
      worst = std::max(worst, std::fabs(a.x - b.x));
    }
    EXPECT_LE(worst, 1e-10) << "v = " << v;
  }
}

// model = plant: the plant's weights follow the same law at the triangle's velocity v
// (V/s), which the compensator is given (RateSource::external, as from a trajectory
// planner). Below 10 V/s the plant is well conditioned, above it S_0 = w_0 < 0. The
// singularity-free compensator inverts it exactly at both velocities; the classical
// inverse (eq 9 on the ill-conditioned weights) only below.
TEST(RateCompensator, ExactAcrossTheIllConditionedVelocity) {
  const Law law;
  const double T = 1e-4;
  for (double v : {5.0, 20.0}) {
    for (pihyst::Method method : {pihyst::Method::singularity_free, pihyst::Method::classical}) {
      const auto params = rate_params(law, pihyst::RateSource::external, T, v);
      pihyst::RateDependentPiModel<double, 12, 3> reference, plant;
      ASSERT_FALSE(reference.configure(params));
      ASSERT_FALSE(plant.configure(params));
      pihyst::CompensatorOptions<double> opt;
      opt.method = method;
      opt.allow_ill_conditioned = true;
      pihyst::RateCompensator<double, 12, 3> comp;
      ASSERT_FALSE(comp.configure(params, opt));
      const TrianglePath path{10.0, v * T, 4};
      std::vector<double> err;
      bool ill = false;
      for (std::size_t i = 0; i < path.size(); ++i) {
        const double z_desired = reference.step(path[i], v);
        const auto r = comp.step(at_rate(z_desired, v));
        ill = ill || !comp.conditioning().well_conditioned();
        err.push_back(plant.step(r.x, v) - z_desired);
      }
      EXPECT_EQ(ill, v > 10.0);
      const double e = pihyst::test::max_abs(err);
      std::printf("[ info ] v = %g V/s, %s: max |z - z_desired| = %.3g um, rms %.3g\n", v, pihyst::method_name(method), e,
                  pihyst::test::rms(err));
      if (method == pihyst::Method::singularity_free || v < 10.0) {
        EXPECT_LE(e, 1e-9) << v << " " << pihyst::method_name(method);
      } else {
        EXPECT_GT(e, 0.1) << "the classical inverse should fail above 10 V/s";
      }
    }
  }
}

// The rate from the desired output: on a ramp of the desired displacement the estimate
// is the ramp's slope, and the compensator uses the law at that rate.
TEST(RateCompensator, DesiredOutputRateDrivesTheLaw) {
  const Law law;
  pihyst::RateCompensator<double, 12, 3> comp;
  ASSERT_FALSE(comp.configure(rate_params(law, pihyst::RateSource::desired_output, 1e-3, 0.0)));
  double z = 0;
  for (int i = 0; i < 50; ++i) {
    (void)comp.step(z);
    z += 0.004;  // 4 um/s
  }
  EXPECT_NEAR(comp.rate(), 4.0, 1e-9);
  const auto w = law.at(4.0);
  for (std::size_t k = 0; k < 12; ++k) EXPECT_NEAR(comp.weights()[k], w[k], 1e-12) << k;
}

TEST(RateCompensator, StepIsNoexceptAndAllocatesNothing) {
  const Law law;
  pihyst::RateCompensator<double, 12, 3> comp;
  static_assert(noexcept(comp.step(1.0)), "step must be noexcept");
  static_assert(noexcept(comp.step(std::declval<const pihyst::StepInput<double>&>())), "step must be noexcept");
  for (pihyst::RateSource src : {pihyst::RateSource::desired_output, pihyst::RateSource::input}) {
    auto params = rate_params(law, src, 1e-4, 0.0);
    params.rate.time_constant = 1e-3;
    ASSERT_FALSE(comp.configure(params));
    pihyst::RateDependentPiModel<double, 12, 3> reference;
    ASSERT_FALSE(reference.configure(rate_params(law, pihyst::RateSource::input, 1e-4, 0.0)));
    const TrianglePath path{10.0, 2e-3, 4};
    double sink = 0;
    const long before = g_allocations.load();
    for (std::size_t i = 0; i < path.size(); ++i) sink += comp.step(reference.step(path[i])).x;
    sink += comp.step(std::nan("")).x;
    sink += comp.step(1e9).x;
    sink += comp.step(at_rate(3.0, 1e6)).x;  // a rate whose weights cannot be inverted
    EXPECT_EQ(g_allocations.load() - before, 0);
    EXPECT_TRUE(std::isfinite(sink));
  }
}

TEST(RateCompensator, RefusesThePreviewMethod) {
  const Law law;
  pihyst::RateCompensator<double, 12, 3> comp;
  pihyst::CompensatorOptions<double> opt;
  opt.method = pihyst::Method::preview;
  const pihyst::Error e = comp.configure(rate_params(law, pihyst::RateSource::external, 1e-4, 1.0), opt);
  EXPECT_EQ(e.code, pihyst::Errc::unsupported_method);
}

// A rate at which the law's S has an unsupported sign pattern keeps the last invertible
// weights and says so.
TEST(RateCompensator, HoldsWeightsWhereTheLawIsNotInvertible) {
  const Law law;
  pihyst::RateCompensator<double, 12, 3> comp;
  ASSERT_FALSE(comp.configure(rate_params(law, pihyst::RateSource::external, 1e-4, 1.0)));
  const auto ok = comp.step(at_rate(1.0, 2.0));
  EXPECT_EQ(ok.flags & pihyst::step_weights_held, 0u);
  // v = 1000: w_0 = -49.5, every S_k < 0: no positive slope, unsupported
  const auto held = comp.step(at_rate(1.1, 1000.0));
  EXPECT_NE(held.flags & pihyst::step_weights_held, 0u);
  EXPECT_NEAR(comp.weights()[0], law.at(2.0)[0], 1e-15);
  EXPECT_TRUE(std::isfinite(held.x));
}


// The law's range (math.md §5.7): beyond max_rate the compensator holds the weights of
// max_rate and flags the sample; the inputs are those of an unbounded compensator given
// min(v, max_rate) (computed here), bit for bit, on a record that goes beyond and back.
TEST(RateCompensatorRange, BeyondMaxRateHoldsTheWeightsOfMaxRate) {
  const Law law;
  const double v_max = 5.0;
  auto p = rate_params(law, pihyst::RateSource::external, 1e-4, 1.0);
  pihyst::RateCompensator<double, 12, 3> unbounded;
  ASSERT_FALSE(unbounded.configure(p));
  p.rate.max_rate = v_max;
  pihyst::RateCompensator<double, 12, 3> bounded;
  ASSERT_FALSE(bounded.configure(p));
  EXPECT_EQ(bounded.max_rate(), v_max);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> rate(0.0, 40.0), z(0.5, 5.0);
  std::size_t beyond = 0;
  for (int i = 0; i < 2000; ++i) {
    const double v = i % 100 == 0 ? std::numeric_limits<double>::infinity() : rate(rng);
    const double zi = z(rng);
    const auto b = bounded.step(at_rate(zi, v));
    const auto u = unbounded.step(at_rate(zi, std::min(v, v_max)));
    ASSERT_EQ(b.x, u.x) << "sample " << i << " rate " << v;
    ASSERT_TRUE(std::isfinite(b.x) && std::isfinite(b.z_model)) << "sample " << i;
    EXPECT_EQ(b.flags & pihyst::step_rejected, 0u) << "an infinite rate is within a bounded law";
    const bool flagged = (b.flags & pihyst::step_rate_beyond_range) != 0;
    EXPECT_EQ(flagged, v > v_max) << "sample " << i << " rate " << v;
    beyond += flagged;
    if (v > v_max) {
      const std::vector<double> w = law.at(v_max);  // alpha + beta v_max, computed here
      for (std::size_t k = 0; k < 12; ++k) EXPECT_NEAR(bounded.weights()[k], w[k], 1e-12 * (1 + std::fabs(w[k])));
    }
  }
  EXPECT_GT(beyond, 1000u);
  // (a NaN StepInput::rate means "the configured source's"); an unbounded law still rejects
  // an infinite rate
  EXPECT_NE(unbounded.step(at_rate(1.0, std::numeric_limits<double>::infinity())).flags & pihyst::step_rejected, 0u);
}

TEST(RateCompensatorRange, BadMaxRateIsRefused) {
  const Law law;
  for (double bad : {0.0, -1.0, std::nan("")}) {
    auto p = rate_params(law, pihyst::RateSource::external, 1e-4, 1.0);
    p.rate.max_rate = bad;
    pihyst::RateCompensator<double, 12, 3> comp;
    const pihyst::Error e = comp.configure(p);
    EXPECT_EQ(e.code, pihyst::Errc::bad_constant) << bad;
    EXPECT_STREQ(e.field, "rate.max_rate") << bad;
  }
}

// The forward model: beyond max_rate its output is the unbounded model's at max_rate, and it
// counts the samples.
TEST(RateModelRange, SaturatesBeyondMaxRateAndCounts) {
  const Law law;
  auto p = rate_params(law, pihyst::RateSource::external, 1e-4, 0.0);
  pihyst::RateDependentPiModel<double, 12, 3> unbounded, bounded;
  ASSERT_FALSE(unbounded.configure(p));
  p.rate.max_rate = 4.0;
  ASSERT_FALSE(bounded.configure(p));
  std::size_t expected = 0;
  for (int i = 0; i < 500; ++i) {
    const double x = 5.0 + 4.0 * std::sin(0.05 * i), v = 0.1 * i;
    expected += v > 4.0;
    ASSERT_EQ(bounded.step(x, v), unbounded.step(x, std::min(v, 4.0))) << i;
  }
  EXPECT_EQ(bounded.beyond_range_samples(), expected);
  bounded.reset();
  EXPECT_EQ(bounded.beyond_range_samples(), 0u);
}

}  // namespace
