#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <new>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <pihyst/ffctl/ffctl_config.hpp>
#include <pihyst/runtime/loop.hpp>
#include <pihyst/io/model_file.hpp>
#include <pihyst/text/number_text.hpp>
#include <pihyst/tools/plan.hpp>
#include <pihyst/runtime/sim_plant.hpp>

#include "allocation_counter.hpp"

using pihyst::test::g_allocations;

using namespace pihyst::runtime;
using namespace pihyst::driver;
using namespace pihyst::ffctl;

namespace {

constexpr double kPeriod = 1e-4;

// The simulated plant, plus a record (preallocated) of what the loop wrote in each
// sample and of the amplifier output over each period.
class RecordingDriver final : public IoDriver {
 public:
  explicit RecordingDriver(SimPlantConfig c) : plant(std::move(c)), last_write(200000, NAN), amp_during(200000, NAN) {}
  void configure(double p) override { plant.configure(p); }
  void activate() override { plant.activate(); }
  void deactivate() override { plant.deactivate(); }
  IoStatus read(std::int64_t now, Reading& out) noexcept override {
    const IoStatus s = plant.read(now, out);
    const std::uint64_t i = plant.steps() - 1;  // this loop sample
    if (i < amp_during.size() && i > 0) amp_during[i - 1] = plant.amplifier_output_v();  // period after sample i-1
    return s;
  }
  IoStatus write(const Command& c) noexcept override {
    const IoStatus s = plant.write(c);
    const std::uint64_t i = plant.steps() - 1;
    if (i < last_write.size()) last_write[i] = c.volts;
    return s;
  }
  IoStatus disable_output() noexcept override { return plant.disable_output(); }
  OutputRange output_range() const noexcept override { return plant.output_range(); }
  const char* name() const noexcept override { return "recording-sim"; }

  SimPlant plant;
  std::vector<double> last_write, amp_during;
};

struct Rig {
  FfctlConfig cfg = embedded_default_config();
  std::unique_ptr<RecordingDriver> driver;
  std::unique_ptr<RtCompensator> comp;
  std::unique_ptr<ControlLoop> loop;
  // The paper's static Section III-D model instead of the default (identified,
  // rate-dependent) one: preview, the off-line plan, and set-points whose rate overflows.
  Rig& static_model() {
    cfg.model_path = PIHYST_SOURCE_DIR "/configs/models/tan2009-sec3d.toml";
    cfg.model = pihyst::io::load_model_file(cfg.model_path);
    cfg.trajectory.triangle.z_min_um = 0.594;  // its major loop
    cfg.trajectory.triangle.z_max_um = 15.29;
    return *this;
  }
  bool unvalidated_trajectory = false;  // fault injection: set-points no configuration can give
  void build() {
    driver = std::make_unique<RecordingDriver>(cfg.sim);
    comp = make_compensator(cfg.model, cfg.method, false, cfg.model_path, 1.0 / cfg.loop.rate_hz);  // as ffctl
    loop = std::make_unique<ControlLoop>(cfg.loop, *driver, *comp,
                                             unvalidated_trajectory ? Trajectory::without_validation(cfg.trajectory)
                                                                    : Trajectory(cfg.trajectory));
  }
  std::vector<TraceSample> run(std::uint64_t samples) {
    cfg.loop.max_samples = samples;
    build();
    loop->start();
    std::vector<TraceSample> out;
    out.reserve(samples + 1000);
    TraceSample buf[512];
    while (!loop->finished()) {
      const std::size_t n = loop->traces().pop(buf, 512);
      out.insert(out.end(), buf, buf + n);
      if (n == 0) std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    loop->wait();
    while (const std::size_t n = loop->traces().pop(buf, 512)) out.insert(out.end(), buf, buf + n);
    return out;
  }
};

// The real-time claim: after start, nothing on the loop allocates, including a
// trajectory hand-over, disarm/arm and a fault.
class LoopMethods : public ::testing::TestWithParam<pihyst::Method> {};
INSTANTIATE_TEST_SUITE_P(Methods, LoopMethods, ::testing::Values(pihyst::Method::singularity_free, pihyst::Method::preview),
                         [](const auto& i) { return i.param == pihyst::Method::preview ? "Preview" : "SingularityFree"; });

TEST_P(LoopMethods, RunningLoopAllocatesNothing) {
  Rig rig;
  if (GetParam() == pihyst::Method::preview) rig.static_model();  // the default model is rate-dependent
  ASSERT_EQ(rig.cfg.model.rate_dependent(), GetParam() != pihyst::Method::preview);
  rig.cfg.method = GetParam();
  rig.cfg.sim.fault.kind = FaultKind::nan_reading;
  rig.cfg.sim.fault.start_s = 0.9;
  rig.cfg.sim.fault.duration_s = 0.01;
  rig.cfg.loop.max_samples = 14000;
  rig.build();
  TrajectorySpec sines;
  sines.kind = TrajectoryKind::sines;
  sines.sines.offset_um = 7.0;
  sines.sines.amplitudes_um = {3.0, 1.0};
  sines.sines.frequencies_hz = {10.0, 27.0};
  Trajectory prebuilt(sines);
  rig.loop->start();
  auto wait_for = [&](std::uint64_t n) {
    while (rig.loop->samples() < n && !rig.loop->finished()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  };
  wait_for(2000);
  const long before = g_allocations.load();
  const bool accepted = rig.loop->submit_trajectory(std::move(prebuilt));
  wait_for(4000);
  rig.loop->disarm();
  wait_for(6000);
  rig.loop->arm();
  wait_for(12000);  // the fault comes at 0.9 s
  const long after = g_allocations.load();
  rig.loop->wait();
  EXPECT_TRUE(accepted);
  EXPECT_EQ(after - before, 0);
  EXPECT_GE(rig.loop->faults(), 1u);
  EXPECT_EQ(rig.loop->last_fault(), FaultCode::reading_not_finite);
}

struct FaultCase {
  FaultKind kind;
  double sensor_timeout_s;
  double late_by_s;
  FaultCode code;
  int detection_delay;  // samples after the first faulty sample
  bool output_disabled;
};

// Injected at 20 ms (loop sample 199 is the first faulty read): the fault is
// detected where the timeout says and the safe output goes out in that same sample.
TEST(ControlLoop, EachFaultReachesTheSafeOutputWithinOnePeriod) {
  const FaultCase cases[] = {
      {FaultKind::nan_reading, 0.0005, 0.0, FaultCode::reading_not_finite, 0, false},
      {FaultKind::driver_error, 0.0005, 0.0, FaultCode::read_error, 0, true},
      {FaultKind::stuck_dac, 0.0005, 0.0, FaultCode::dac_readback_mismatch, 0, true},
      {FaultKind::sensor_dropout, 0.0, 0.0, FaultCode::sensor_timeout, 0, false},
      // 0.5 ms time-out: the 6th missing reading is older than 5 periods
      {FaultKind::sensor_dropout, 0.0005, 0.0, FaultCode::sensor_timeout, 5, false},
      {FaultKind::late_samples, 0.0, 3 * kPeriod, FaultCode::sensor_timeout, 0, false},
  };
  for (const FaultCase& fc : cases) {
    SCOPED_TRACE(std::string(fault_kind_name(fc.kind)) + " timeout " + std::to_string(fc.sensor_timeout_s));
    Rig rig;
    rig.cfg.sim.fault.kind = fc.kind;
    rig.cfg.sim.fault.start_s = 0.02;
    rig.cfg.sim.fault.late_by_s = fc.late_by_s;
    rig.cfg.loop.safety.sensor_timeout_s = fc.sensor_timeout_s;
    rig.cfg.loop.safety.safe_output_v = 0.0;
    const auto trace = rig.run(600);
    const std::int64_t first_faulty = 199;
    std::int64_t d = -1;
    for (const auto& s : trace)
      if (s.flags & trace_fault_event) {
        d = s.index;
        break;
      }
    ASSERT_EQ(d, first_faulty + fc.detection_delay);
    ASSERT_EQ(rig.loop->stats().fault_events[0].code, fc.code);
    const auto& at = trace[static_cast<std::size_t>(d)];
    EXPECT_EQ(at.command_v, 0.0);
    EXPECT_NE(trace[static_cast<std::size_t>(d - 1)].command_v, 0.0);  // it was tracking
    EXPECT_TRUE(at.flags & trace_faulted);
    const auto di = static_cast<std::size_t>(d);
    if (fc.output_disabled) {
      EXPECT_TRUE(at.flags & trace_output_disabled);
      EXPECT_FALSE(rig.driver->plant.amplifier_enabled());
    } else {
      EXPECT_EQ(rig.driver->last_write[di], 0.0);  // written in the detecting sample
    }
    EXPECT_EQ(rig.driver->amp_during[di], 0.0);  // the amplifier is at 0 V for the next period
    for (std::size_t i = di; i < trace.size(); ++i) EXPECT_EQ(trace[i].command_v, 0.0) << i;  // latched
  }
}

// A set-point that overflows (2 x 1e308 x sin) faults the loop in the sample that
// would have used it. (TrajectorySpec::validate refuses amplitudes beyond 1e6 um, so the
// trajectory is injected unvalidated: this is the loop's own defence.)
TEST(ControlLoop, NonFiniteSetpointFaults) {
  Rig rig;
  rig.static_model();
  rig.unvalidated_trajectory = true;
  rig.cfg.trajectory = TrajectorySpec{};
  rig.cfg.trajectory.kind = TrajectoryKind::sines;
  rig.cfg.trajectory.sines.offset_um = 0.0;
  rig.cfg.trajectory.sines.amplitudes_um = {1e308, 1e308};
  rig.cfg.trajectory.sines.frequencies_hz = {5.0, 5.0};
  rig.cfg.loop.safety.safe_output_v = 1.0;
  std::int64_t expected = -1;
  for (int i = 0; i < 1000 && expected < 0; ++i) {
    const double t = (i + 1) * kPeriod;  // sample i computes the command for t_(i+1)
    const double z = 1e308 * std::sin(6.283185307179586 * 5 * t) + 1e308 * std::sin(6.283185307179586 * 5 * t);
    if (!std::isfinite(z)) expected = i;
  }
  ASSERT_GT(expected, 100);
  const auto trace = rig.run(600);
  std::int64_t d = -1;
  for (const auto& s : trace)
    if (s.flags & trace_fault_event) {
      d = s.index;
      break;
    }
  ASSERT_EQ(d, expected);
  EXPECT_EQ(rig.loop->stats().fault_events[0].code, FaultCode::setpoint_not_finite);
  EXPECT_EQ(trace[static_cast<std::size_t>(d)].command_v, 1.0);
  EXPECT_EQ(rig.driver->last_write[static_cast<std::size_t>(d)], 1.0);
}

// A compensator that answers with a non-finite command, or a finite command whose model
// output is not finite (a model that diverged), from sample `bad` on: the loop that drives it.
class DivergingCompensator final : public RtCompensator {
 public:
  DivergingCompensator(std::unique_ptr<RtCompensator> inner, std::int64_t bad, double x, double z)
      : inner_(std::move(inner)), bad_(bad), x_(x), z_(z) {}
  pihyst::StepResult<double> step(const pihyst::StepInput<double>& in) noexcept override {
    pihyst::StepResult<double> r = inner_->step(in);
    if (n_++ >= bad_) {
      r.x = x_;
      r.z_model = z_;
    }
    return r;
  }
  void reset() noexcept override { inner_->reset(); }
  std::size_t plays() const noexcept override { return inner_->plays(); }
  std::size_t dead_zones() const noexcept override { return inner_->dead_zones(); }
  pihyst::Method method() const noexcept override { return inner_->method(); }
  double input_min() const noexcept override { return inner_->input_min(); }
  double input_max() const noexcept override { return inner_->input_max(); }
  pihyst::PreviewStatus preview_status() const noexcept override { return inner_->preview_status(); }
  bool rate_dependent() const noexcept override { return inner_->rate_dependent(); }
  double rate() const noexcept override { return inner_->rate(); }

 private:
  std::unique_ptr<RtCompensator> inner_;
  std::int64_t bad_, n_ = 0;
  double x_, z_;
};

// The loop never writes a command that is not a finite number. A non-finite command (NaN, inf), or a finite one whose model output is NaN or
// inf, faults the loop to the safe output in the sample that produced it; every command
// written is finite.
TEST(ControlLoop, NonFiniteCompensatorOutputFaultsToTheSafeOutput) {
  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  struct Case {
    const char* name;
    double x, z;
  };
  for (const Case c : {Case{"x NaN", nan, 5.0}, Case{"x +inf", inf, 5.0}, Case{"x -inf", -inf, 5.0},
                       Case{"z_model NaN", 2.0, nan}, Case{"z_model inf", 2.0, inf}}) {
    SCOPED_TRACE(c.name);
    Rig rig;
    rig.cfg.loop.safety.safe_output_v = 1.0;
    rig.cfg.loop.max_samples = 400;
    rig.driver = std::make_unique<RecordingDriver>(rig.cfg.sim);
    const std::int64_t bad = 200;
    rig.comp = std::make_unique<DivergingCompensator>(
        make_compensator(rig.cfg.model, rig.cfg.method, false, rig.cfg.model_path, 1.0 / rig.cfg.loop.rate_hz), bad, c.x, c.z);
    rig.loop = std::make_unique<ControlLoop>(rig.cfg.loop, *rig.driver, *rig.comp, Trajectory(rig.cfg.trajectory));
    rig.loop->start();
    std::vector<TraceSample> trace;
    TraceSample buf[512];
    while (!rig.loop->finished()) {
      const std::size_t k = rig.loop->traces().pop(buf, 512);
      trace.insert(trace.end(), buf, buf + k);
      if (k == 0) std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    rig.loop->wait();
    while (const std::size_t k = rig.loop->traces().pop(buf, 512)) trace.insert(trace.end(), buf, buf + k);
    ASSERT_GT(trace.size(), static_cast<std::size_t>(bad));
    const LoopStats st = rig.loop->stats();
    ASSERT_GE(st.faults, 1u);
    EXPECT_EQ(st.fault_events[0].code, FaultCode::command_not_finite);
    EXPECT_EQ(st.fault_events[0].sample, bad);
    const auto b = static_cast<std::size_t>(bad);
    EXPECT_TRUE(trace[b].flags & trace_fault_event);
    EXPECT_GT(std::fabs(trace[b - 1].command_v - 1.0), 0.1);  // it was driving elsewhere
    EXPECT_EQ(trace[b].command_v, 1.0);                       // the safe output in that sample
    for (std::size_t i = 0; i < rig.driver->last_write.size() && i < trace.size(); ++i) {
      EXPECT_TRUE(std::isfinite(rig.driver->last_write[i])) << "sample " << i << " wrote " << rig.driver->last_write[i];
      if (i >= b) {
        EXPECT_EQ(rig.driver->last_write[i], 1.0) << i;
      }
    }
  }
}

// A stop request ramps at safety.ramp_rate_v_per_s to the safe output, then ends.
TEST(ControlLoop, StopRampsToTheSafeOutput) {
  Rig rig;
  rig.cfg.loop.safety.ramp_rate_v_per_s = 200.0;  // 0.02 V per sample
  // stop at 31 ms, near the top of the triangle (x ~ 5 V)
  const auto trace = rig.run(310);
  ASSERT_GT(trace.size(), 310u);
  EXPECT_EQ(rig.loop->state(), LoopState::stopped);
  const double start = trace[309].command_v;
  ASSERT_GT(start, 1.0);
  for (std::size_t i = 310; i < trace.size(); ++i) {
    EXPECT_TRUE(trace[i].flags & trace_stopping) << i;
    const double expect = std::max(0.0, start - 0.02 * static_cast<double>(i - 309));
    EXPECT_NEAR(trace[i].command_v, expect, 1e-9) << i;
  }
  EXPECT_EQ(trace.back().command_v, 0.0);
  EXPECT_EQ(trace.size(), 310u + static_cast<std::size_t>(std::ceil(start / 0.02 - 1e-9)));
  EXPECT_EQ(rig.loop->samples(), trace.size());
  EXPECT_EQ(rig.loop->trace_dropped(), 0u);
}

TEST(ControlLoop, TrajectoryHandOverIsDoubleBuffered) {
  Rig rig;
  rig.cfg.loop.start_armed = false;  // disarmed: holds the safe output
  rig.build();
  TrajectorySpec s = rig.cfg.trajectory;
  EXPECT_TRUE(rig.loop->submit_trajectory(Trajectory(s)));
  EXPECT_TRUE(rig.loop->trajectory_pending());
  EXPECT_FALSE(rig.loop->submit_trajectory(Trajectory(s)));  // the loop has not taken the first yet
  rig.loop->start();
  while (rig.loop->trajectory_pending()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  EXPECT_TRUE(rig.loop->submit_trajectory(Trajectory(s)));
  rig.loop->request_stop();
  rig.loop->wait();
  EXPECT_EQ(rig.loop->state(), LoopState::stopped);
}

// On a plant that is the compensator's model (rate-independent, noiseless, fine
// sensor), the loop's measured tracking error is the error the offline planner
// (pihyst plan, pihyst::tools::plan_trajectory) predicts for the same set-points, to the D/A's
// quantisation: 16 bits over 10 V, times a slope below 2 um/V, is 1.5e-4 um.
TEST_P(LoopMethods, MatchesTheOfflinePlanOnTheModelPlant) {
  Rig rig;
  rig.static_model();
  rig.cfg.method = GetParam();
  rig.cfg.sim.weight_alpha = rig.cfg.model.play_weights;
  rig.cfg.sim.weight_beta.assign(rig.cfg.sim.weight_alpha.size(), 0.0);
  rig.cfg.sim.sensor_noise_um = 0.0;
  rig.cfg.sim.sensor_resolution_um = 1e-6;
  rig.cfg.sim.adc_bits = 24;
  const std::size_t n = 2500;  // 0.25 s: two periods of the 8 Hz triangle
  const auto trace = rig.run(n);
  Trajectory traj(rig.cfg.trajectory);
  std::vector<double> z;
  // the plan sees past the run's end, as the loop's trajectory preview does
  for (std::size_t i = 0; i < n + 1000; ++i) z.push_back(traj.at(static_cast<double>(i) * kPeriod).z_um);
  const pihyst::tools::PlanResult plan = pihyst::tools::plan_trajectory(rig.cfg.model, rig.cfg.method, z, "test");
  double worst = 0;
  for (std::size_t i = 1; i < n; ++i) {
    ASSERT_EQ(trace[i].index, static_cast<std::int64_t>(i));
    ASSERT_TRUE(trace[i].flags & trace_tracking) << i;
    EXPECT_NEAR(trace[i].desired_um, z[i], 1e-12) << i;
    worst = std::max(worst, std::fabs(trace[i].error_um - plan.error[i]));
  }
  EXPECT_LT(worst, 1e-3);
  if (GetParam() == pihyst::Method::singularity_free)
    EXPECT_GT(plan.max_error, 0.1);  // the comparison is not trivial: the plan itself has errors
  else
    EXPECT_LT(plan.max_error, 0.05);  // preview: exact but for a sample per reversal (math.md §4)
}

// The slew limit goes into the compensator, so its model follows the command actually
// written: the model output the trace reports for each period is the static model
// driven by the written commands (an independent PiModel run over them), to rounding.
// Were the loop to clamp after the compensator, the two would part at the first
// limited sample (by up to the model's slope times the clipped step).
TEST(ControlLoop, SlewLimitedCommandsKeepTheModelInStep) {
  Rig rig;
  rig.static_model();
  rig.cfg.loop.safety.slew_rate_v_per_s = 120.0;  // below the 8 Hz triangle's ~150 V/s
  const std::size_t n = 2500;
  const auto trace = rig.run(n);
  pihyst::PiModel<double> model;
  const pihyst::io::ModelFile& m = rig.cfg.model;
  ASSERT_FALSE(model.configure(m.params()));
  std::size_t limited = 0;
  double worst = 0;
  for (std::size_t i = 0; i + 1 < n; ++i) {
    ASSERT_EQ(trace[i].index, static_cast<std::int64_t>(i));
    if (trace[i].flags & trace_slew_limited) ++limited;
    const double z = model.step(trace[i].command_v);  // the output over the period after sample i
    worst = std::max(worst, std::fabs(trace[i + 1].model_um - z));
    ASSERT_LE(std::fabs(trace[i + 1].command_v - trace[i].command_v), 120.0 * kPeriod * (1 + 1e-12)) << i;
  }
  EXPECT_GT(limited, 200u);
  EXPECT_LT(worst, 1e-9);
}

// The default model is ill-conditioned at the 8 Hz triangle's rate (S_0 < 0): classical
// keeps the last invertible weights (rate 0's) and says so in every such sample, while
// the singularity-free method inverts every sample's own weights.
TEST(ControlLoop, ClassicalOnTheRateModelCountsHeldWeights) {
  Rig classical, sf;
  classical.cfg.method = pihyst::Method::classical;
  (void)classical.run(5000);
  (void)sf.run(5000);
  const LoopStats c = classical.loop->stats(), s = sf.loop->stats();
  EXPECT_GT(c.weights_held, 4000u);
  EXPECT_EQ(s.weights_held, 0u);
  EXPECT_EQ(c.faults, 0u);
}

// A driver whose every 10th reading answers an older command (a device that was late):
// the loop keeps it in the trace but not in the tracking statistics.
class LaggingDriver final : public IoDriver {
 public:
  explicit LaggingDriver(SimPlantConfig c) : plant(std::move(c)) {}
  void configure(double p) override { plant.configure(p); }
  void activate() override { plant.activate(); }
  void deactivate() override { plant.deactivate(); }
  IoStatus read(std::int64_t now, Reading& out) noexcept override {
    const IoStatus s = plant.read(now, out);
    if (++reads % 10 == 0) out.flags |= reading_before_last_command;
    return s;
  }
  IoStatus write(const Command& c) noexcept override { return plant.write(c); }
  IoStatus disable_output() noexcept override { return plant.disable_output(); }
  OutputRange output_range() const noexcept override { return plant.output_range(); }
  const char* name() const noexcept override { return "lagging-sim"; }
  SimPlant plant;
  std::uint64_t reads = 0;
};

TEST(ControlLoop, ReadingsThatLagTheCommandAreNotTracking) {
  FfctlConfig cfg = embedded_default_config();
  cfg.loop.max_samples = 2000;
  cfg.loop.paced = false;
  LaggingDriver driver(cfg.sim);
  auto comp = make_compensator(cfg.model, cfg.method, false, cfg.model_path, kPeriod);
  ControlLoop loop(cfg.loop, driver, *comp, Trajectory(cfg.trajectory));
  loop.start();
  std::vector<TraceSample> out;
  TraceSample buf[256];
  for (;;) {
    const bool done = loop.finished();
    const std::size_t n = loop.traces().pop(buf, 256);
    out.insert(out.end(), buf, buf + n);
    if (done && n == 0) break;
    if (n == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  loop.wait();
  std::size_t lagging = 0, tracking = 0;
  for (const TraceSample& t : out) {
    if (t.flags & trace_reading_lags) {
      ++lagging;
      EXPECT_FALSE(t.flags & trace_tracking) << t.index;
      EXPECT_TRUE(std::isfinite(t.measured_um)) << t.index;  // still in the trace
    }
    if (t.flags & trace_tracking) ++tracking;
  }
  EXPECT_EQ(lagging, out.size() / 10);
  EXPECT_EQ(loop.stats().tracking_samples, tracking);
  EXPECT_GT(tracking, 1700u);
}

// On the default (rate-dependent, noisy) plant the preview inverse removes the
// falling-branch offset Table I leaves on a triangle in z: a property, not a number.
TEST(ControlLoop, PreviewTracksTheTriangleBetterThanTableOne) {
  Rig a, b;
  a.static_model();
  b.static_model();
  b.cfg.method = pihyst::Method::preview;
  (void)a.run(2500);
  (void)b.run(2500);
  const LoopStats sa = a.loop->stats(), sb = b.loop->stats();
  EXPECT_LT(sb.rmse_um, 0.5 * sa.rmse_um) << sa.rmse_um << " vs " << sb.rmse_um;
  EXPECT_EQ(sb.faults, 0u);
}

// In the loop: preview on a static model with creep (the Section III-D
// plant, creep on every play threshold, u_ji = 0.01 w_j for tau = 10 ms ... 10 s, about 4 %)
// tracks in the loop: the compensator's model (which follows the commands written, D/A
// rounding included) gives every set-point exactly but at most one sample per reversal, no
// sample reaches the slew limit and no command jumps more than the off-line plan's (before
// the fix the D/A command chattered at the slew limit), no fault; on a triangle and on ramps.
TEST(ControlLoop, PreviewWithCreepTracks) {
  std::string creep = "\n[creep]\nthresholds = [0.0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.2, 1.6, 2.4, 3.2, 4.0, 5.0]\n"
                      "time_constants = [0.01, 0.1, 1.0, 10.0]\nweights = [";
  const double w[] = {-1.6030, 2.1478, 4.3923, -3.2764, 0.7664, 0.1845, 0.2283, 0.3222, 0.3515, 0.2176, 0.1358, -0.3989};
  for (std::size_t j = 0; j < 12; ++j)
    for (int i = 0; i < 4; ++i) creep += (j + i ? ", " : "") + pihyst::text::number_text(0.01 * w[j]);
  creep += "]\n";
  const std::string sec3d_path = PIHYST_SOURCE_DIR "/configs/models/tan2009-sec3d.toml";
  std::string sec3d;
  {
    std::FILE* f = std::fopen(sec3d_path.c_str(), "rb");
    ASSERT_NE(f, nullptr);
    char buf[4096];
    for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, f)) > 0;) sec3d.append(buf, n);
    std::fclose(f);
  }
  for (TrajectoryKind kind : {TrajectoryKind::triangle, TrajectoryKind::ramps}) {
    SCOPED_TRACE(kind == TrajectoryKind::triangle ? "triangle" : "ramps");
    Rig rig;
    rig.static_model();
    rig.cfg.model = pihyst::io::parse_model(sec3d + creep, "sec3d-creep");
    ASSERT_TRUE(rig.cfg.model.has_creep());
    rig.cfg.method = pihyst::Method::preview;
    rig.cfg.trajectory.kind = kind;
    rig.cfg.trajectory.triangle.z_min_um = 1.5;
    rig.cfg.trajectory.triangle.z_max_um = 14.0;
    rig.cfg.trajectory.ramps.z_min_um = 1.5;
    rig.cfg.trajectory.ramps.z_max_um = 14.0;
    const std::size_t n = 5000;  // 0.5 s: four periods of the 8 Hz triangle
    const auto trace = rig.run(n);
    ASSERT_GE(trace.size(), n);
    EXPECT_EQ(rig.loop->stats().faults, 0u);
    Trajectory traj(rig.cfg.trajectory);
    std::vector<double> z;
    for (std::size_t i = 0; i < n + 2000; ++i) z.push_back(traj.at(static_cast<double>(i) * kPeriod).z_um);
    const pihyst::tools::PlanResult plan =
        pihyst::tools::plan_trajectory(rig.cfg.model, rig.cfg.method, z, "test", {}, kPeriod);
    // the desired's own turns in the run (the inexact sample comes a few samples before its
    // turn: one just past the run's end counts), and its largest step between samples
    std::size_t turns = 0;
    double z_step = 0;
    for (std::size_t i = 1; i < n + 10; ++i) {
      if ((z[i] - z[i - 1]) * (z[i + 1] - z[i]) < 0) ++turns;
      z_step = std::max(z_step, std::fabs(z[i + 1] - z[i]));
    }
    ASSERT_GT(turns, 3u);
    // Sample i writes the command for i + 1; from sample 2 on (sample 1 still rises from the
    // safe output: the virgin start, math.md §4.4) the compensator's model, which follows
    // the commands written, gives the desired exactly but at most one sample per turn, and
    // that one within a set-point step.
    const double lsb = 10.0 / 65535;  // the simulated D/A: 16 bits over 0..10 V
    std::size_t slew = 0, inexact = 0;
    double worst_model = 0, loop_jump = 0, plan_jump = 0;
    for (std::size_t i = 1; i < n; ++i) {
      ASSERT_TRUE(trace[i].flags & trace_tracking) << i;
      EXPECT_NEAR(trace[i].desired_um, z[i], 1e-12) << i;
      if (trace[i].flags & trace_slew_limited) ++slew;
      if (i >= 2) {
        const double e = std::fabs(trace[i].model_um - trace[i].desired_um);
        if (e > 1e-9 * 12.5) ++inexact;
        worst_model = std::max(worst_model, e);
        loop_jump = std::max(loop_jump, std::fabs(trace[i].command_v - trace[i - 1].command_v));
        plan_jump = std::max(plan_jump, std::fabs(plan.x[i + 1] - plan.x[i]));
      }
    }
    EXPECT_EQ(slew, 0u);
    EXPECT_LE(inexact, turns) << "turns " << turns;
    EXPECT_LT(worst_model, z_step);
    // no chatter: the loop's largest command step is the plan's, to the D/A's rounding
    EXPECT_LE(loop_jump, plan_jump + 2 * lsb);
    // the off-line plan of the same model: exact but a sample per reversal, below a step
    std::size_t plan_inexact = 0;
    double plan_worst = 0;
    for (std::size_t i = 1; i < n; ++i) {
      if (std::fabs(plan.error[i]) > 1e-9 * 12.5) ++plan_inexact;
      plan_worst = std::max(plan_worst, std::fabs(plan.error[i]));
    }
    EXPECT_LE(plan_inexact, turns + 1);  // + the start
    EXPECT_LT(plan_worst, z_step);
    EXPECT_LT(plan.rms_error, 5e-3);  // 5.9 um rms before the fix
  }
}

TEST(ControlLoop, RefusesBadLoopConfig) {
  Rig rig;
  rig.cfg.loop.safety.safe_output_v = 11.0;
  try {
    rig.build();
    ADD_FAILURE() << "accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "safety.safe_output_v = 11: must lie in [safety.output_min_v, safety.output_max_v]");
  }
}

// Off-line runs (LoopConfig::paced = false): simulated time, and a full ring waits for
// its consumer, so a slow consumer loses nothing and a seed gives the same run.
TEST(ControlLoop, UnpacedRunIsDeterministicAndLosesNothing) {
  auto run = [](int consumer_sleep_ms) {
    Rig rig;
    rig.cfg.loop.paced = false;
    rig.cfg.loop.ring_capacity = 1024;
    rig.cfg.loop.max_samples = 20000;  // 2 s of plant time
    rig.build();
    rig.loop->start();
    std::vector<TraceSample> out;
    TraceSample buf[256];
    for (;;) {
      const bool done = rig.loop->finished();
      const std::size_t n = rig.loop->traces().pop(buf, 256);
      out.insert(out.end(), buf, buf + n);
      if (done && n == 0) break;
      if (n == 0 || consumer_sleep_ms) std::this_thread::sleep_for(std::chrono::milliseconds(consumer_sleep_ms));
    }
    rig.loop->wait();
    EXPECT_EQ(rig.loop->trace_dropped(), 0u);
    EXPECT_EQ(rig.loop->stats().samples, out.size());
    return out;
  };
  const auto a = run(0), b = run(1);  // b's consumer is slow: the loop waits, drops nothing
  ASSERT_EQ(a.size(), b.size());
  ASSERT_GT(a.size(), 20000u);  // plus the stop ramp
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].index, static_cast<std::int64_t>(i));
    ASSERT_EQ(a[i].command_v, b[i].command_v) << i;
    ASSERT_EQ(a[i].measured_um, b[i].measured_um) << i;
  }
}

// A driver that stalls once, for `stall` periods, in the read of sample `at`.
class StallingDriver final : public IoDriver {
 public:
  StallingDriver(SimPlantConfig c, std::uint64_t at, double stall_s) : plant_(std::move(c)), at_(at), stall_s_(stall_s) {}
  void configure(double p) override { plant_.configure(p); }
  void activate() override { plant_.activate(); }
  void deactivate() override { plant_.deactivate(); }
  IoStatus read(std::int64_t now, Reading& out) noexcept override {
    if (reads_++ == at_) {
      const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(stall_s_);
      while (std::chrono::steady_clock::now() < until) {
      }
    }
    return plant_.read(now, out);
  }
  IoStatus write(const Command& c) noexcept override { return plant_.write(c); }
  IoStatus disable_output() noexcept override { return plant_.disable_output(); }
  OutputRange output_range() const noexcept override { return plant_.output_range(); }
  const char* name() const noexcept override { return "stalling-sim"; }

 private:
  SimPlant plant_;
  std::uint64_t at_, reads_ = 0;
  double stall_s_;
};

// After a sample that ends k periods late: catch-up runs every index back to back;
// skip realigns to the clock, and the skipped periods show as a gap in the indices,
// counted in skipped_periods and flagged on the next sample.
TEST(ControlLoop, OverrunPolicies) {
  for (OverrunPolicy policy : {OverrunPolicy::catch_up, OverrunPolicy::skip}) {
    FfctlConfig cfg = embedded_default_config();
    cfg.loop.overrun_policy = policy;
    cfg.loop.max_samples = 3000;
    cfg.loop.safety.sensor_timeout_s = 1.0;  // the stall is not a sensor fault here
    StallingDriver driver(cfg.sim, 500, 5.5 * kPeriod);
    auto comp = make_compensator(cfg.model, cfg.method, false, cfg.model_path);
    ControlLoop loop(cfg.loop, driver, *comp, Trajectory(cfg.trajectory));
    loop.start();
    std::vector<TraceSample> out;
    TraceSample buf[512];
    while (!loop.finished()) {
      const std::size_t n = loop.traces().pop(buf, 512);
      out.insert(out.end(), buf, buf + n);
      if (n == 0) std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    loop.wait();
    while (const std::size_t n = loop.traces().pop(buf, 512)) out.insert(out.end(), buf, buf + n);
    const LoopStats st = loop.stats();
    EXPECT_GE(st.overruns, 1u) << overrun_policy_name(policy);
    std::uint64_t gaps = 0;
    for (std::size_t i = 1; i < out.size(); ++i) {
      const std::int64_t step = out[i].index - out[i - 1].index;
      ASSERT_GE(step, 1);
      if (step > 1) {
        gaps += static_cast<std::uint64_t>(step - 1);
        EXPECT_TRUE(out[i].flags & trace_periods_skipped) << i;
      }
      // the nominal time follows the index: set-points stay on the clock's schedule
      ASSERT_EQ(out[i].t_ns - out[i - 1].t_ns, step * static_cast<std::int64_t>(std::llround(kPeriod * 1e9)));
    }
    // Every paced sample is counted once: as a wake-up or, when its deadline had passed
    // before the loop slept (catching up after an overrun), in catch_up.
    EXPECT_EQ(loop.latency().total() + st.catch_up_samples, st.samples) << overrun_policy_name(policy);
    if (policy == OverrunPolicy::catch_up) {
      EXPECT_EQ(gaps, 0u);
      EXPECT_EQ(st.skipped_periods, 0u);
      // the 5.5-period stall leaves at least 5 deadlines behind the clock
      EXPECT_GE(st.catch_up_samples, 5u);
      EXPECT_GE(st.catch_up_max_us, 0.0);
    } else {
      EXPECT_GE(st.skipped_periods, 5u);  // the stall alone (a noisy machine may add more)
      EXPECT_EQ(gaps, st.skipped_periods);
      EXPECT_EQ(st.catch_up_samples, 0u);  // skip realigns to a deadline still ahead
    }
  }
}

// loop.cpu_dma_latency_us: unset means 0 with realtime and off without; -1 is off.
TEST(LoopConfig, CpuDmaLatencyDefaultFollowsRealtime) {
  LoopConfig c;
  EXPECT_EQ(c.effective_cpu_dma_latency_us(), -1);
  c.realtime = true;
  EXPECT_EQ(c.effective_cpu_dma_latency_us(), 0);
  c.cpu_dma_latency_us = -1;
  EXPECT_EQ(c.effective_cpu_dma_latency_us(), -1);
  c.cpu_dma_latency_us = 20;
  c.realtime = false;
  EXPECT_EQ(c.effective_cpu_dma_latency_us(), 20);
}

}  // namespace

namespace {

// A stop ends within safety.max_stop_s of loop time, at the safe output; a second stop
// request (ffctl: a second SIGINT/SIGTERM) ends the ramp at once. Which comes first, the
// ramp's end or the second request, is a race: both outcomes are checked, neither assumed.
TEST(ControlLoop, SecondStopRequestEndsTheRampAtTheSafeOutput) {
  Rig rig;
  rig.cfg.loop.safety.ramp_rate_v_per_s = 10.0;  // 0.001 V per sample: ~0.5 s from 5 V
  rig.cfg.loop.safety.max_stop_s = 1.0;          // 10 V/s x 1 s covers [0, 10] V
  rig.cfg.loop.max_samples = 310;                // stop near the top of the triangle
  rig.build();
  rig.loop->start();
  std::vector<TraceSample> out;
  TraceSample buf[512];
  bool second_sent = false;
  while (!rig.loop->finished()) {
    const std::size_t n = rig.loop->traces().pop(buf, 512);
    out.insert(out.end(), buf, buf + n);
    if (!second_sent && rig.loop->samples() > 400) {
      rig.loop->request_stop_now();
      second_sent = true;
    }
    if (n == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  rig.loop->wait();
  while (const std::size_t n = rig.loop->traces().pop(buf, 512)) out.insert(out.end(), buf, buf + n);
  const LoopStats st = rig.loop->stats();
  ASSERT_GT(out.size(), 310u);
  EXPECT_EQ(out.back().command_v, 0.0);  // the safe output, whichever way the stop ended
  EXPECT_LE(static_cast<double>(st.stop_samples) * rig.loop->period_s(), 1.0 + 1e-9);
  ASSERT_TRUE(st.stop_end == StopEnd::second_request || st.stop_end == StopEnd::ramp) << stop_end_name(st.stop_end);
  if (st.stop_end == StopEnd::second_request) {
    EXPECT_TRUE(out.back().flags & trace_stop_cut);
    EXPECT_GT(out[out.size() - 2].command_v, 0.001);  // cut, not ramped: the step before was not at the safe output
  } else {
    EXPECT_FALSE(out.back().flags & trace_stop_cut);
    EXPECT_LE(out[out.size() - 2].command_v, 0.001 + 1e-12);
  }
}

// The stop ramp must be able to reach the safe output from anywhere in the output range
// within safety.max_stop_s; max_stop_s itself is bounded.
TEST(LoopConfig, RefusesARampThatCannotStopWithinMaxStopS) {
  const OutputRange range{0.0, 10.0};
  auto error_of = [&](double ramp, double max_stop, double safe = 0.0) {
    LoopConfig c;
    c.safety.ramp_rate_v_per_s = ramp;
    c.safety.max_stop_s = max_stop;
    c.safety.safe_output_v = safe;
    try {
      c.validate(range);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(error_of(100.0, 1.0), "");
  EXPECT_EQ(error_of(10.0, 1.0), "");  // exactly the full range in 1 s
  EXPECT_EQ(error_of(1e-300, 1.0),
            "safety.ramp_rate_v_per_s = 1e-300: cannot ramp to safety.safe_output_v = 0 V from the far end of [0, 10] V "
            "within safety.max_stop_s = 1 s (needs >= 10 V/s)");
  EXPECT_NE(error_of(0.01, 60.0).find("needs >= 0.1666666667 V/s"), std::string::npos);
  // from a safe output in the middle, half the range is the far end
  EXPECT_EQ(error_of(5.0, 1.0, 5.0), "");
  EXPECT_EQ(error_of(0.0, 1.0), "safety.ramp_rate_v_per_s = 0: must be finite, > 0 and <= safety.slew_rate_v_per_s");
  for (double bad : {0.0, -1.0, 61.0, std::nan(""), HUGE_VAL})
    EXPECT_EQ(error_of(100.0, bad).rfind("safety.max_stop_s = ", 0), 0u) << bad;
  EXPECT_NE(error_of(10000.0, 1e-5).find("must be at least one loop period (0.0001 s at loop.rate_hz = 10000)"),
            std::string::npos)
      << error_of(10000.0, 1e-5);
}

// Hold drift on a step trajectory: a load disturbance of 12 sensor quanta (0.96 um, so
// that the quantisation bias is the same before and after it) in the middle of the
// second hold is that hold's drift; the first hold has none. The feed-forward loop on
// the plant without creep holds the error constant in a hold; what is left is the mean
// of 100 noisy readings per window (sigma 0.0306 um / 10 per window, 0.0043 um for the
// difference): 0.02 um is 4.6 sigma.
TEST(Loop, StepTrajectoryReportsTheHoldDrift) {
  Rig rig;
  rig.cfg.trajectory = {};
  rig.cfg.trajectory.kind = TrajectoryKind::steps;
  rig.cfg.trajectory.steps.levels_um = {5.0, 8.0, 8.5};
  rig.cfg.trajectory.steps.holds_s = {0.2, 0.3, 0.02};  // the last too short for a drift
  rig.cfg.sim.disturbance = {true, 0.35, 0.96};
  rig.run(5300);
  const LoopStats st = rig.loop->stats();
  ASSERT_EQ(st.holds, 3u);
  EXPECT_NEAR(st.hold_drift_um[0], 0.0, 0.02);
  EXPECT_NEAR(st.hold_drift_um[1], 0.96, 0.02);
  EXPECT_TRUE(std::isnan(st.hold_drift_um[2]));
}

}  // namespace
