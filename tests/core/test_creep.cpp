// Creep operators (creep.hpp), the compound model z = S[H[x] + K[x]] and the
// compensator's creep stage (math.md §8).
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <limits>
#include <vector>

#include <pihyst/compensator.hpp>
#include <pihyst/creep.hpp>
#include <pihyst/text/error_text.hpp>
#include <pihyst/paper.hpp>
#include <pihyst/rate_model.hpp>

#include "allocation_counter.hpp"

using pihyst::test::g_allocations;

namespace {

template <class T>
class CreepTyped : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(CreepTyped, Scalars);

template <class T>
T rel_tol() {
  return std::is_same_v<T, float> ? T(2e-5) : T(1e-12);  // a few hundred roundings of eps
}

// Closed form of dc/dt = (x - c)/tau for x held at X from c = 0: c(kT) = X (1 - e^(-kT/tau)).
// The discrete form is exact for r = 0 (math.md §8.1), so it reproduces the ODE at every
// sample to round-off.
TYPED_TEST(CreepTyped, StepResponseIsTheExponentialClosedForm) {
  using T = TypeParam;
  const std::array<T, 1> r{T(0)};
  const std::array<T, 3> tau{T(1e-3), T(0.05), T(2)};
  const std::array<T, 3> u{T(1), T(1), T(1)};
  pihyst::CreepParams<T> p{r, tau, u, T(1e-4)};
  pihyst::CreepBank<T, 8> bank;
  ASSERT_FALSE(bank.configure(p));
  bank.relax(T(0));
  const T X = T(7.5);
  for (int k = 1; k <= 20000; ++k) {
    bank.advance(X);
    if (k % 997 != 0) continue;
    for (std::size_t i = 0; i < 3; ++i) {
      const double exact = 7.5 * (1.0 - std::exp(-k * 1e-4 / static_cast<double>(tau[i])));
      EXPECT_NEAR(bank.state()[i], exact, 7.5 * rel_tol<T>() * k / 100 + 7.5 * rel_tol<T>()) << k << " " << i;
    }
  }
}

// With a dead band r the state stops r short of the input: from rest at 0 after a step
// to X > r, c follows (X - r)(1 - e^(-kT/tau)) (the dead band never closes on the way).
TYPED_TEST(CreepTyped, DeadBandStopsThresholdShortOfTheInput) {
  using T = TypeParam;
  const std::array<T, 2> r{T(0), T(0.5)};
  const std::array<T, 1> tau{T(0.01)};
  const std::array<T, 2> u{T(2), T(-1)};
  pihyst::CreepBank<T, 4> bank;
  ASSERT_FALSE(bank.configure({r, tau, u, T(1e-3)}));
  bank.relax(T(0));
  for (int k = 1; k <= 100; ++k) {
    const T K_before = bank.step(T(3));
    const double q = 1.0 - std::exp(-k * 1e-3 / 0.01);
    const double q0 = 1.0 - std::exp(-(k - 1) * 1e-3 / 0.01);
    EXPECT_NEAR(bank.state()[0], 3.0 * q, 3 * rel_tol<T>() * 10);
    EXPECT_NEAR(bank.state()[1], 2.5 * q, 3 * rel_tol<T>() * 10);
    // K_k = 2 c_0 - c_1 from the states before the sample
    EXPECT_NEAR(K_before, 2 * 3.0 * q0 - 2.5 * q0, 3 * rel_tol<T>() * 10);
  }
  // a reversal inside the band does not move the state
  const T c1 = bank.state()[1];
  bank.advance(c1 + T(0.4));
  EXPECT_EQ(bank.state()[1], c1);
}

// Averaged weights (one per threshold) are the per-tau weights u_j / n_tau.
TEST(Creep, AveragedWeightsShareTheWeightOverTheTimeConstants) {
  const std::array<double, 2> r{0, 1};
  const std::array<double, 4> tau{1e-3, 1e-2, 1e-1, 1};
  const std::array<double, 2> u{0.8, -0.4};
  pihyst::CreepParams<double> p{r, tau, u, 1e-4};
  EXPECT_TRUE(p.averaged());
  pihyst::CreepBank<double> bank;
  ASSERT_FALSE(bank.configure(p));
  ASSERT_EQ(bank.size(), 8u);
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_DOUBLE_EQ(bank.weights()[i], 0.2);
    EXPECT_DOUBLE_EQ(bank.weights()[4 + i], -0.1);
  }
}

TEST(Creep, ValidationNamesTheFieldAndTheValue) {
  const std::array<double, 2> r{0, 1};
  const std::array<double, 2> tau{1e-3, 1};
  const std::array<double, 4> u{1, 1, 1, 1};
  const std::array<double, 3> u3{1, 1, 1};
  const double nan = std::numeric_limits<double>::quiet_NaN();
  {
    const std::array<double, 2> bad{1e-3, 0};
    const auto e = pihyst::validate_creep<double>({r, bad, u, 1e-4});
    EXPECT_EQ(e.code, pihyst::Errc::bad_time_constant);
    EXPECT_EQ(pihyst::text::to_string(e).rfind("creep.time_constants[1] = 0", 0), 0u) << pihyst::text::to_string(e);
  }
  {
    const std::array<double, 2> bad{1e-3, std::numeric_limits<double>::infinity()};
    EXPECT_EQ(pihyst::validate_creep<double>({r, bad, u, 1e-4}).code, pihyst::Errc::bad_time_constant);
  }
  {
    const std::array<double, 4> bad{1, nan, 1, 1};
    const auto e = pihyst::validate_creep<double>({r, tau, bad, 1e-4});
    EXPECT_EQ(e.code, pihyst::Errc::not_finite);
    EXPECT_STREQ(e.field, "creep.weights");
    EXPECT_EQ(e.index, 1u);
  }
  EXPECT_EQ(pihyst::validate_creep<double>({r, tau, u3, 1e-4}).code, pihyst::Errc::size_mismatch);
  EXPECT_EQ(pihyst::validate_creep<double>({r, tau, u, nan}).code, pihyst::Errc::bad_sample_period);
  EXPECT_EQ(pihyst::validate_creep<double>({r, tau, u, 0.0}).code, pihyst::Errc::bad_sample_period);
  {
    const std::array<double, 2> neg{-0.1, 1};
    EXPECT_EQ(pihyst::validate_creep<double>({neg, tau, u, 1e-4}).code, pihyst::Errc::negative_threshold);
    const std::array<double, 2> flat{1, 1};
    EXPECT_EQ(pihyst::validate_creep<double>({flat, tau, u, 1e-4}).code, pihyst::Errc::thresholds_not_increasing);
  }
  pihyst::CreepBank<double, 2> small;
  EXPECT_EQ(small.configure({r, tau, u, 1e-4}).code, pihyst::Errc::over_capacity);
  EXPECT_FALSE(pihyst::validate_creep<double>({}));  // no creep
}

// The creep used by the model and the compensator below: two thresholds, three taus.
struct CreepFixture {
  std::array<double, 2> r{0.0, 0.5};
  std::array<double, 3> tau{2e-3, 0.03, 0.5};
  std::array<double, 6> u{0.4, 0.3, 0.5, 0.2, 0.1, 0.3};
  pihyst::CreepParams<double> params(double period) const { return {r, tau, u, period}; }
};

// z = S[H[x] + K[x]] (math.md §8.3): the model against H and K computed apart, K from
// the closed form of a step from rest (r = 0 operators) and its dead-band shift (r = 0.5).
TEST(Creep, CompoundModelAddsTheCreepBeforeTheDeadZone) {
  CreepFixture cf;
  pihyst::RateModelParams<double> p;
  p.model = pihyst::paper::sec3d_model();
  p.rate.source = pihyst::RateSource::external;
  p.creep = cf.params(1e-4);
  pihyst::RateDependentPiModel<double, 12, 3> g;
  ASSERT_FALSE(g.configure(p));
  pihyst::PiModel<double, 12, 3> h;
  ASSERT_FALSE(h.configure(pihyst::paper::sec3d_model()));
  const double X = 6.0;
  for (int k = 0; k < 3000; ++k) {
    const double z = g.step(X, 0.0);
    (void)h.step(X);
    // creep at rest at the first input X as reached from 0: c = X - r, no creep moves
    double kx = 0;
    for (std::size_t i = 0; i < 3; ++i) kx += cf.u[i] * X + cf.u[3 + i] * (X - 0.5);
    EXPECT_NEAR(z, h.dead_zone().apply(h.pi_output() + kx), 1e-12) << k;
  }
  // from rest at 0: a step to X
  g.reset();
  g.relax_creep(0.0);
  h.reset();
  for (int k = 0; k < 3000; ++k) {
    const double z = g.step(X, 0.0);
    (void)h.step(X);
    double kx = 0;
    for (std::size_t i = 0; i < 3; ++i) {
      const double q = 1.0 - std::exp(-k * 1e-4 / cf.tau[i]);  // states before sample k
      kx += cf.u[i] * X * q + cf.u[3 + i] * (X - 0.5) * q;
    }
    EXPECT_NEAR(z, h.dead_zone().apply(h.pi_output() + kx), 1e-11) << k;
  }
}

// The inverse stage (math.md §8.4): compensator then compound plant is the identity, on
// the Section III-D plant plus creep, for the classical (well-conditioned part of the
// path: the plant's own weights are ill-conditioned, so a well-conditioned model) and the
// singularity-free method on the paper's Fig. 11 path, where Table I is exact.
TEST(Creep, CompensatorInvertsTheCompoundModel) {
  CreepFixture cf;
  pihyst::RateModelParams<double> p;
  p.model = pihyst::paper::sec3d_model();
  p.rate.source = pihyst::RateSource::external;
  p.creep = cf.params(1e-4);
  pihyst::RateDependentPiModel<double, 12, 3> plant, reference;
  ASSERT_FALSE(plant.configure(p));
  ASSERT_FALSE(reference.configure(p));
  pihyst::Compensator<double, 12, 3> comp;
  ASSERT_FALSE(comp.configure(p, {}));  // singularity-free
  const pihyst::paper::TrianglePath path{10.0, 1e-3, 6};
  plant.relax_creep(0.0);
  reference.relax_creep(0.0);
  double worst = 0, worst_without = 0;
  pihyst::Compensator<double, 12, 3> no_creep;
  ASSERT_FALSE(no_creep.configure(pihyst::paper::sec3d_model(), {}));
  pihyst::RateDependentPiModel<double, 12, 3> plant2;
  ASSERT_FALSE(plant2.configure(p));
  plant2.relax_creep(0.0);
  for (std::size_t i = 0; i < path.size(); ++i) {
    const double z_d = reference.step(path[i], 0.0);
    const auto out = comp.step(z_d);
    const double z = plant.step(out.x, 0.0);
    EXPECT_NEAR(out.z_model, z, 1e-9);
    worst = std::fmax(worst, std::fabs(z - z_d));
    worst_without = std::fmax(worst_without, std::fabs(plant2.step(no_creep.step(z_d).x, 0.0) - z_d));
  }
  EXPECT_LT(worst, 1e-9);          // exact to round-off (the path stays on the major loop)
  EXPECT_GT(worst_without, 0.1);   // the creep is not negligible on this path
}

// Classical on a well-conditioned model with creep, a random path: exact, and the creep
// states follow the input applied after a clamp.
TEST(Creep, ClassicalCompensatorWithCreepIsExactAndFollowsClamps) {
  CreepFixture cf;
  const std::array<double, 4> r{0, 0.5, 1.5, 3};
  const std::array<double, 4> w{1.0, 0.4, -0.2, 0.3};
  const std::array<double, 1> d{0};
  const std::array<double, 1> ws{1};
  pihyst::RateModelParams<double> p;
  p.model = {r, w, {}, d, ws, 0.0, 10.0};
  p.rate.source = pihyst::RateSource::external;
  p.creep = cf.params(1e-3);
  pihyst::RateDependentPiModel<double, 16, 1> plant;
  ASSERT_FALSE(plant.configure(p));
  plant.relax_creep(0.0);
  pihyst::CompensatorOptions<double> opt;
  opt.method = pihyst::Method::classical;
  pihyst::Compensator<double, 16, 1> comp;
  ASSERT_FALSE(comp.configure(p, opt));
  double worst = 0;
  for (int k = 0; k < 5000; ++k) {
    const double z_d = 6 + 5 * std::sin(k * 0.003) * std::cos(k * 0.0011);
    const auto out = comp.step(z_d);
    const double z = plant.step(out.x, 0.0);
    EXPECT_NEAR(out.z_model, z, 1e-9) << k;
    if (!(out.flags & (pihyst::step_clamped_low | pihyst::step_clamped_high))) worst = std::fmax(worst, std::fabs(z - z_d));
  }
  EXPECT_LT(worst, 1e-9);
}

TEST(Creep, StepAllocatesNothing) {
  CreepFixture cf;
  for (pihyst::Method method : {pihyst::Method::singularity_free, pihyst::Method::preview}) {
    pihyst::RateModelParams<double> p;
    p.model = pihyst::paper::sec3d_model();
    p.creep = cf.params(1e-4);
    pihyst::Compensator<double, 12, 3> comp;
    pihyst::CompensatorOptions<double> opt;
    opt.method = method;
    ASSERT_FALSE(comp.configure(p, opt));
    ASSERT_EQ(comp.creep().size(), 6u);
    double sink = 0;
    const long before = g_allocations.load();
    for (int k = 0; k < 4000; ++k) {
      pihyst::StepInput<double> in;
      in.z = 5 + 4 * std::sin(k * 0.002);
      in.target = std::cos(k * 0.002) > 0 ? 9.0 : 1.0;  // the next extremum: the preview's creep forecast runs
      in.target_known = true;
      sink += comp.step(in).x;
    }
    sink += comp.step(std::nan("")).x;
    sink += comp.step(1e9).x;
    const long after = g_allocations.load();
    EXPECT_EQ(after - before, 0) << pihyst::method_name(method);
    EXPECT_TRUE(std::isfinite(sink));
    if (method == pihyst::Method::preview) {
      EXPECT_GE(comp.preview_status().reversals, 2u);
    }
  }
  static_assert(noexcept(std::declval<pihyst::CreepBank<float, 8>&>().step(1.0f)), "creep step must be noexcept");
}

}  // namespace

// step_unreachable with creep (math.md §8.4): this sample reaches z = S[y + K_k] for y on
// H's major loop. H = x on [0, 10] (y in [0, 10]), S(y) = y + 0.5 max(y - 5, 0), one creep
// operator r = 0 with weight 0.1 at rest at x = 5: K = 0.5, so z in [S(0.5), S(10.5)] =
// [0.5, 13.25] (by hand), where the range without creep is [S(0), S(10)] = [0, 12.5].
TEST(Creep, UnreachableFlagFollowsTheCreepOutput) {
  const std::array<double, 2> r{0.0, 5.0}, w{1.0, 0.0};  // H = x (the second play spans the loop, weight 0)
  const std::array<double, 2> d{0.0, 5.0}, ws{1.0, 0.5};
  const std::array<double, 1> cr{0.0}, tau{0.01}, u{0.1};
  pihyst::RateModelParams<double> p;
  p.model = {r, w, {}, d, ws, 0.0, 10.0};
  p.creep = {cr, tau, u, 1e-3};
  for (pihyst::Method method : {pihyst::Method::classical, pihyst::Method::singularity_free, pihyst::Method::preview}) {
    pihyst::CompensatorOptions<double> opt;
    opt.method = method;
    pihyst::Compensator<double, 12, 3> comp;
    const pihyst::Error e = comp.configure(p, opt);
    ASSERT_FALSE(e) << pihyst::text::to_string(e) << " " << pihyst::method_name(method);
    EXPECT_NEAR(comp.reachable_z().lo, 0.0, 1e-12);
    EXPECT_NEAR(comp.reachable_z().hi, 12.5, 1e-12);
    struct Case {
      double z;
      bool unreachable;
    };
    for (const Case c : {Case{13.2, false}, Case{13.3, true}, Case{0.55, false}, Case{0.45, true}, Case{12.6, false}}) {
      comp.relax_creep(5.0);  // K_k = 0.1 * 5 before the step
      pihyst::StepInput<double> in;
      in.z = c.z;
      in.target = c.z;
      const auto out = comp.step(in);
      EXPECT_EQ((out.flags & pihyst::step_unreachable) != 0, c.unreachable) << c.z << " " << pihyst::method_name(method);
      EXPECT_NEAR(comp.reachable_z_now().lo, 0.5, 1e-12);
      EXPECT_NEAR(comp.reachable_z_now().hi, 13.25, 1e-12);
    }
  }
  // without creep the range is the major loop's, every sample
  pihyst::Compensator<double, 12, 3> plain;
  ASSERT_FALSE(plain.configure(p.model));
  EXPECT_NE(plain.step(12.6).flags & pihyst::step_unreachable, 0u);
  EXPECT_NEAR(plain.reachable_z_now().hi, 12.5, 1e-12);
}
