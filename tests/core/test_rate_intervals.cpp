// The affine law's sign-pattern intervals (rate_intervals.hpp, math.md §5.6) and the
// compensator's fast path through them, against derive() (the reference, every sample).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include <pihyst/compensator.hpp>
#include <pihyst/rate_intervals.hpp>

#include "test_support.hpp"

namespace {

// The affine law, but not declared affine: the compensator derives it every sample with
// derive() (the reference path).
template <class T, std::size_t N>
struct ReferenceLaw : pihyst::AffineLaw<T, N> {
  static constexpr bool affine = false;
};
static_assert(pihyst::is_affine_law<pihyst::AffineLaw<double, 12>>::value);
static_assert(!pihyst::is_affine_law<ReferenceLaw<double, 12>>::value);

using Fast = pihyst::RateCompensator<double, 12, 3>;
using Reference = pihyst::Compensator<double, 12, 3, ReferenceLaw<double, 12>>;

// By hand: alpha = [-0.25, 0.5, 0.25], beta = [0.125, -0.25, 0]: A = [-0.25, 0.25, 0.5],
// B = [0.125, -0.125, -0.125], breakpoints -A/B = [2, 2, 4]: S_0 rises through 0 at v = 2,
// S_1 falls through 0 there too, S_2 at 4. Signs (-,+,+) below 2, (+,-,+) in [2, 4)
// (the empty interval between the two breakpoints at 2 is never found), (+,-,-) from 4.
TEST(RateIntervals, BreakpointsSignsAndPatternsByHand) {
  const double alpha[3] = {-0.25, 0.5, 0.25}, beta[3] = {0.125, -0.25, 0.0}, r[3] = {0.0, 1.0, 2.0};
  pihyst::RateIntervals<double, 3> iv;
  ASSERT_FALSE(iv.configure(alpha, beta, r, pihyst::Method::singularity_free, false, 1.0, {}, 0.0, 10.0));
  ASSERT_EQ(iv.size(), 4u);
  EXPECT_EQ(iv.breakpoints()[0], 2.0);
  EXPECT_EQ(iv.breakpoints()[1], 2.0);
  EXPECT_EQ(iv.breakpoints()[2], 4.0);
  EXPECT_EQ(iv.find(-1.0), 0u);
  EXPECT_EQ(iv.find(1.999), 0u);
  EXPECT_EQ(iv.find(2.0), 2u);
  EXPECT_EQ(iv.find(3.0), 2u);
  EXPECT_EQ(iv.find(4.0), 3u);
  EXPECT_EQ(iv.find(1e300), 3u);
  const double below[3] = {-1, 1, 1}, middle[3] = {1, -1, 1}, above[3] = {1, -1, -1};
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(iv.sign(k, 0), below[k]) << k;
    EXPECT_EQ(iv.sign(k, 2), middle[k]) << k;
    EXPECT_EQ(iv.sign(k, 3), above[k]) << k;
  }
  // below 2: m = 1, Table I's path with x1 = x2 = r_1 = 1, top 2 r_2 = 4
  const auto& lo = iv.interval(0);
  EXPECT_EQ(lo.pattern, pihyst::SignPattern::nonpositive_prefix);
  EXPECT_EQ(lo.first_positive, 1u);
  ASSERT_TRUE(lo.invertible);
  const double x[9] = {0, 1, 1, 4, 2, 2, 0, 2, 2};
  for (std::size_t i = 0; i < 9; ++i) EXPECT_EQ(lo.at_zero.x[i], x[i]) << i;
  // a_3: every play at x3 = 4 from the virgin state: p = [4, 3, 2], a(alpha) = -1 + 1.5 + 0.5,
  // a(beta) = 0.5 - 0.75; b_3 = b_2 + a_3 - a_2 with a_2 (x = 1: p = [1, 0, 0]) = -0.25, 0.125,
  // b_2 = -a_1 + c (x2 - x1) = 0.25 (alpha, c = 1), -0.125 (beta, c = 0).
  EXPECT_DOUBLE_EQ(lo.at_zero.a[3], 1.0);
  EXPECT_DOUBLE_EQ(lo.per_rate.a[3], -0.25);
  EXPECT_DOUBLE_EQ(lo.at_zero.b[3], 0.25 + 1.0 + 0.25);
  EXPECT_DOUBLE_EQ(lo.per_rate.b[3], -0.125 - 0.25 - 0.125);
  EXPECT_EQ(iv.interval(2).pattern, pihyst::SignPattern::unsupported);
  EXPECT_EQ(iv.interval(2).offending, 1u);
  EXPECT_FALSE(iv.interval(2).invertible);
  EXPECT_FALSE(iv.interval(3).invertible);
  // classical: only a well-conditioned interval (none here), or every one when asked
  ASSERT_FALSE(iv.configure(alpha, beta, r, pihyst::Method::classical, false, 1.0, {}, 0.0, 10.0));
  for (std::size_t j : {0u, 2u, 3u}) EXPECT_FALSE(iv.interval(j).invertible) << j;
  ASSERT_FALSE(iv.configure(alpha, beta, r, pihyst::Method::classical, true, 1.0, {}, 0.0, 10.0));
  for (std::size_t j : {0u, 2u, 3u}) EXPECT_TRUE(iv.interval(j).invertible) << j;
}

// A random rate model whose S_k cross zero inside [0, v_max]: as in the paper, a negative
// prefix of S that grows with the rate (the crossings in index order, so most intervals have
// a supported pattern), one crossing out of order in some models (an unsupported interval
// between), some S_k without slope, and S_k = 0 exactly at rate 0 in others (dyadic base
// weights make that sum exact).
struct RandomRateModel {
  pihyst::test::OwnedModel model;
  std::vector<double> slopes, breakpoints;
};

RandomRateModel random_rate_model(std::mt19937& rng, std::size_t n, double v_max, bool zero_at_rest, bool out_of_order) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  RandomRateModel m;
  m.model = pihyst::test::random_well_conditioned(rng, n, 1 + rng() % 3, false);
  // S_k(0): a negative prefix of length p0, then positive, in steps of 1/64
  const std::size_t p0 = rng() % (n / 2 + 1);
  std::vector<double> a(n), b(n, 0.0);
  for (std::size_t k = 0; k < n; ++k)
    a[k] = std::round((k < p0 ? -(0.1 + 0.9 * u(rng)) : 0.2 + 2.8 * u(rng)) * 64.0) / 64.0;
  if (zero_at_rest) a[p0 + rng() % (n - p0)] = 0.0;
  // crossings of S_p0, S_p0+1, ... at increasing rates from 0.05 v_max (the last on average
  // at 1.2 v_max), every fourth S_k without slope
  double at = 0.05 * v_max;
  for (std::size_t k = p0; k < n; ++k) {
    at += v_max * 2.3 * u(rng) / static_cast<double>(n - p0);
    if (u(rng) < 0.25 && a[k] != 0.0) continue;
    b[k] = a[k] == 0.0 ? -(0.5 + u(rng)) / v_max : -a[k] / at;
  }
  if (out_of_order && n - p0 >= 3) {  // one crossing of a later S_k before an earlier one
    const std::size_t k = p0 + 1 + rng() % (n - p0 - 1);
    if (a[k] != 0.0) b[k] = -a[k] / (0.1 * v_max);
  }
  m.model.play_weights.assign(n, 0.0);
  m.slopes.assign(n, 0.0);
  for (std::size_t k = 0; k < n; ++k) {
    m.model.play_weights[k] = a[k] - (k ? a[k - 1] : 0.0);
    m.slopes[k] = b[k] - (k ? b[k - 1] : 0.0);
  }
  // the breakpoints as the law gives them: -A_k / B_k from the running sums of alpha, beta
  double sa = 0, sb = 0;
  for (std::size_t k = 0; k < n; ++k) {
    sa += m.model.play_weights[k];
    sb += m.slopes[k];
    if (sb != 0.0) m.breakpoints.push_back(-sa / sb);
  }
  return m;
}

// The largest |a_i - b_i| against the largest |b_i| (1 when b is all zero).
template <class A, class B>
double relative_difference(const A& a, const B& b, std::size_t n) {
  double d = 0, scale = 0;
  for (std::size_t i = 0; i < n; ++i) {
    d = std::max(d, std::fabs(a[i] - b[i]));
    scale = std::max(scale, std::fabs(b[i]));
  }
  return d / (scale > 0 ? scale : 1.0);
}

// The fast path gives derive()'s set: random models (S_k changing sign inside the rates
// used, ill-conditioned and unsupported patterns, zero slopes at rest), 12 000 samples each
// of a desired output with random turns, at random rates, rates exactly at breakpoints, 0 and
// far beyond the range. Same flags, weights, conditioning (S bit for bit), eq (13) and eq (9)
// sets (to 1e-12 relative; they are the same sums); Table I's points within 1e-12 relative
// of their scale (the affine form's round-off, ~1e-14); x and z_model, which that round-off
// reaches amplified by the inverse's condition number, within 1e-12 relative times it / 100.
// Drifting rates keep 1 % of v_max off the breakpoints (closer, x itself is ill-determined:
// kappa -> infinity); the samples exactly at a breakpoint take derive() in both.
TEST(RateIntervals, FastPathAgreesWithTheReferenceDerivation) {
  std::mt19937 rng(2512);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::size_t models = 0, samples = 0, fallbacks = 0, held = 0, within = 0;
  double worst_points = 0, worst_inverse = 0, worst_x = 0, worst_z = 0, worst_kappa = 1;
  for (int trial = 0; trial < 40; ++trial) {
    const std::size_t n = 2 + static_cast<std::size_t>(trial) % 11;
    const double v_max = 100.0;
    const auto m = random_rate_model(rng, n, v_max, trial % 3 == 0, trial % 5 == 1);
    const pihyst::Method method = trial % 4 == 3 ? pihyst::Method::classical : pihyst::Method::singularity_free;
    pihyst::CompensatorOptions<double> opt;
    opt.method = method;
    opt.allow_ill_conditioned = trial % 8 == 3;
    pihyst::RateModelParams<double> rp;
    rp.model = m.model.params();
    rp.rate_slopes = m.slopes;
    rp.rate.source = pihyst::RateSource::external;
    // the initial rate must be invertible: the first of a few that is
    Fast fast;
    Reference ref;
    bool ok = false;
    for (int c = 0; c < 40 && !ok; ++c) {
      rp.rate.initial_rate = v_max * 0.025 * c;
      if (!fast.configure(rp, opt)) {
        ASSERT_FALSE(ref.configure(rp, opt));
        ok = true;
      }
    }
    if (!ok) continue;
    ++models;
    // desired output: the model at rate 0 on a random input walk with turns
    pihyst::PiModel<double> plant;
    ASSERT_FALSE(plant.configure(m.model.params()));
    const auto path = pihyst::test::random_path(rng, 12000, 0.5, 9.5, 0.5);
    double v = v_max * u(rng), kappa = 1.0;
    for (std::size_t i = 0; i < path.size(); ++i) {
      const double p = u(rng);
      if (p < 0.08 && !m.breakpoints.empty()) {
        v = m.breakpoints[rng() % m.breakpoints.size()];  // exactly at a breakpoint
      } else if (p < 0.11) {
        v = 0.0;
      } else if (p < 0.13) {
        v = v_max * (1.0 + 20.0 * u(rng));  // far beyond: other patterns
      } else if (p < 0.20) {
        v = v_max * u(rng);  // a jump
      } else {
        v = std::fabs(v + v_max * 0.01 * (u(rng) - 0.5));  // a slow drift
      }
      if (p >= 0.11) {  // off the breakpoints by 1 % of v_max (near one, x is ill-determined)
        for (double bk : m.breakpoints)
          if (std::fabs(v - bk) < 0.01 * v_max) v = bk + (v < bk ? -0.01 : 0.01) * v_max;
        v = std::fabs(v);
      }
      pihyst::StepInput<double> in;
      in.z = plant.step(path[i]);
      in.rate = v;
      const auto a = fast.step(in);
      const auto b = ref.step(in);
      ++samples;
      held += (b.flags & pihyst::step_weights_held) != 0;
      ASSERT_EQ(a.flags, b.flags) << "trial " << trial << " sample " << i << " v " << v;
      ASSERT_EQ(a.rate, b.rate);
      const auto& ca = fast.conditioning();
      const auto& cb = ref.conditioning();
      ASSERT_EQ(ca.pattern, cb.pattern) << "trial " << trial << " sample " << i << " v " << v;
      ASSERT_EQ(ca.first_zero, cb.first_zero);
      ASSERT_EQ(ca.first_positive, cb.first_positive);
      ASSERT_EQ(ca.offending, cb.offending);
      for (std::size_t k = 0; k < n; ++k) {
        ASSERT_EQ(ca.sign[k], cb.sign[k]) << k;
        ASSERT_EQ(ca.cumulative[k], cb.cumulative[k]) << k;
        ASSERT_EQ(fast.weights()[k], ref.weights()[k]) << k;
      }
      ASSERT_EQ(ca.zero_threshold, cb.zero_threshold);
      const double d_dom = relative_difference(fast.inverted_weights(), ref.inverted_weights(), n);
      const double d_w = relative_difference(fast.inverse_pi().weights(), ref.inverse_pi().weights(), n);
      const double d_r = relative_difference(fast.inverse_pi().bank().thresholds(), ref.inverse_pi().bank().thresholds(), n);
      worst_inverse = std::max({worst_inverse, d_dom, d_w, d_r});
      ASSERT_LE(std::max({d_dom, d_w, d_r}), 1e-12) << "trial " << trial << " sample " << i;
      if (method == pihyst::Method::singularity_free) {
        const auto& pa = fast.table_one();
        const auto& pb = ref.table_one();
        for (std::size_t k = 0; k < 9; ++k) ASSERT_EQ(pa.x[k], pb.x[k]);
        const double d_pts = std::max(relative_difference(pa.a, pb.a, 9), relative_difference(pa.b, pb.b, 9));
        worst_points = std::max(worst_points, d_pts);
        ASSERT_LE(d_pts, 1e-12) << "trial " << trial << " sample " << i;
      }
      // x: Table I's round-off reaches it through the inverse's slopes 1/S2_k, and the states
      // carry it on: relative to the span, within 1e-12 times the largest condition number
      // kappa = max S2 / min S2 of the sets used so far over 100 (at least 1e-12)
      double s2 = 0, s2_min = 1e300, s2_max = 0;
      for (std::size_t k = 0; k < n; ++k) {
        s2 += ref.inverted_weights()[k];
        s2_min = std::min(s2_min, std::fabs(s2));
        s2_max = std::max(s2_max, std::fabs(s2));
      }
      kappa = std::max(kappa, s2_max / s2_min);
      const double dx = std::fabs(a.x - b.x) / 10.0;
      worst_x = std::max(worst_x, dx);
      within += dx <= 1e-12;
      worst_kappa = std::max(worst_kappa, kappa);
      ASSERT_LE(dx, 1e-12 * std::max(1.0, kappa / 100.0)) << "trial " << trial << " sample " << i << " kappa " << kappa;
      // the displacement each predicts for its input, relative to it (or 1 um): the same bound
      const double dz = std::fabs(a.z_model - b.z_model) / std::max(1.0, std::fabs(b.z_model));
      worst_z = std::max(worst_z, dz);
      ASSERT_LE(dz, 1e-12 * std::max(1.0, kappa / 100.0)) << "trial " << trial << " sample " << i << " kappa " << kappa;
    }
    fallbacks += fast.rate_fallbacks();
    EXPECT_EQ(ref.rate_fallbacks(), 0u);
    EXPECT_LT(fast.rate_fallbacks(), path.size() / 4) << "trial " << trial << ": the fast path should carry most samples";
  }
  std::printf("[ info ] %zu models, %zu samples (%zu held), %zu fell back to derive(); worst relative: "
              "eq (13)/(9) %.2g, Table I points %.2g, x %.2g (kappa up to %.3g; %zu samples within 1e-12), z_model %.2g\n",
              models, samples, held, fallbacks, worst_inverse, worst_points, worst_x, worst_kappa, within, worst_z);
  EXPECT_GE(models, 30u);
  EXPECT_GE(static_cast<double>(within), 0.99 * static_cast<double>(samples));  // x within 1e-12 of the span
  EXPECT_GT(fallbacks, 0u);  // the breakpoint samples
  EXPECT_GT(held, 0u);
}

}  // namespace
