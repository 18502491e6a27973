#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <algorithm>
#include <cstdlib>
#include <limits>
#include <new>
#include <vector>

#include <pihyst/compensator.hpp>
#include <pihyst/text/error_text.hpp>
#include <pihyst/paper.hpp>
#include <pihyst/offline/trajectory_tools.hpp>

#include "test_support.hpp"

#include "allocation_counter.hpp"

using pihyst::test::g_allocations;

namespace {

using pihyst::paper::TrianglePath;

TEST(Compensator, StepIsNoexcept) {
  pihyst::Compensator<double, 12, 3> comp;
  static_assert(noexcept(comp.step(1.0)), "step must be noexcept");
  static_assert(noexcept(comp.reset()), "reset must be noexcept");
}

// The real-time claim: no allocation in step(), for both methods, fixed size.
TEST(Compensator, StepAllocatesNothing) {
  for (pihyst::Method method : {pihyst::Method::singularity_free, pihyst::Method::classical}) {
    pihyst::Compensator<double, 12, 3> comp;
    pihyst::CompensatorOptions<double> opt;
    opt.method = method;
    opt.allow_ill_conditioned = true;
    ASSERT_FALSE(comp.configure(pihyst::paper::sec3d_model(), opt));
    pihyst::PiModel<double, 12, 3> reference;
    ASSERT_FALSE(reference.configure(pihyst::paper::sec3d_model()));
    const TrianglePath path{10.0, 1e-3, 4};
    double sink = 0;
    const long before = g_allocations.load();
    for (std::size_t i = 0; i < path.size(); ++i) {
      const auto r = comp.step(reference.step(path[i]));
      sink += r.x + r.z_model;
    }
    sink += comp.step(std::nan("")).x;  // rejected samples too
    sink += comp.step(1e9).x;           // and clamped ones
    const long after = g_allocations.load();
    EXPECT_EQ(after - before, 0) << pihyst::method_name(method);
    EXPECT_TRUE(std::isfinite(sink));
  }
}

template <class T>
class CompensatorTyped : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(CompensatorTyped, Scalars);

// The Section III-D model with its numbers rounded to T.
template <class T>
struct Sec3d {
  std::array<T, 12> r{}, w{};
  std::array<T, 3> d{}, ws{};
  Sec3d() {
    for (std::size_t k = 0; k < 12; ++k) {
      r[k] = static_cast<T>(pihyst::paper::sec3d_thresholds[k]);
      w[k] = static_cast<T>(pihyst::paper::sec3d_weights[k]);
    }
    for (std::size_t j = 0; j < 3; ++j) {
      d[j] = static_cast<T>(pihyst::paper::sec3d_dz_thresholds[j]);
      ws[j] = static_cast<T>(pihyst::paper::sec3d_dz_weights[j]);
    }
  }
  pihyst::ModelParams<T> params() const {
    pihyst::ModelParams<T> p;
    p.play_thresholds = r;
    p.play_weights = w;
    p.dz_thresholds = d;
    p.dz_weights = ws;
    return p;
  }
};

// The preview method too, on the plant's own triangle output (virgin dip included):
// next-extremum targets precomputed, then counted steps.
TEST(Compensator, PreviewStepAllocatesNothing) {
  pihyst::Compensator<double, 12, 3> comp;
  pihyst::CompensatorOptions<double> opt;
  opt.method = pihyst::Method::preview;
  ASSERT_FALSE(comp.configure(pihyst::paper::sec3d_model(), opt));
  pihyst::PiModel<double, 12, 3> reference, plant;
  ASSERT_FALSE(reference.configure(pihyst::paper::sec3d_model()));
  ASSERT_FALSE(plant.configure(pihyst::paper::sec3d_model()));
  const TrianglePath path{10.0, 1e-3, 4};
  std::vector<double> z, err;
  for (std::size_t i = 0; i < path.size(); ++i) z.push_back(reference.step(path[i]));
  const auto targets = pihyst::offline::next_extremum_targets(z);
  std::vector<pihyst::StepResult<double>> out(z.size());
  const long before = g_allocations.load();
  for (std::size_t i = 0; i < z.size(); ++i) out[i] = comp.step({z[i], targets.value[i], targets.known[i] != 0});
  const long after = g_allocations.load();
  EXPECT_EQ(after - before, 0);
  // turns at 10, 0 and 10 V; the virgin dip is the first branch's own overshoot
  EXPECT_EQ(comp.preview_status().reversals, 3u);
  std::size_t inexact = 0;
  for (std::size_t i = 0; i < z.size(); ++i) inexact += std::fabs(plant.step(out[i].x) - z[i]) > 1e-9;
  EXPECT_LE(inexact, 3u);
}

// Section III-D major loop in float and double; float to 2e-3 um (7 digits of 33).
TYPED_TEST(CompensatorTyped, TracksMajorLoop) {
  using T = TypeParam;
  const Sec3d<T> model;
  const pihyst::ModelParams<T> p = model.params();
  pihyst::Compensator<T, 12, 3> comp;
  pihyst::PiModel<T, 12, 3> reference, plant;
  ASSERT_FALSE(comp.configure(p));
  ASSERT_FALSE(reference.configure(p));
  ASSERT_FALSE(plant.configure(p));
  const T tol = std::is_same_v<T, float> ? T(2e-3) : T(1e-9);
  for (int i = 0; i <= 4000; ++i) {
    const int k = i % 2000;
    const T x = static_cast<T>(k <= 1000 ? 0.01 * k : 0.01 * (2000 - k));
    const T z = reference.step(x);
    const auto res = comp.step(z);
    ASSERT_NEAR(plant.step(res.x), z, tol) << i;
    ASSERT_NEAR(res.z_model, z, tol) << i;
  }
}

TEST(Compensator, FixedAndDynamicAgree) {
  pihyst::Compensator<double, 12, 3> fixed;
  pihyst::Compensator<double> dyn;
  ASSERT_FALSE(fixed.configure(pihyst::paper::sec3d_model()));
  ASSERT_FALSE(dyn.configure(pihyst::paper::sec3d_model()));
  pihyst::PiModel<double> reference;
  ASSERT_FALSE(reference.configure(pihyst::paper::sec3d_model()));
  const TrianglePath path{10.0, 1e-2, 6};
  for (std::size_t i = 0; i < path.size(); ++i) {
    const double z = reference.step(path[i]);
    ASSERT_EQ(fixed.step(z).x, dyn.step(z).x);
  }
}

// N and M are capacities: a 12 x 3 model in a 128 x 8 compensator (the loop's), in an
// exact 12 x 3 one and in the dynamic one gives the same inputs to the last bit (same
// loops over n, same order of additions), for every method and both types, also where the
// target has fused multiply-add (aarch64, x86 with -mfma): a bank filled to its capacity
// runs loops of compile-time length, which must round as the run-time-length ones do.
TYPED_TEST(CompensatorTyped, CapacityAboveTheModelSizeChangesNothing) {
  using T = TypeParam;
  const Sec3d<T> model;
  for (pihyst::Method method : {pihyst::Method::classical, pihyst::Method::singularity_free, pihyst::Method::preview}) {
    pihyst::CompensatorOptions<T> opt;
    opt.method = method;
    opt.allow_ill_conditioned = true;
    pihyst::Compensator<T, 12, 3> exact;
    pihyst::Compensator<T, 128, 8> large;
    pihyst::Compensator<T> dyn;
    ASSERT_FALSE(exact.configure(model.params(), opt));
    ASSERT_FALSE(large.configure(model.params(), opt));
    ASSERT_FALSE(dyn.configure(model.params(), opt));
    EXPECT_EQ(large.plays(), 12u);
    EXPECT_EQ(large.dead_zones(), 3u);
    pihyst::PiModel<T> reference;
    ASSERT_FALSE(reference.configure(model.params()));
    const TrianglePath path{10.0, 1e-2, 6};
    std::vector<double> z;
    for (std::size_t i = 0; i < path.size(); ++i) z.push_back(static_cast<double>(reference.step(static_cast<T>(path[i]))));
    const auto targets = pihyst::offline::next_extremum_targets(z);
    for (std::size_t i = 0; i < z.size(); ++i) {
      const pihyst::StepInput<T> in{static_cast<T>(z[i]), static_cast<T>(targets.value[i]), targets.known[i] != 0};
      const auto a = exact.step(in), b = large.step(in), c = dyn.step(in);
      ASSERT_EQ(a.x, b.x) << pihyst::method_name(method) << " " << i << ": " << a.x - b.x;
      ASSERT_EQ(a.x, c.x) << pihyst::method_name(method) << " " << i << ": " << a.x - c.x;
      ASSERT_EQ(a.z_model, b.z_model) << pihyst::method_name(method) << " " << i << ": " << a.z_model - b.z_model;
      ASSERT_EQ(a.z_model, c.z_model) << pihyst::method_name(method) << " " << i << ": " << a.z_model - c.z_model;
    }
  }
}

// A model larger than the capacity is refused with the capacity and the count.
TEST(Compensator, RefusesAModelAboveItsCapacity) {
  pihyst::Compensator<double, 8, 3> plays_short;
  pihyst::Error e = plays_short.configure(pihyst::paper::sec3d_model());
  EXPECT_EQ(e.code, pihyst::Errc::over_capacity);
  EXPECT_EQ(pihyst::text::to_string(e), "play.weights has 12 elements, more than the capacity 8 this type was compiled for");
  pihyst::Compensator<double, 12, 2> zones_short;
  e = zones_short.configure(pihyst::paper::sec3d_model());
  EXPECT_EQ(e.code, pihyst::Errc::over_capacity);
  EXPECT_EQ(std::string(e.field), "dead_zone.thresholds");
}

// The constant law is the rate law with zero slopes, without the per-sample derivation:
// both give the same inputs (to round-off of re-deriving eq (9) every sample), and the
// constant law refuses a model that has slopes.
TEST(Compensator, ConstantLawEqualsTheRateLawAtZeroSlopes) {
  for (pihyst::Method method : {pihyst::Method::classical, pihyst::Method::singularity_free}) {
    pihyst::CompensatorOptions<double> opt;
    opt.method = method;
    opt.allow_ill_conditioned = true;
    // classical on a well-conditioned variant (w_0 = 0.5): on the ill-conditioned plant
    // eq (9) is no inverse, so re-deriving its states each sample gives other inputs
    std::vector<double> w(pihyst::paper::sec3d_weights.begin(), pihyst::paper::sec3d_weights.end());
    if (method == pihyst::Method::classical) w[0] = 0.5;
    pihyst::ModelParams<double> p = pihyst::paper::sec3d_model();
    p.play_weights = w;
    pihyst::Compensator<double, 32, 8> constant;
    pihyst::RateCompensator<double, 32, 8> rate;
    ASSERT_FALSE(constant.configure(p, opt));
    ASSERT_FALSE(rate.configure(p, opt));
    pihyst::PiModel<double> reference;
    ASSERT_FALSE(reference.configure(p));
    const TrianglePath path{10.0, 1e-2, 6};
    double worst = 0;
    for (std::size_t i = 0; i < path.size(); ++i) {
      const double z = reference.step(path[i]);
      worst = std::max(worst, std::fabs(constant.step(z).x - rate.step(z).x));
    }
    EXPECT_LE(worst, 1e-12) << pihyst::method_name(method);
  }
  const double slopes[12] = {-0.05, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
  pihyst::RateModelParams<double> rp;
  rp.model = pihyst::paper::sec3d_model();
  rp.rate_slopes = slopes;
  pihyst::Compensator<double, 12, 3> constant;
  const pihyst::Error e = constant.configure(rp);
  EXPECT_EQ(e.code, pihyst::Errc::needs_rate_law);
  EXPECT_EQ(e.index, 0u);
}

// The input window of a sample (the loop's slew window) clamps like the range, and the
// model follows the input applied.
TEST(Compensator, StepInputWindowClampsAndTheModelFollows) {
  pihyst::Compensator<double, 32, 8> comp;
  ASSERT_FALSE(comp.configure(pihyst::paper::sec3d_model()));
  pihyst::PiModel<double> plant;
  ASSERT_FALSE(plant.configure(pihyst::paper::sec3d_model()));
  pihyst::StepInput<double> in;
  in.z = 10.0;
  in.lo = 0.0;
  in.hi = 0.5;
  const auto r = comp.step(in);
  EXPECT_EQ(r.x, 0.5);
  EXPECT_NE(r.flags & pihyst::step_clamped_high, 0u);
  EXPECT_GT(r.x_request, 0.5);
  EXPECT_NEAR(r.z_model, plant.step(0.5), 1e-12);
}

// The zero-allocation claim for the loop's instantiations: capacity 32 x 8 and 128 x 8,
// constant and affine laws (through its sign-pattern intervals), every method each law takes.
TEST(Compensator, LoopCapacitiesAllocateNothing) {
  auto run = [](auto& comp, pihyst::Method method) {
    pihyst::CompensatorOptions<double> opt;
    opt.method = method;
    opt.allow_ill_conditioned = true;
    const double slopes[12] = {-0.05, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
    pihyst::RateModelParams<double> rp;
    rp.model = pihyst::paper::sec3d_model();
    if (comp.rate_dependent()) rp.rate_slopes = slopes;
    ASSERT_FALSE(comp.configure(rp, opt));
    pihyst::PiModel<double> reference;
    ASSERT_FALSE(reference.configure(pihyst::paper::sec3d_model()));
    const TrianglePath path{10.0, 1e-2, 4};
    std::vector<double> z;
    for (std::size_t i = 0; i < path.size(); ++i) z.push_back(reference.step(path[i]));
    const auto targets = pihyst::offline::next_extremum_targets(z);
    double sink = 0;
    const long before = g_allocations.load();
    for (std::size_t i = 0; i < z.size(); ++i) sink += comp.step({z[i], targets.value[i], targets.known[i] != 0}).x;
    sink += comp.step(std::nan("")).x + comp.step(1e9).x;
    // the affine law took its intervals' coefficients (the fast path), not derive()
    if (comp.rate_dependent()) {
      EXPECT_LT(comp.rate_fallbacks(), z.size() / 100) << pihyst::method_name(method);
    }
    comp.reset();
    EXPECT_EQ(g_allocations.load() - before, 0) << pihyst::method_name(method);
    EXPECT_TRUE(std::isfinite(sink));
  };
  for (pihyst::Method m : {pihyst::Method::classical, pihyst::Method::singularity_free, pihyst::Method::preview}) {
    pihyst::Compensator<double, 32, 8> a;
    pihyst::Compensator<double, 128, 8> b;
    run(a, m);
    run(b, m);
  }
  for (pihyst::Method m : {pihyst::Method::classical, pihyst::Method::singularity_free}) {
    pihyst::RateCompensator<double, 32, 8> a;
    pihyst::RateCompensator<double, 128, 8> b;
    run(a, m);
    run(b, m);
  }
}

// Never drives outside the input range; after a clamp the inverse follows the input
// actually applied, so tracking resumes exactly once the set-point is reachable again.
TEST(Compensator, ClampsAndResynchronises) {
  pihyst::Compensator<double> comp;
  pihyst::PiModel<double> plant;
  std::mt19937 rng(5);
  const auto om = pihyst::test::random_well_conditioned(rng, 8, 2, false);
  pihyst::CompensatorOptions<double> opt;
  opt.method = pihyst::Method::classical;
  ASSERT_FALSE(comp.configure(om.params(), opt));
  ASSERT_FALSE(plant.configure(om.params()));
  pihyst::PiModel<double> probe;
  ASSERT_FALSE(probe.configure(om.params()));
  const double z_top = probe.step(10.0);
  auto r = comp.step(z_top * 2);
  EXPECT_EQ(r.x, 10.0);
  EXPECT_EQ(r.flags, pihyst::step_clamped_high | pihyst::step_unreachable);
  EXPECT_NEAR(plant.step(r.x), r.z_model, 1e-12);
  r = comp.step(-50.0);
  EXPECT_EQ(r.x, 0.0);
  EXPECT_EQ(r.flags, pihyst::step_clamped_low | pihyst::step_unreachable);
  plant.step(r.x);
  for (double z = 0.0; z < z_top * 0.9; z += z_top / 500) {
    r = comp.step(z);
    EXPECT_EQ(r.flags, pihyst::step_ok);
    EXPECT_NEAR(plant.step(r.x), z, 1e-9);
  }
}

// A voltage-side feedback correction (StepInput::x_offset): the input applied is the
// inverse's answer plus the offset, the model follows it, and once the offset is gone the
// inverse tracks exactly again (it was re-synchronised with the applied input).
TEST(Compensator, InputOffsetIsAppliedAndTheInverseFollows) {
  for (pihyst::Method method : {pihyst::Method::classical, pihyst::Method::singularity_free}) {
    pihyst::Compensator<double> comp;
    pihyst::PiModel<double> plant;
    std::mt19937 rng(7);
    const auto om = pihyst::test::random_well_conditioned(rng, 8, 2, false);
    pihyst::CompensatorOptions<double> opt;
    opt.method = method;
    ASSERT_FALSE(comp.configure(om.params(), opt));
    ASSERT_FALSE(plant.configure(om.params()));
    pihyst::PiModel<double> probe;
    ASSERT_FALSE(probe.configure(om.params()));
    const double z_top = probe.step(10.0);
    double z = 0;
    for (int k = 0; k < 400; ++k) {  // rising, 100 samples with a varying offset in the middle
      z = z_top * 0.8 * k / 400.0;
      pihyst::StepInput<double> in;
      in.z = z;
      in.x_offset = (k >= 150 && k < 250) ? 0.2 * std::sin(0.1 * k) : 0.0;
      const auto r = comp.step(in);
      EXPECT_NEAR(r.x, std::clamp(r.x_request + in.x_offset, 0.0, 10.0), 1e-15) << k;
      EXPECT_NEAR(plant.step(r.x), r.z_model, 1e-9) << k;  // the model follows the applied input
      if (k >= 260) {  // tracks again
        EXPECT_NEAR(r.z_model, z, 1e-9) << method_name(method) << " " << k;
      }
    }
  }
}

TEST(Compensator, NonFiniteSetPointHoldsPreviousInput) {
  pihyst::Compensator<double, 12, 3> comp;
  ASSERT_FALSE(comp.configure(pihyst::paper::sec3d_model()));
  const double x1 = comp.step(5.0).x;
  for (double bad : {std::nan(""), std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()}) {
    const auto r = comp.step(bad);
    EXPECT_EQ(r.flags, pihyst::step_rejected);
    EXPECT_EQ(r.x, x1);
  }
  EXPECT_NEAR(comp.step(5.0).x, x1, 1e-12);  // state untouched by the rejected samples
}

TEST(Compensator, RefusesWhatItCannotInvert) {
  pihyst::Compensator<double> comp;
  pihyst::CompensatorOptions<double> opt;
  opt.method = pihyst::Method::classical;
  pihyst::Error e = comp.configure(pihyst::paper::sec3d_model(), opt);
  EXPECT_EQ(e.code, pihyst::Errc::not_well_conditioned);

  opt = {};
  opt.c = 0.0;
  e = comp.configure(pihyst::paper::sec3d_model(), opt);
  EXPECT_EQ(pihyst::text::to_string(e), std::string("singularity_free.c = 0: ") + pihyst::describe(pihyst::Errc::bad_constant));

  // Two turning points: S = [0.5, 0.7, -0.3, 0.7].
  pihyst::ModelParams<double> p = pihyst::test::two_turning_points_model().params();
  e = comp.configure(p);
  EXPECT_EQ(e.code, pihyst::Errc::unsupported_sign_pattern);
  EXPECT_EQ(e.index, 2u);
  EXPECT_NE(pihyst::text::to_string(e).find("play.weights (S_k)[2] = -0.3"), std::string::npos) << pihyst::text::to_string(e);

  // Table I starts from the virgin state.
  static const std::vector<double> y0{0, 0.1, 0, 0};
  static const std::vector<double> w_ok{-0.5, 1.0, 0.5, 0.5};
  p.play_weights = w_ok;
  p.play_initial = y0;
  e = comp.configure(p);
  EXPECT_EQ(e.code, pihyst::Errc::nonzero_initial_state);
  EXPECT_EQ(e.index, 1u);
}

// Seeded property: random well-conditioned models, random reachable set-points inside
// the range: compensator o model is the identity to 1e-9 with both methods.
TEST(Compensator, RandomModelsTrackRandomPaths) {
  std::mt19937 rng(424242);
  for (int trial = 0; trial < 20; ++trial) {
    const auto om = pihyst::test::random_well_conditioned(rng, 3 + static_cast<std::size_t>(trial), 2, false);
    for (pihyst::Method method : {pihyst::Method::classical, pihyst::Method::singularity_free}) {
      pihyst::CompensatorOptions<double> opt;
      opt.method = method;
      pihyst::Compensator<double> comp;
      pihyst::PiModel<double> reference, plant;
      ASSERT_FALSE(comp.configure(om.params(), opt));
      ASSERT_FALSE(reference.configure(om.params()));
      ASSERT_FALSE(plant.configure(om.params()));
      for (double x : pihyst::test::random_path(rng, 3000, 0.0, 10.0, 0.0)) {
        const double z = reference.step(x);
        const auto res = comp.step(z);
        ASSERT_NEAR(plant.step(res.x), z, 1e-9) << trial;
      }
    }
  }
}

}  // namespace

// The clamp both compensators apply per sample: input range, then the sample's window.
TEST(ClampInput, RangeWindowAndWindowsThatMissTheRange) {
  auto clamp = [](double x, double lo, double hi, std::uint32_t& f) {
    f = 0;
    return pihyst::clamp_input(x, 0.0, 10.0, lo, hi, f);
  };
  std::uint32_t f = 0;
  EXPECT_EQ(clamp(5.0, 4.0, 6.0, f), 5.0);
  EXPECT_EQ(f, 0u);
  EXPECT_EQ(clamp(7.0, 4.0, 6.0, f), 6.0);  // the window
  EXPECT_EQ(f, pihyst::step_clamped_high);
  EXPECT_EQ(clamp(3.0, 4.0, 6.0, f), 4.0);
  EXPECT_EQ(f, pihyst::step_clamped_low);
  EXPECT_EQ(clamp(12.0, 9.0, 11.0, f), 10.0);  // the range inside the window
  EXPECT_EQ(f, pihyst::step_clamped_high);
  EXPECT_EQ(clamp(5.0, 11.0, 12.0, f), 10.0);  // a window above the range: its top
  EXPECT_EQ(clamp(5.0, -3.0, -1.0, f), 0.0);   // below: its bottom
  EXPECT_EQ(clamp(5.0, 7.0, 6.0, f), 7.0);     // an inverted window: its lower bound
  EXPECT_EQ(clamp(std::nan(""), 4.0, 6.0, f), 4.0);
  EXPECT_EQ(f, pihyst::step_clamped_low);
  EXPECT_EQ(clamp(5.0, std::nan(""), std::nan(""), f), 5.0);  // NaN bounds: no bound
  EXPECT_EQ(clamp(11.0, std::nan(""), std::nan(""), f), 10.0);
}
