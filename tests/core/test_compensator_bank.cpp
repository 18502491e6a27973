// The bank against one single-channel Compensator per channel, the reference here (its
// own tests check it against independent references). Random models of 12 plays and 3
// dead zones, some ill-conditioned (S_0 < 0); random, smooth, bounded strokes that turn
// about every 20 frames, overshoot the reachable range (clamps) and carry NaN set-points.
// Tolerance: until a channel's first clamp the lanes run the same operations as the
// single step, so x and the flags are identical (0 difference); after it the bank's
// forward states are recovered from the inverse's (eq 9 both ways), a round-off of
// ~1e-15 relative, so |dx| <= 1e-12 x (input.max - input.min) (1e-4 for float), and the
// flags still agree, but for a clamp bit where x lands on a range end within that.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <random>
#include <vector>

#include <pihyst/compensator_bank.hpp>
#include <pihyst/owned_model.hpp>

namespace {

using namespace pihyst;

template <class T>
OwnedModel<T> random_model(std::mt19937& g, bool ill) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  OwnedModel<T> m;
  const std::size_t n = 12;
  double r = 0;
  for (std::size_t k = 0; k < n; ++k) {
    m.play_thresholds.push_back(static_cast<T>(r));
    r += k == 0 ? 0.05 + 0.1 * u(g) : 0.3 + 0.2 * u(g);
  }
  // S_0 < 0 with S_1 > 0 for an ill-conditioned channel (the Section III-D shape).
  m.play_weights.push_back(static_cast<T>(ill ? -1.0 - u(g) : 0.3 + 0.5 * u(g)));
  m.play_weights.push_back(static_cast<T>(ill ? 2.5 + u(g) : 0.2 + 0.3 * u(g)));
  for (std::size_t k = 2; k < n; ++k) m.play_weights.push_back(static_cast<T>(0.05 + 0.3 * u(g)));
  m.dz_thresholds = {T(0), static_cast<T>(1.0 + u(g)), static_cast<T>(3.0 + u(g))};
  m.dz_weights = {static_cast<T>(0.8 + 0.4 * u(g)), static_cast<T>(0.1 * u(g)), static_cast<T>(-0.05 * u(g))};
  m.input_min = T(0);
  m.input_max = static_cast<T>(2 * r);  // the default Table I loop top, 2 r_n
  return m;
}

// A random, smooth, bounded stroke: cosine moves of 10-30 frames between random turning
// points in [lo - 10 %, hi + 10 %] of the channel's reachable z; some NaN set-points.
template <class T>
std::vector<T> stroke(std::mt19937& g, double lo, double hi, std::size_t samples) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<T> z;
  double from = lo + 0.5 * (hi - lo);
  const double span = hi - lo;
  while (z.size() < samples) {
    const double to = lo - 0.1 * span + 1.2 * span * u(g);
    const std::size_t len = 10 + static_cast<std::size_t>(20 * u(g));
    for (std::size_t i = 1; i <= len && z.size() < samples; ++i)
      z.push_back(static_cast<T>(from + (to - from) * 0.5 * (1 - std::cos(3.141592653589793 * static_cast<double>(i) / static_cast<double>(len)))));
    from = to;
  }
  for (std::size_t i = 0; i < samples; i += 997 + static_cast<std::size_t>(1000 * u(g))) z[i] = std::numeric_limits<T>::quiet_NaN();
  return z;
}

template <class T>
struct Counts {
  std::size_t identical = 0, compared = 0, clamps = 0, rejected = 0, turns = 0;
};

// Steps the bank and the references for `frames` frames and checks every channel.
template <class T, class Bank, class Ref>
Counts<T> compare(Bank& bank, std::vector<Ref>& ref, const std::vector<std::vector<T>>& z, std::size_t frames,
                  const std::vector<double>& span) {
  const std::size_t C = ref.size();
  const double tol = std::is_same_v<T, float> ? 1e-4 : 1e-12;
  std::vector<T> zf(C), xf(C);
  std::vector<std::uint32_t> ff(C);
  std::vector<bool> clamped(C, false);
  Counts<T> n;
  for (std::size_t t = 0; t < frames; ++t) {
    for (std::size_t c = 0; c < C; ++c) zf[c] = z[c][t];
    const Error e = bank.step(Span<const T>(zf), Span<T>(xf), Span<std::uint32_t>(ff));
    EXPECT_FALSE(e) << t;
    if (e) return n;
    for (std::size_t c = 0; c < C; ++c) {
      const StepResult<T> r = ref[c].step(zf[c]);
      ++n.compared;
      // After a clamp the round-off may move an x that lands on a range end across it:
      // then only the clamp bits may differ, and x is at that end within the tolerance.
      const std::uint32_t clamp_bits = step_clamped_low | step_clamped_high;
      const bool at_end = std::fabs(static_cast<double>(r.x - ref[c].input_min())) <= tol * span[c] ||
                          std::fabs(static_cast<double>(r.x - ref[c].input_max())) <= tol * span[c];
      if (!clamped[c] || !at_end || ((ff[c] ^ r.flags) & ~clamp_bits) != 0) {
        EXPECT_EQ(ff[c], r.flags) << "channel " << c << " frame " << t;
      }
      if (!clamped[c]) {
        EXPECT_EQ(xf[c], r.x) << "channel " << c << " frame " << t << " (before any clamp: identical)";
      } else {
        EXPECT_NEAR(static_cast<double>(xf[c]), static_cast<double>(r.x), tol * span[c]) << "channel " << c << " frame " << t;
      }
      if (xf[c] == r.x) ++n.identical;
      if (r.flags & (step_clamped_low | step_clamped_high)) {
        clamped[c] = true;
        ++n.clamps;
      }
      if (r.flags & step_rejected) ++n.rejected;
      if (::testing::Test::HasFailure()) return n;
    }
  }
  return n;
}

template <class T>
void per_channel_models(Method method, std::size_t C, std::size_t frames, bool shared) {
  std::mt19937 g(20261225u + static_cast<unsigned>(C) + (shared ? 7u : 0u) + static_cast<unsigned>(method));
  std::vector<OwnedModel<T>> models;
  for (std::size_t c = 0; c < (shared ? 1 : C); ++c)
    models.push_back(random_model<T>(g, method == Method::singularity_free && c % 3 != 1));
  std::vector<ModelParams<T>> params;
  for (auto& m : models) params.push_back(m.params());
  CompensatorOptions<T> opt;
  opt.method = method;
  CompensatorBank<T, 12, 3> bank;
  if (shared) {
    ASSERT_FALSE(bank.configure_shared(params[0], C, opt));
  } else {
    ASSERT_FALSE(bank.configure(Span<const ModelParams<T>>(params), opt));
  }
  ASSERT_TRUE(bank.lanes());
  std::vector<Compensator<T, 12, 3>> ref(C);
  std::vector<std::vector<T>> z;
  std::vector<double> span;
  for (std::size_t c = 0; c < C; ++c) {
    ASSERT_FALSE(ref[c].configure(params[shared ? 0 : c], opt));
    z.push_back(stroke<T>(g, static_cast<double>(ref[c].reachable_z().lo), static_cast<double>(ref[c].reachable_z().hi), frames));
    span.push_back(static_cast<double>(ref[c].input_max() - ref[c].input_min()));
  }
  const Counts<T> n = compare<T>(bank, ref, z, frames, span);
  EXPECT_GT(n.clamps, C);     // the strokes overshoot: the clamp path ran
  EXPECT_GT(n.rejected, C);   // and NaN set-points were flagged
  // reset() restarts every channel: the first frames again identical.
  bank.reset();
  for (auto& r : ref) r.reset();
  (void)compare<T>(bank, ref, z, std::min<std::size_t>(frames, 500), span);
  ::testing::Test::RecordProperty("identical", static_cast<int>(n.identical));
  ::testing::Test::RecordProperty("compared", static_cast<int>(n.compared));
}

TEST(CompensatorBank, PerChannelModelsEqualTheSingleChannelSingularityFree) {
  per_channel_models<double>(Method::singularity_free, 37, 100000, false);
}
TEST(CompensatorBank, PerChannelModelsEqualTheSingleChannelClassical) {
  per_channel_models<double>(Method::classical, 21, 100000, false);
}
TEST(CompensatorBank, SharedModelEqualsTheSingleChannel) {
  per_channel_models<double>(Method::singularity_free, 19, 100000, true);
}
TEST(CompensatorBank, FloatChannelsEqualTheSingleChannel) {
  per_channel_models<float>(Method::singularity_free, 29, 30000, false);
  per_channel_models<float>(Method::singularity_free, 13, 30000, true);
}

// A rate law and creep run one Compensator per channel: identical to it.
TEST(CompensatorBank, RateLawAndCreepPerChannel) {
  std::mt19937 g(7);
  const std::size_t C = 9, frames = 20000;
  std::vector<OwnedModel<double>> models;
  for (std::size_t c = 0; c < C; ++c) models.push_back(random_model<double>(g, c % 2 == 0));
  std::vector<double> slopes(12, 0.0);
  slopes[0] = -2e-3;
  std::vector<RateModelParams<double>> rp(C);
  for (std::size_t c = 0; c < C; ++c) {
    rp[c].model = models[c].params();
    rp[c].rate_slopes = slopes;
    rp[c].rate.time_constant = 2e-3;
  }
  CompensatorBank<double, 12, 3, AffineLaw<double, 12>> bank;
  ASSERT_FALSE(bank.configure(Span<const RateModelParams<double>>(rp)));
  EXPECT_FALSE(bank.lanes());
  std::vector<RateCompensator<double, 12, 3>> ref(C);
  std::vector<std::vector<double>> z;
  std::vector<double> span;
  for (std::size_t c = 0; c < C; ++c) {
    ASSERT_FALSE(ref[c].configure(rp[c]));
    z.push_back(stroke<double>(g, ref[c].reachable_z().lo, ref[c].reachable_z().hi, frames));
    span.push_back(10.0);
  }
  (void)compare<double>(bank, ref, z, frames, span);

  // Creep on one channel of a constant-law bank: the general path, identical.
  const double thresholds[] = {0.0, 0.5}, taus[] = {0.01, 0.1}, weights[] = {0.02, 0.01};
  std::vector<RateModelParams<double>> cp(C);
  for (std::size_t c = 0; c < C; ++c) cp[c].model = models[c].params();
  cp[3].creep.thresholds = thresholds;
  cp[3].creep.time_constants = taus;
  cp[3].creep.weights = weights;
  cp[3].creep.sample_period = 1e-3;
  CompensatorBank<double, 12, 3> creep_bank;
  ASSERT_FALSE(creep_bank.configure(Span<const RateModelParams<double>>(cp)));
  EXPECT_FALSE(creep_bank.lanes());
  std::vector<Compensator<double, 12, 3>> cref(C);
  for (std::size_t c = 0; c < C; ++c) ASSERT_FALSE(cref[c].configure(cp[c]));
  (void)compare<double>(creep_bank, cref, z, frames, span);
}

TEST(CompensatorBank, RefusesBadInputWholly) {
  std::mt19937 g(3);
  std::vector<OwnedModel<double>> models;
  for (int c = 0; c < 4; ++c) models.push_back(random_model<double>(g, true));
  std::vector<ModelParams<double>> params;
  for (auto& m : models) params.push_back(m.params());
  CompensatorBank<double, 12, 3> bank;
  ASSERT_FALSE(bank.configure(Span<const ModelParams<double>>(params)));
  ASSERT_EQ(bank.channels(), 4u);

  // A channel of another n: named by field and channel; the previous configuration stays.
  std::vector<ModelParams<double>> bad = params;
  bad[2].play_weights = Span<const double>(models[2].play_weights.data(), 11);
  bad[2].play_thresholds = Span<const double>(models[2].play_thresholds.data(), 11);
  Error e = bank.configure(Span<const ModelParams<double>>(bad));
  EXPECT_EQ(e.code, Errc::size_mismatch);
  EXPECT_STREQ(e.field, "play.weights");
  EXPECT_EQ(e.axis, 2u);
  EXPECT_EQ(e.value, 11.0);
  EXPECT_EQ(bank.channels(), 4u);
  // ... and of another m.
  bad = params;
  bad[1].dz_weights = Span<const double>(models[1].dz_weights.data(), 2);
  bad[1].dz_thresholds = Span<const double>(models[1].dz_thresholds.data(), 2);
  e = bank.configure(Span<const ModelParams<double>>(bad));
  EXPECT_EQ(e.code, Errc::size_mismatch);
  EXPECT_STREQ(e.field, "dead_zone.weights");
  EXPECT_EQ(e.axis, 1u);
  // A model the compensator refuses: its error, with the channel.
  bad = params;
  std::vector<double> neg = models[3].play_weights;
  neg[1] = -5.0;  // two sign changes of S
  bad[3].play_weights = neg;
  e = bank.configure(Span<const ModelParams<double>>(bad));
  EXPECT_EQ(e.code, Errc::unsupported_sign_pattern);
  EXPECT_EQ(e.axis, 3u);

  // C = 0 and C above the maximum.
  e = bank.configure(Span<const ModelParams<double>>());
  EXPECT_EQ(e.code, Errc::empty);
  EXPECT_STREQ(e.field, "bank.channels");
  e = bank.configure_shared(params[0], max_bank_channels + 1);
  EXPECT_EQ(e.code, Errc::over_capacity);
  EXPECT_EQ(e.index, max_bank_channels);
  EXPECT_EQ(bank.channels(), 4u);
  CompensatorOptions<double> preview;
  preview.method = Method::preview;
  EXPECT_EQ(bank.configure_shared(params[0], 8, preview).code, Errc::unsupported_method);

  // A frame of the wrong length: refused, nothing stepped.
  std::vector<double> z(4, 1.0), x(4, -1.0), z3(3, 1.0);
  std::vector<std::uint32_t> f(4, 99);
  e = bank.step(Span<const double>(z3), Span<double>(x), Span<std::uint32_t>(f));
  EXPECT_EQ(e.code, Errc::size_mismatch);
  EXPECT_STREQ(e.field, "bank.frame.z");
  EXPECT_EQ(x[0], -1.0);
  EXPECT_EQ(f[0], 99u);

  // A NaN set-point: that channel is rejected (its rest input held), the others run.
  std::vector<Compensator<double, 12, 3>> ref(4);
  for (int c = 0; c < 4; ++c) ASSERT_FALSE(ref[static_cast<std::size_t>(c)].configure(params[static_cast<std::size_t>(c)]));
  z[2] = std::numeric_limits<double>::quiet_NaN();
  ASSERT_FALSE(bank.step(Span<const double>(z), Span<double>(x), Span<std::uint32_t>(f)));
  for (std::size_t c = 0; c < 4; ++c) {
    const StepResult<double> r = ref[c].step(z[c]);
    EXPECT_EQ(x[c], r.x);
    EXPECT_EQ(f[c], r.flags);
  }
  EXPECT_EQ(f[2], step_rejected);
  EXPECT_EQ(f[0] & step_rejected, 0u);
}

}  // namespace
