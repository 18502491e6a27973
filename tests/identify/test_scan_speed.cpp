// pihyst repro scan-speed (repro/scan_speed.hpp, docs/feedback.md "Scan speed"): its rows,
// the dynamics it identifies on the plant (whose resonance is set here, 400 Hz), the rate
// law's range in the loop (counted, never NaN), and no divergence of the learning over
// 1000 periods of every motion (unpaced).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <set>
#include <string>

#include <pihyst/repro/repro_json.hpp>
#include <pihyst/repro/scan_speed.hpp>
#include <pihyst/runtime/plant_run.hpp>
#include <pihyst/runtime/trace_flags.hpp>

namespace {

using pihyst::repro::ScanSpeedOptions;

TEST(ScanSpeed, RowsHaveTheFeedbackKeysForEveryMotionAndConfig) {
  ScanSpeedOptions o;
  o.seed = 2;
  const auto st = pihyst::repro::scan_speed_study(o);
  const auto j = pihyst::repro::scan_speed_json(o.seed, st);
  EXPECT_EQ(j["figure"], "scan-speed");
  std::set<std::string> seen;
  for (const auto& r : j["rows"]) {
    for (const char* k : {"config", "motion", "ilc_periods", "rms_true_um", "rms_measured_um", "sensor_floor_um"})
      ASSERT_TRUE(r.contains(k)) << k << " in " << r.dump();
    EXPECT_TRUE(std::isfinite(r["rms_true_um"].get<double>())) << r.dump();
    seen.insert(r["motion"].get<std::string>() + " " + r["config"].get<std::string>() + " " +
                std::to_string(r["ilc_periods"].get<int>()));
  }
  for (const char* m : {"raster-20hz", "raster-50hz", "raster-100hz", "sines-50hz"})
    for (const char* c : {"ff 0", "ff+pid 0", "ff+pid+ilc 10", "ff+pid+ilc 30"})
      EXPECT_TRUE(seen.count(std::string(m) + " " + c)) << m << " " << c;
  // the learning on the inverse of the identified resonance gains where the P-type diverges
  // (docs/feedback.md: 1/42-1/64 on seeds 1-10; asserted with margin)
  const double ff = st.row("raster-100hz", "ff")->rms_true_um, ilc = st.row("raster-100hz", "ff+pid+ilc", 10)->rms_true_um;
  EXPECT_LT(ilc, ff / 20) << "ff " << ff << " ilc " << ilc;
}

// The plant's resonance is 400 Hz, zeta 0.05, one sample of sensor delay (set in
// scan_speed_plant); the fit from the step record finds it.
TEST(ScanSpeed, IdentifiesThePlantsResonanceAndDelay) {
  for (std::uint64_t seed : {3u, 4u}) {
    ScanSpeedOptions o;
    o.seed = seed;
    const auto st = pihyst::repro::scan_speed_setup(o);
    EXPECT_EQ(st.plant.natural_frequency_hz, 400.0);
    EXPECT_NEAR(st.dynamics.natural_frequency_hz, 400.0, 8.0) << "seed " << seed;  // 2 %
    EXPECT_NEAR(st.dynamics.damping_ratio, 0.05, 0.02) << "seed " << seed;       // the static model's errors bias it
    EXPECT_EQ(st.dynamics.delay_samples, 1u) << "seed " << seed;
    EXPECT_TRUE(std::isfinite(st.model.rate.max_rate));  // the law's range is the records'
  }
}

// The 100 Hz raster's set-point rate is far beyond the identified law's range: every such
// sample is flagged and counted (trace flag and the loop's statistics agree), none is NaN.
TEST(ScanSpeed, RatesBeyondTheLawsRangeAreCountedNeverNaN) {
  const auto st = pihyst::repro::scan_speed_setup({});
  const auto& m = st.motions[2];
  ASSERT_EQ(m.name, "raster-100hz");
  const auto run = pihyst::repro::scan_speed_learning_run(st, m, 20, 10000.0);
  std::uint64_t flagged = 0;
  for (const auto& s : run.traces) {
    flagged += (s.flags & pihyst::runtime::trace_rate_beyond_range) != 0;
    ASSERT_TRUE(std::isfinite(s.command_v) && std::isfinite(s.desired_um)) << "sample " << s.index;
  }
  EXPECT_GT(run.loop.rate_beyond_range, 100u);
  EXPECT_EQ(run.loop.rate_beyond_range, flagged);
  EXPECT_EQ(run.loop.faults, 0u);
}

// 1000 periods of each motion: the learning stays bounded (its last period no worse than
// 2x the 30th, and far below the feed-forward alone), no fault.
TEST(ScanSpeed, NoDivergenceOver1000Periods) {
  const auto st = pihyst::repro::scan_speed_setup({});
  for (const auto& m : st.motions) {
    const auto run = pihyst::repro::scan_speed_learning_run(st, m, 1001, 10000.0);
    auto rms = [&](std::uint64_t n) {
      pihyst::repro::FeedbackRow r;
      const auto P = static_cast<std::int64_t>(m.period_samples);
      pihyst::repro::window_errors(run, static_cast<std::int64_t>(n) * P, static_cast<std::int64_t>(n + 1) * P, r);
      return r.rms_true_um;
    };
    const double at30 = rms(30), last = rms(1000);
    std::printf("[ info ] %s: true rms period 30 %.4f um, period 1000 %.4f um, ilc holds %llu\n", m.name.c_str(), at30,
                last, static_cast<unsigned long long>(run.loop.control.ilc_holds));
    EXPECT_TRUE(std::isfinite(last)) << m.name;
    EXPECT_LT(last, std::max(2 * at30, 0.05)) << m.name;
    EXPECT_EQ(run.loop.faults, 0u) << m.name;
  }
}

}  // namespace
