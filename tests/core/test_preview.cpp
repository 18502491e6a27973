// The preview inverse (math.md section 4): exact tracking of non-periodic motion.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include <pihyst/compensator.hpp>
#include <pihyst/text/error_text.hpp>
#include <pihyst/paper.hpp>
#include <pihyst/preview_delay_line.hpp>
#include <pihyst/rate_model.hpp>
#include <pihyst/offline/trajectory_tools.hpp>

#include "test_support.hpp"

namespace {

struct Outcome {
  std::vector<double> error;
  std::vector<std::size_t> inexact;  // sample indices with |error| > 1e-9
  std::size_t over_step = 0;         // inexact samples whose error exceeds the local step of z
  std::size_t clamped = 0;
  std::size_t unreachable = 0;  // set-points beyond the model's reachable outputs
  double x_min = 1e300, x_max = -1e300;
  pihyst::PreviewStatus status;
};

// Feeds z (with its offline next-extremum targets, or through a delay line of K samples)
// to the preview compensator and drives a copy of the model with the result.
template <std::size_t K = 0>
Outcome run_preview(const pihyst::ModelParams<double>& p, const std::vector<double>& z) {
  const auto targets = pihyst::offline::next_extremum_targets(z);
  pihyst::CompensatorOptions<double> opt;
  opt.method = pihyst::Method::preview;
  pihyst::Compensator<double> comp;
  pihyst::PiModel<double> plant;
  EXPECT_FALSE(comp.configure(p, opt));
  EXPECT_FALSE(plant.configure(p));
  Outcome o;
  auto account = [&](std::size_t i, const pihyst::StepResult<double>& r) {
    const double e = plant.step(r.x) - z[i];
    o.error.push_back(e);
    o.x_min = std::fmin(o.x_min, r.x);
    o.x_max = std::fmax(o.x_max, r.x);
    if (r.flags & (pihyst::step_clamped_low | pihyst::step_clamped_high)) ++o.clamped;
    if (r.flags & pihyst::step_unreachable) ++o.unreachable;
    if (std::fabs(e) > 1e-9) {
      o.inexact.push_back(i);
      const double step = std::fmax(i > 0 ? std::fabs(z[i] - z[i - 1]) : 0.0,
                                    i + 1 < z.size() ? std::fabs(z[i + 1] - z[i]) : 0.0);
      if (std::fabs(e) > step) ++o.over_step;
    }
  };
  if constexpr (K == 0) {
    for (std::size_t i = 0; i < z.size(); ++i) account(i, comp.step({z[i], targets.value[i], targets.known[i] != 0}));
  } else {
    pihyst::PreviewDelayLine<double, K> line;
    pihyst::PreviewSample<double> s;
    std::size_t out = 0;
    for (std::size_t i = 0; i < z.size() + K; ++i) {
      // after the end, hold the last value (a plateau) to drain the line
      if (line.push(z[std::min(i, z.size() - 1)], s)) {
        if (out < z.size()) account(out++, comp.step({s.z, s.target, s.target_known}));
      }
    }
  }
  o.status = comp.preview_status();
  EXPECT_EQ(o.status.inexact_samples, o.inexact.size());  // the compensator's own count agrees
  return o;
}

// Appends a last ramp to `to`, so the final extremum is a real reversal (on these
// models the top of the range is reachable only through an overshoot).
std::vector<double> ending_at(std::vector<double> z, double to) {
  const double from = z.back();
  for (int k = 1; k <= 400; ++k) z.push_back(from + (to - from) * k / 400.0);
  return z;
}

void expect_exact_but_reversals(const Outcome& o, const char* what) {
  EXPECT_LE(o.inexact.size(), o.status.reversals) << what;
  EXPECT_EQ(o.over_step, 0u) << what;
  EXPECT_EQ(o.clamped, 0u) << what;
  EXPECT_EQ(o.status.infeasible_segments, 0u) << what;
  EXPECT_EQ(o.status.late_reversals, 0u) << what;
}

TEST(NextExtremumTargets, TurningPointsAndPlateaus) {
  const std::vector<double> z{0, 1, 2, 2, 1, 0, 0, 3, 3, 4};
  const auto t = pihyst::offline::next_extremum_targets(z);
  const std::vector<double> ref{2, 2, 2, 2, 0, 0, 0, 4, 4, 4};
  const std::vector<unsigned char> known{1, 1, 1, 1, 1, 1, 1, 0, 0, 0};  // 3,3 is a pause, not a turn
  EXPECT_EQ(t.value, ref);
  EXPECT_EQ(t.known, known);
}

// Section III-D plant (S_0 < 0): ramps between 12 random extrema, 400 samples each.
TEST(Preview, Sec3dRandomRampsExactExceptOneSamplePerReversal) {
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    const auto z = pihyst::offline::random_ramps(seed, 12, 1.5, 14.0, 0.0, 400, 1.0);
    const Outcome o = run_preview(pihyst::paper::sec3d_model(), z);
    expect_exact_but_reversals(o, "sec3d");
    EXPECT_EQ(o.status.reversals, 11u) << seed;  // the 12th extremum ends the run: no reversal
    // the desired starts rising from the virgin state without the model's dip: reported
    EXPECT_EQ(o.status.unfollowed_overshoots, 1u) << seed;
    EXPECT_GE(o.x_min, 0.0);
    EXPECT_LE(o.x_max, 10.0);
  }
}

// Minor loops nested in large ones, every swing larger than its overshoot (0.078 um).
TEST(Preview, Sec3dNestedMinorLoops) {
  const std::vector<double> extrema{14, 3, 11, 5, 9, 6, 8, 6.5, 13.5, 2, 12};
  std::vector<double> z{0.0};
  for (double e : extrema) {
    const double from = z.back();
    for (int k = 1; k <= 300; ++k) z.push_back(from + (e - from) * k / 300.0);
  }
  const Outcome o = run_preview(pihyst::paper::sec3d_model(), z);
  expect_exact_but_reversals(o, "nested");
  EXPECT_EQ(o.status.reversals, extrema.size() - 1);
}

// Section II weights: two negative slopes (S = [-0.2, -0.1, ...]), no dead zone.
TEST(Preview, Sec2WeightsRandomRamps) {
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    // reachable after the first large swing: about 2.9 to 4.7 (Fig. 4); U = 0.6
    const auto z = ending_at(pihyst::offline::random_ramps(seed, 10, 3.05, 4.4, 0.0, 400, 0.65), 3.7);
    const Outcome o = run_preview(pihyst::paper::sec2_model(), z);
    expect_exact_but_reversals(o, "sec2");
  }
}

// An exact zero slope: the flat input travel (c per volt in y1) is crossed in one step.
TEST(Preview, ExactZeroSlopeRandomRamps) {
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    // reachable about 3.2 to 6.2; U = 0.4 and 2 V of flat input travel per reversal
    const auto z = ending_at(pihyst::offline::random_ramps(seed, 10, 3.4, 5.6, 0.0, 400, 0.8), 4.5);
    const Outcome o = run_preview(pihyst::test::zero_slope_model().params(), z);
    expect_exact_but_reversals(o, "zero slope");
  }
}

// Streamed set-points through a 64-sample delay line give the same exactness. The
// look-ahead must cover the overshoot: U = 0.078 um in z is up to 26 samples of the
// slowest ramp here (1 um over 400 samples).
TEST(Preview, DelayLineStreamed) {
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    const auto z = pihyst::offline::random_ramps(seed, 12, 1.5, 14.0, 0.0, 400, 1.0);
    const Outcome o = run_preview<64>(pihyst::paper::sec3d_model(), z);
    expect_exact_but_reversals(o, "delay line");
  }
  static_assert(pihyst::PreviewDelayLine<double, 64>::latency_samples == 64, "latency is K");
}

// A delay line too short to see the reversal threshold in time: late reversals are
// counted, the input stays in range, and tracking is exact again on the next ramp.
TEST(Preview, TooShortDelayLineCountsLateReversals) {
  const auto z = pihyst::offline::random_ramps(3, 8, 1.5, 14.0, 0.0, 400, 1.0);
  const Outcome o = run_preview<2>(pihyst::paper::sec3d_model(), z);
  EXPECT_GT(o.status.late_reversals, 0u);
  EXPECT_GE(o.x_min, 0.0);
  EXPECT_LE(o.x_max, 10.0);
  // a late reversal overshoots, but the mapping re-anchors: away from the extrema
  // (every 400 samples) every sample is exact, to the end of the run (no drift)
  for (std::size_t i : o.inexact) EXPECT_LE(std::min(i % 400, 400 - i % 400), 60u) << i;
}

// Infeasible segment: after a long fall to 2 um, the swing up to 2.03 um (0.062 in y)
// is smaller than the 0.16 overshoot of reversing there. It is counted, and tracking
// is exact again within the next feasible segment, to the end of the run.
TEST(Preview, InfeasibleSwingIsCountedAndTrackingRecovers) {
  const std::vector<double> extrema{8, 2, 2.03, 1.5, 10, 3};
  std::vector<double> z{0.0};
  std::vector<std::size_t> ramp_start;
  for (double e : extrema) {
    ramp_start.push_back(z.size());
    const double from = z.back();
    for (int k = 1; k <= 200; ++k) z.push_back(from + (e - from) * k / 200.0);
  }
  const Outcome o = run_preview(pihyst::paper::sec3d_model(), z);
  EXPECT_EQ(o.status.infeasible_segments, 1u);
  EXPECT_GE(o.status.unfollowed_overshoots, 2u);  // the virgin dip and the infeasible turn
  EXPECT_GE(o.x_min, 0.0);
  EXPECT_LE(o.x_max, 10.0);
  // from the middle of the ramp down to 1.5 on, only the reversal samples (at 1.5 and
  // at 10) may be inexact
  std::size_t late_inexact = 0;
  for (std::size_t i : o.inexact)
    if (i > ramp_start[3] + 100) ++late_inexact;
  EXPECT_LE(late_inexact, 2u);
}

// Targets outside the reachable range are flagged (the input stays in range: at 10 V
// the preview reverses into the top overshoot, the most the model can reach) and
// tracking is exact again once the trajectory comes back.
TEST(Preview, UnreachableTargetIsClampedThenRecovers) {
  const std::vector<double> extrema{20, 5, 12, 3};  // 20 um is beyond the 15.3 um stroke
  std::vector<double> z{0.0};
  std::vector<std::size_t> ramp_start;
  for (double e : extrema) {
    ramp_start.push_back(z.size());
    const double from = z.back();
    for (int k = 1; k <= 400; ++k) z.push_back(from + (e - from) * k / 400.0);
  }
  const Outcome o = run_preview(pihyst::paper::sec3d_model(), z);
  std::size_t beyond = 0;  // samples above the top of the overshoot, 15.3 + U um
  for (double v : z) beyond += v > 15.37;
  EXPECT_GE(o.unreachable, beyond);
  EXPECT_GT(o.unreachable, 0u);
  EXPECT_GE(o.x_min, 0.0);
  EXPECT_LE(o.x_max, 10.0);
  for (std::size_t i = ramp_start[1] + 200; i < z.size(); ++i)
    if (std::fabs(o.error[i]) > 1e-9) {
      EXPECT_LE(std::fabs(o.error[i]), std::fabs(z[i] - z[i - 1])) << i;
    }
}

// Against the classical inverse on the same trajectory: preview is orders of magnitude
// better (math.md: classical rms 0.50 on the PI part).
TEST(Preview, BeatsClassicalByOrdersOfMagnitude) {
  const auto z = pihyst::offline::random_ramps(7, 12, 1.5, 14.0, 0.0, 400, 1.0);
  const Outcome o = run_preview(pihyst::paper::sec3d_model(), z);
  pihyst::CompensatorOptions<double> opt;
  opt.method = pihyst::Method::classical;
  opt.allow_ill_conditioned = true;
  pihyst::Compensator<double> classical;
  pihyst::PiModel<double> plant;
  ASSERT_FALSE(classical.configure(pihyst::paper::sec3d_model(), opt));
  ASSERT_FALSE(plant.configure(pihyst::paper::sec3d_model()));
  std::vector<double> e;
  for (double v : z) e.push_back(plant.step(classical.step(v).x) - v);
  EXPECT_GT(pihyst::test::rms(e), 100 * pihyst::test::rms(o.error));
}

// A sinusoid whose extrema fall between samples, with the analytic extremum values as
// preview (as a trajectory generator gives them): still one inexact sample per reversal,
// and the overshoot crossed between samples ends on the extremum, so it is not reported.
TEST(Preview, ExtremaBetweenSamplesWithAnalyticTargets) {
  pihyst::CompensatorOptions<double> opt;
  opt.method = pihyst::Method::preview;
  pihyst::Compensator<double> comp;
  pihyst::PiModel<double> plant;
  ASSERT_FALSE(comp.configure(pihyst::paper::sec3d_model(), opt));
  ASSERT_FALSE(plant.configure(pihyst::paper::sec3d_model()));
  const double w = 2 * M_PI / 401.7, phase = -M_PI / 2;  // starts at the minimum 3 um
  std::size_t inexact = 0, over_step = 0;
  double prev = 3.0;
  for (int i = 0; i < 4000; ++i) {
    const double z = 8 + 5 * std::sin(w * i + phase);
    // the next extremum ahead: +5 while the phase is rising through (-pi/2, pi/2) mod 2 pi
    const double ph = std::fmod(w * i + phase + 2.5 * M_PI, 2 * M_PI);  // 0 at a minimum
    const double target = ph < M_PI ? 13.0 : 3.0;
    const double e = plant.step(comp.step({z, target, true}).x) - z;
    if (std::fabs(e) > 1e-9) {
      ++inexact;
      if (std::fabs(e) > std::fabs(z - prev) + 1e-12) ++over_step;
    }
    prev = z;
  }
  const auto st = comp.preview_status();
  EXPECT_GE(st.reversals, 18u);
  EXPECT_LE(inexact, st.reversals + 1);  // + the start at the minimum
  EXPECT_EQ(over_step, 0u);
  EXPECT_LE(st.unfollowed_overshoots, 1u);  // the virgin start only
}

TEST(Preview, RefusesUnsupportedSignPattern) {
  const pihyst::ModelParams<double> p = pihyst::test::two_turning_points_model().params();
  pihyst::CompensatorOptions<double> opt;
  opt.method = pihyst::Method::preview;
  pihyst::Compensator<double> comp;
  EXPECT_EQ(comp.configure(p, opt).code, pihyst::Errc::unsupported_sign_pattern);
}

// Preview is not tied to the virgin state: reachable initial states are fine.
TEST(Preview, StartsFromAReachableInitialState) {
  std::vector<double> y0(12);
  for (std::size_t k = 0; k < 12; ++k) y0[k] = 3.0 - pihyst::paper::sec3d_thresholds[k];  // pushed up to x = 3
  for (auto& v : y0) v = std::max(v, 0.0);
  auto p = pihyst::paper::sec3d_model();
  p.play_initial = y0;
  pihyst::PiModel<double> probe;
  ASSERT_FALSE(probe.configure(p));
  const double z0 = probe.output();
  std::vector<double> z{z0};
  for (double e : {12.0, 4.0, 9.0}) {
    const double from = z.back();
    for (int k = 1; k <= 300; ++k) z.push_back(from + (e - from) * k / 300.0);
  }
  const Outcome o = run_preview(p, z);
  expect_exact_but_reversals(o, "initial state");
}

}  // namespace

namespace {

// The Section III-D model (dead zone included) with creep on every play threshold, per
// tau, 10 ms ... 10 s, u_ji = share x w_j (1 % per decade for share 0.01), at 1 kHz.
struct CreepModel {
  std::vector<double> tau{1e-2, 1e-1, 1, 10}, u;
  pihyst::RateModelParams<double> params;
  explicit CreepModel(double share) {
    params.model = pihyst::paper::sec3d_model();
    for (double w : pihyst::paper::sec3d_weights)
      for (std::size_t i = 0; i < tau.size(); ++i) u.push_back(share * w);
    params.rate.source = pihyst::RateSource::external;
    params.rate.sample_period = 1e-3;
    params.creep = {params.model.play_thresholds, {tau.data(), tau.size()}, {u.data(), u.size()}, 1e-3};
  }
};

}  // namespace

// The sinusoid above with creep (math.md §8.4): its extrema fall between samples, so the
// creep output at the extremum is forecast between two samples (interpolated). From the
// first reversal on, one inexact sample per reversal, each below the step of the
// set-point. (Before it, the start: a step from rest at 0 V to 2.3 V, after which the
// creep raises the output faster than the sinusoid leaves its minimum; lowering H would
// need the falling branch's overshoot first, so the input holds and those few samples
// miss.) Most overshoots end on the extremum minus the creep there; where the reversal
// falls between two samples (reversing a sample later changes the creep at the
// extremum), it ends past it by about one sample's creep drift, reported as unfollowed.
// The plant is the forward model with its own creep states.
TEST(Preview, ExtremaBetweenSamplesWithCreep) {
  for (double share : {0.01, 0.03}) {
    const CreepModel m(share);
    pihyst::CompensatorOptions<double> opt;
    opt.method = pihyst::Method::preview;
    pihyst::Compensator<double> comp;
    pihyst::RateDependentPiModel<double> plant;
    ASSERT_FALSE(comp.configure(m.params, opt));
    ASSERT_FALSE(plant.configure(m.params));
    plant.relax_creep(comp.input_min());  // both at rest at 0 V
    const double w = 2 * M_PI / 401.7, phase = -M_PI / 2;  // starts at the minimum 3 um
    std::size_t inexact = 0, over_step = 0;
    double prev = 3.0;
    for (int i = 0; i < 4000; ++i) {
      const double z = 8 + 5 * std::sin(w * i + phase);
      const double ph = std::fmod(w * i + phase + 2.5 * M_PI, 2 * M_PI);  // 0 at a minimum
      const double target = ph < M_PI ? 13.0 : 3.0;
      const double e = plant.step(comp.step({z, target, true}).x, 0.0) - z;
      if (comp.preview_status().reversals > 0 && std::fabs(e) > 1e-9) {
        ++inexact;
        if (std::fabs(e) > std::fabs(z - prev) + 1e-12) ++over_step;
      }
      prev = z;
    }
    const auto st = comp.preview_status();
    EXPECT_GE(st.reversals, 18u) << share;
    EXPECT_LE(inexact, st.reversals) << share;
    EXPECT_EQ(over_step, 0u) << share;
    EXPECT_LE(4 * st.unfollowed_overshoots, st.reversals) << share;
    EXPECT_EQ(st.unreachable_samples, 0u) << share;
    EXPECT_EQ(st.infeasible_segments + st.late_reversals, 0u) << share;
    std::printf("creep share %.2f: reversals %llu, inexact after the first %zu, unfollowed %llu\n", share,
                static_cast<unsigned long long>(st.reversals), inexact,
                static_cast<unsigned long long>(st.unfollowed_overshoots));
  }
}
