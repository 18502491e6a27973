// Feedback and learning in the real loop (docs/feedback.md), unpaced on the simulated plant of
// configs/feedback.toml and configs/scan-ilc.toml (1 kHz resonance, zeta 0.05, one sample of
// sensor delay). References are physics and the configuration, not earlier output: the sensor
// floor sqrt(sigma^2 + q^2/12) = 0.0306 um, the disturbance's size, the safe output.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <pihyst/ffctl/ffctl_config.hpp>
#include <pihyst/runtime/loop.hpp>
#include <pihyst/runtime/plant_run.hpp>
#include <pihyst/model.hpp>
#include <pihyst/runtime/sim_plant.hpp>

#include "allocation_counter.hpp"

namespace {

using namespace pihyst::runtime;
using namespace pihyst::driver;
using namespace pihyst::ffctl;
using pihyst::test::g_allocations;

const std::string kConfigs = std::string(PIHYST_SOURCE_DIR) + "/configs";
const double kSensorFloor = std::sqrt(0.02 * 0.02 + 0.08 * 0.08 / 12.0);  // 0.0306 um

FfctlConfig config(const std::string& name, const std::vector<std::pair<std::string, std::string>>& edits = {}) {
  std::ifstream in(kConfigs + "/" + name);
  std::ostringstream ss;
  ss << in.rdbuf();
  std::string text = ss.str();
  for (const auto& [from, to] : edits) {
    const auto p = text.find(from);
    EXPECT_NE(p, std::string::npos) << name << " has no '" << from << "'";
    if (p != std::string::npos) text.replace(p, from.size(), to);
  }
  FfctlConfig cfg = parse_ffctl_config(text, name, kConfigs);
  cfg.loop.paced = false;
  return cfg;
}

// A nearly constant set-point at 8 um (a 1 nm, 1 Hz sine: the sines kind needs a component).
const std::pair<std::string, std::string> kHold{
    "[trajectory]\nkind = \"triangle\"\nfrequency_hz = 8.0\nz_min_um = 0.668                 # the identified model's major "
    "loop at 8 Hz (its creep settled): z at 0 V ...\nz_max_um = 15.652                # ... and at 10 V (Table I assumes the motion spans it)",
    "[trajectory]\nkind = \"sines\"\noffset_um = 8.0\namplitudes_um = [0.001]\nfrequencies_hz = [1.0]"};

struct LoopRun {
  std::unique_ptr<SimPlant> plant;
  std::unique_ptr<RtCompensator> comp;
  std::unique_ptr<ControlLoop> loop;
  std::vector<TraceSample> traces;
  long allocations = -1;  // while the loop ran (after start() returned)
};

LoopRun run(FfctlConfig cfg, std::uint64_t samples) {
  LoopRun r;
  cfg.loop.max_samples = samples;
  r.plant = std::make_unique<SimPlant>(cfg.sim);
  r.comp = make_compensator(cfg.model, cfg.method, false, cfg.model_path, 1.0 / cfg.loop.rate_hz);
  r.loop = std::make_unique<ControlLoop>(cfg.loop, *r.plant, *r.comp, Trajectory(cfg.trajectory));
  r.traces.reserve(samples + 20000);
  r.loop->start();
  const long before = g_allocations.load();
  TraceSample buf[512];
  for (;;) {
    const bool done = r.loop->finished();
    const std::size_t n = r.loop->traces().pop(buf, 512);
    for (std::size_t i = 0; i < n && r.traces.size() < r.traces.capacity(); ++i) r.traces.push_back(buf[i]);
    if (done && n == 0) break;
    if (n == 0) std::this_thread::yield();
  }
  r.allocations = g_allocations.load() - before;
  r.loop->wait();
  return r;
}

struct TrueRun {
  std::vector<TraceSample> traces;
  std::vector<double> truth;  // truth[i]: the true displacement at sample i's read
  ControlStats control;
};

TrueRun run_with_truth(FfctlConfig cfg, std::uint64_t samples) {
  cfg.loop.max_samples = samples;
  PlantRun run = run_on_plant(cfg.sim, cfg.model, cfg.method, cfg.loop, cfg.trajectory);
  return TrueRun{std::move(run.traces), std::move(run.truth), run.control};
}

// Over tracking samples in [from, to): the true rms (true displacement - set-point of the same
// sample), the measured rms, and the sensor floor of the same samples (each reading against the
// true displacement it reports, one sample of sensor delay).
struct TrueWindow {
  double true_rms = 0, measured_rms = 0, floor = 0;
};
TrueWindow true_window(const TrueRun& r, std::int64_t from, std::int64_t to) {
  double st = 0, sm = 0, sf = 0;
  std::size_t n = 0;
  for (const TraceSample& x : r.traces) {
    const auto i = static_cast<std::size_t>(x.index);
    if (x.index < from || x.index >= to || !(x.flags & trace_tracking) || i < 1 || i >= r.truth.size()) continue;
    st += (r.truth[i] - x.desired_um) * (r.truth[i] - x.desired_um);
    sm += x.error_um * x.error_um;
    sf += (x.measured_um - r.truth[i - 1]) * (x.measured_um - r.truth[i - 1]);
    ++n;
  }
  TrueWindow w;
  if (n) {
    w.true_rms = std::sqrt(st / static_cast<double>(n));
    w.measured_rms = std::sqrt(sm / static_cast<double>(n));
    w.floor = std::sqrt(sf / static_cast<double>(n));
  }
  return w;
}

// Mean and rms of the measured error over tracking samples in [from, to).
struct Window {
  double mean = 0, rms = 0;
  std::size_t n = 0;
};
Window window(const std::vector<TraceSample>& t, std::int64_t from, std::int64_t to) {
  Window w;
  double s = 0, s2 = 0;
  for (const TraceSample& x : t)
    if (x.index >= from && x.index < to && (x.flags & trace_tracking)) {
      s += x.error_um;
      s2 += x.error_um * x.error_um;
      ++w.n;
    }
  if (w.n) {
    w.mean = s / static_cast<double>(w.n);
    w.rms = std::sqrt(s2 / static_cast<double>(w.n));
  }
  return w;
}

// A 1 um load step at 0.3 s: feed-forward alone keeps it as an offset of +1 um (measured -
// desired); feed-forward + PID removes it. Over the last 100 ms (1000 samples) the mean of the
// sensor noise has a standard deviation of 0.031/sqrt(1000) = 0.001 um, so 0.02 um is far
// outside chance, and 0.9 um is what is left of the 1 um step by any loop without feedback.
TEST(FeedbackLoop, PidRejectsALoadDisturbanceThatFeedForwardKeeps) {
  const std::vector<std::pair<std::string, std::string>> edits = {kHold, {"enabled = false                  # a load step", "enabled = true                   # a load step"}};
  const LoopRun ff = run(config("feedback.toml", [&] {
                       auto e = edits;
                       e.push_back({"mode = \"both\"", "mode = \"feedforward\""});
                       return e;
                     }()),
                     6000);
  const LoopRun fb = run(config("feedback.toml", edits), 6000);
  const Window wf = window(ff.traces, 5000, 6000), wb = window(fb.traces, 5000, 6000);
  const Window before = window(ff.traces, 2000, 3000);  // FF alone before the load (its own hold error)
  EXPECT_GT(wf.n, 900u);
  EXPECT_NEAR(wf.mean - before.mean, 1.0, 0.1);
  EXPECT_LT(std::fabs(wb.mean), 0.02);
  EXPECT_LT(wb.rms, 0.1 * wf.rms);  // FF alone: the 1 um offset dominates its rms
  // the integrator holds what FF alone leaves: the load and the feed-forward's own hold error
  // (the creep plant's; 0.2 um: the PID's proportional share and the noise of both runs)
  EXPECT_NEAR(fb.loop->control_stats().integrator, -wf.mean, 0.2);
  EXPECT_EQ(fb.loop->faults(), 0u);
}

// A NaN reading at 0.4 s while the integrator holds -2 um of a load: the detecting sample
// writes the safe output (0 V), whatever the PID would have asked for.
TEST(FeedbackLoop, SensorFaultWritesTheSafeOutputInTheDetectingSample) {
  FfctlConfig cfg = config("feedback.toml", {kHold, {"enabled = false                  # a load step", "enabled = true                   # a load step"},
                                             {"step_um = 1.0", "step_um = -2.0"}});
  cfg.sim.fault.kind = FaultKind::nan_reading;
  cfg.sim.fault.start_s = 0.4;
  const LoopRun r = run(cfg, 5000);
  bool seen = false;
  for (const TraceSample& t : r.traces) {
    if (t.flags & trace_fault_event) {
      seen = true;
      EXPECT_EQ(t.command_v, cfg.loop.safety.safe_output_v) << t.index;
      EXPECT_EQ(t.index, 3999);  // plant step 4000 is the first faulty read (0.4 s)
    }
    if (t.index >= 3999) {
      EXPECT_EQ(t.command_v, cfg.loop.safety.safe_output_v) << t.index;
    }
  }
  EXPECT_TRUE(seen);
  EXPECT_GT(r.loop->control_stats().integrator, 1.5);  // what it held: the fault ignored it
}

// ILC on feedback.toml's 8 Hz triangle, whose bottom the creep plant slowly stops reaching
// (its creep runs to 1000 s, the model's to 10 s; the command clamps at 0 V there): the
// learning does not wind up into the clamp, so over 300 periods (unpaced) the error does not
// grow - the last ten periods within 25 % of the 30th-39th (12 500-sample rms estimates of
// noise 0.031 um vary by ~1 %; the rest is the plant's creep, which FF + PID alone shows too).
// Learning into the clamp (before) grew it 1.7x (0.035 -> 0.059 um measured) by period 300.
TEST(FeedbackLoop, IlcDoesNotLearnIntoAClampedCommand) {
  const std::int64_t P = 1250;
  const LoopRun r = run(config("feedback.toml", {{"[ilc]\nenabled = false", "[ilc]\nenabled = true\nperiod_samples = 1250"}}), 300 * P);
  const Window at30 = window(r.traces, 30 * P, 40 * P), last = window(r.traces, 290 * P, 300 * P);
  std::size_t clamped = 0;
  for (const TraceSample& t : r.traces)
    if (t.index >= 290 * P && t.index < 300 * P && t.command_v == 0.0) ++clamped;
  std::printf("[ info ] feedback.toml + ILC: periods 30-39 rms %.4f, 290-299 %.4f, commands at 0 V %zu\n", at30.rms,
              last.rms, clamped);
  EXPECT_GT(clamped, 0u);  // the situation under test: the command does clamp at the bottom
  EXPECT_LT(last.rms, 1.25 * at30.rms);
  EXPECT_EQ(r.loop->control_stats().ilc_holds, 0u);
}

// Feedback, notch and ILC on the loop thread allocate nothing.
TEST(FeedbackLoop, FeedbackAndLearningAllocateNothing) {
  const LoopRun r = run(config("scan-ilc.toml"), 25000);  // 50 periods of 500
  EXPECT_EQ(r.allocations, 0);
  EXPECT_GT(r.loop->control_stats().ilc_iterations, 45u);
}

// ILC on configs/scan-ilc.toml's 20 Hz raster: learning brings the measured error of
// feed-forward + (its slow) PID down to the sensor floor - within 1.15x of it over periods
// 30-39 (the target is 1.1x per period, docs/feedback.md; 1.15x leaves room for the sensor
// noise of 5000-sample rms estimates, ~1 %, and for the floor's 0.0306 being the formula's,
// not these samples'), from 5x without ILC - and over 1000 periods (unpaced) it does not
// diverge: the last ten periods are no worse than the 30th-39th (15 %: the measured error is
// the floor plus ~0.01 um, so a learning that drifts off shows long before that).
TEST(FeedbackLoop, IlcLearnsAndDoesNotDivergeOver1000Periods) {
  const std::int64_t P = 500;
  const LoopRun r = run(config("scan-ilc.toml"), 1000 * P);
  const LoopRun plain = run(config("scan-ilc.toml", {{"enabled = true\nperiod_samples", "enabled = false\nperiod_samples"}}), 40 * P);
  const Window without = window(plain.traces, 30 * P, 40 * P), at30 = window(r.traces, 30 * P, 40 * P),
               last = window(r.traces, 990 * P, 1000 * P);
  std::printf("[ info ] scan-ilc: periods 30-39 without ILC rms %.4f, with %.4f, periods 990-999 %.4f, holds %llu\n",
              without.rms, at30.rms, last.rms, static_cast<unsigned long long>(r.loop->control_stats().ilc_holds));
  EXPECT_GT(without.rms, 3.0 * kSensorFloor);  // there is something to learn
  EXPECT_LT(at30.rms, 1.15 * kSensorFloor);
  EXPECT_LT(last.rms, 1.15 * at30.rms);
  EXPECT_GT(last.rms, 0.95 * kSensorFloor);  // never below what the sensor can show
  EXPECT_EQ(r.loop->control_stats().ilc_iterations, 999u);
  EXPECT_EQ(r.loop->control_stats().ilc_holds, 0u);
}

// The target on configs/scan-ilc.toml (its plant seed 1, its model), unpaced: after 30
// learnt periods the true rms is at most 1/20 of feed-forward alone (periods 2-11), and the
// measured rms of that period within 1.1x of the same samples' sensor floor. Measured with
// `pihyst repro feedback` (the same plant, model and settings) over seeds 1-5: ratio 24.6,
// 20.2, 23.4, 27.4, 25.1 and measured/floor 1.051, 1.049, 1.086, 1.058, 1.047. This is seed 1
// through the shipped file (its range and kp rounded to 4-5 digits: 23.8 and 1.051), whose
// margins (19 % and 5 %) exceed the period-to-period spread of one seed (repro seed 1, periods
// 30 and 100: 24.6 and 21.3, 1.051 and 1.037), so the test fails when the learning gets worse,
// not by chance. 0.95 below: the reading cannot beat its own noise.
TEST(FeedbackLoop, RasterIlcReachesOneTwentiethOfFeedForwardIn30Periods) {
  const std::int64_t P = 500;
  const TrueRun ff = run_with_truth(config("scan-ilc.toml", {{"mode = \"both\"", "mode = \"feedforward\""},
                                                             {"enabled = true\nperiod_samples", "enabled = false\nperiod_samples"}}),
                                    11 * P);
  const TrueRun ilc = run_with_truth(config("scan-ilc.toml"), 31 * P);
  const TrueWindow wf = true_window(ff, P, 11 * P), w30 = true_window(ilc, 30 * P, 31 * P);
  std::printf("[ info ] scan-ilc raster: FF alone true %.4f; ILC 30 true %.4f (ratio %.1f), measured %.4f, floor %.4f (%.3fx)\n",
              wf.true_rms, w30.true_rms, wf.true_rms / w30.true_rms, w30.measured_rms, w30.floor, w30.measured_rms / w30.floor);
  EXPECT_GT(wf.true_rms, 0.1);  // the feed-forward alone leaves something to learn (0.23 um)
  EXPECT_LE(w30.true_rms, wf.true_rms / 20.0);
  EXPECT_LE(w30.measured_rms, 1.1 * w30.floor);
  EXPECT_GT(w30.measured_rms, 0.95 * w30.floor);
  EXPECT_EQ(ilc.control.ilc_holds, 0u);
}

// The learning configuration's slow PID (ki 100/s) is there for what does not repeat: a 1 um
// load step at 0.3 s on configs/scan-ilc.toml's raster. The ILC alone (mode = "feedforward")
// cannot answer it within the period it happens in (it corrects from the next one on), so
// over 30-50 ms after the step it still shows the whole +1 um (0.1: its learnt error and the
// noise of a 200-sample mean, 0.002 um); the PID has removed all but about e^(-ki t) of it
// (e^-3 to e^-5, 5 % to 0.7 %; measured 0.043 um) - below 0.1 um.
TEST(FeedbackLoop, LearningConfigurationsPidRejectsALoadStepWithinAPeriod) {
  const std::pair<std::string, std::string> load{"enabled = false                  # a load step",
                                                 "enabled = true                   # a load step"};
  const LoopRun ilc_only = run(config("scan-ilc.toml", {load, {"mode = \"both\"", "mode = \"feedforward\""}}), 4000);
  const LoopRun both = run(config("scan-ilc.toml", {load}), 4000);
  const Window before = window(both.traces, 2500, 3000), wi = window(ilc_only.traces, 3300, 3500),
               wb = window(both.traces, 3300, 3500);
  std::printf("[ info ] scan-ilc load step: mean error before %.4f, 30-50 ms after: ILC alone %.4f, with the PID %.4f\n",
              before.mean, wi.mean, wb.mean);
  EXPECT_NEAR(wi.mean, 1.0, 0.1);
  EXPECT_LT(std::fabs(wb.mean), 0.1);
  EXPECT_EQ(both.loop->faults(), 0u);
}

// With the PID's output added after the inverse (inject = "voltage") or driving the D/A alone
// (mode = "feedback"), the compensator's model follows the input actually applied: the trace's
// model output of sample i is the model (the static Section III-D parameters, run here
// independently) on the commands of samples 0..i-1.
TEST(FeedbackLoop, TheModelFollowsTheAppliedInputWhateverTheInjection) {
  for (const char* mode : {"both", "feedback"}) {
    FfctlConfig cfg = config("feedback.toml", {{"models/feedback-identified-creep.toml", "models/tan2009-sec3d.toml"},
                                               {"z_min_um = 0.668", "z_min_um = 0.594"},
                                               {"z_max_um = 15.652", "z_max_um = 15.29"},
                                               {"mode = \"both\"", std::string("mode = \"") + mode + "\""},
                                               {"inject = \"displacement\"", "inject = \"voltage\""},
                                               {"kp = 0.0667", "kp = 0.07"},
                                               {"output_min = -3.0", "output_min = -10.0"},
                                               {"output_max = 3.0", "output_max = 10.0"}});
    const LoopRun r = run(cfg, 3000);
    pihyst::PiModel<double> model;
    ASSERT_FALSE(model.configure(cfg.model.params()));
    ASSERT_GT(r.traces.size(), 2900u);
    double worst = 0, fb = 0;
    for (std::size_t i = 1; i < r.traces.size(); ++i) {
      if (r.traces[i - 1].flags & trace_stopping) break;  // the stop ramp does not step the compensator
      const double z = model.step(r.traces[i - 1].command_v);
      worst = std::max(worst, std::fabs(z - r.traces[i].model_um));
    }
    fb = std::fabs(r.loop->control_stats().feedback_output);
    EXPECT_LT(worst, 1e-9) << mode;  // the same arithmetic on the same inputs, up to summation order
    EXPECT_EQ(r.loop->faults(), 0u) << mode;
    EXPECT_GT(fb, 0.0) << mode;  // the PID did act
    EXPECT_LT(window(r.traces, 1250, 2500).rms, 0.5) << mode;  // and tracks (loosely: the PID alone is the worse)
  }
}

// A trajectory hand-over resets the learnt correction (the iterations count again from the
// switch); a fault holds learning (counted) and keeps the correction.
TEST(FeedbackLoop, IlcResetsOnATrajectoryChangeAndHoldsOnAFault) {
  FfctlConfig cfg = config("scan-ilc.toml");
  cfg.loop.max_samples = 50000;  // 100 periods
  // unpaced, the loop waits for the trace consumer: with the smallest ring it is never more
  // than ~1500 samples ahead, so the hand-over below lands long before the end
  cfg.loop.ring_capacity = 1024;
  SimPlant plant(cfg.sim);
  auto comp = make_compensator(cfg.model, cfg.method, false, cfg.model_path, 1.0 / cfg.loop.rate_hz);
  ControlLoop loop(cfg.loop, plant, *comp, Trajectory(cfg.trajectory));
  loop.start();
  TraceSample buf[512];
  bool submitted = false;
  std::int64_t switch_index = -1;
  for (;;) {
    const bool done = loop.finished();
    const std::size_t n = loop.traces().pop(buf, 512);
    for (std::size_t i = 0; i < n; ++i)
      if ((buf[i].flags & trace_trajectory_switch) && switch_index < 0) switch_index = buf[i].index;
    if (!submitted && loop.samples() >= 25000) submitted = loop.submit_trajectory(Trajectory(cfg.trajectory));
    if (done && n == 0) break;
    if (n == 0) std::this_thread::yield();
  }
  loop.wait();
  ASSERT_TRUE(submitted);
  ASSERT_GT(switch_index, 24999);
  // whole periods completed after the switch (the ILC counts a period at its last sample)
  const auto after = static_cast<std::uint64_t>((50000 - switch_index) / 500);
  EXPECT_LE(loop.control_stats().ilc_iterations, after);
  EXPECT_GE(loop.control_stats().ilc_iterations + 1, after);
  EXPECT_EQ(loop.control_stats().ilc_holds, 0u);

  FfctlConfig faulty = config("scan-ilc.toml");
  faulty.sim.fault.kind = FaultKind::nan_reading;
  faulty.sim.fault.start_s = 0.5;
  const LoopRun r = run(faulty, 8000);
  EXPECT_EQ(r.loop->control_stats().ilc_holds, 1u);
  EXPECT_EQ(r.loop->control_stats().ilc_state, pihyst::control::IlcState::held);
}

// The ILC period against the trajectory's, and ILC on a non-periodic trajectory.
TEST(FeedbackConfig, IlcPeriodMustMatchTheTrajectory) {
  try {
    (void)config("scan-ilc.toml", {{"period_samples = 500", "period_samples = 250"}});
    FAIL();
  } catch (const std::exception& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("ilc.period_samples = 250"), std::string::npos) << what;
    EXPECT_NE(what.find("500 samples"), std::string::npos) << what;
  }
  FfctlConfig cfg = config("feedback.toml");
  TrajectorySpec ramps;
  ramps.kind = TrajectoryKind::ramps;
  cfg.loop.control.ilc.enabled = true;
  cfg.loop.control.ilc.period_samples = 1250;
  EXPECT_NO_THROW(cfg.loop.control.validate_trajectory(cfg.trajectory, cfg.loop.rate_hz));
  EXPECT_THROW(cfg.loop.control.validate_trajectory(ramps, cfg.loop.rate_hz), ConfigError);
}

}  // namespace
