// One axis's pipeline on its own (axis_pipeline.hpp), driven sample by sample as the shell
// drives it, with a linear stand-in for the compensator (x = z / 2 um/V) and a static plant
// (position = gain x the last command), so every number is worked out by hand here:
// the triangle 0 -> 8 um at 10 Hz rises 160 um/s, 0.16 um per 1 ms sample.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include <pihyst/runtime/axis_pipeline.hpp>

#include "allocation_counter.hpp"

namespace {

using namespace pihyst::runtime;
using pihyst::Method;
using pihyst::StepInput;
using pihyst::StepResult;

constexpr double kRate = 1000.0, kPeriod = 1e-3;

// z = 2 um/V x (the model the pipeline inverts); `poison`: answers NaN (a diverged model).
class LinearComp final : public RtCompensator {
 public:
  StepResult<double> step(const StepInput<double>& in) noexcept override {
    StepResult<double> r;
    if (!std::isfinite(in.z)) {
      r.flags = pihyst::step_rejected;
      return r;
    }
    const double lo = std::max(in.lo, 0.0), hi = std::min(in.hi, 10.0);
    double x = in.z / 2.0 + in.x_offset;
    r.x_request = x;
    if (x < lo) x = lo, r.flags |= pihyst::step_clamped_low;
    if (x > hi) x = hi, r.flags |= pihyst::step_clamped_high;
    r.x = poison ? std::numeric_limits<double>::quiet_NaN() : x;
    r.z_model = 2.0 * x;
    return r;
  }
  void reset() noexcept override { ++resets; }
  std::size_t plays() const noexcept override { return 1; }
  std::size_t dead_zones() const noexcept override { return 1; }
  Method method() const noexcept override { return Method::singularity_free; }
  double input_min() const noexcept override { return 0.0; }
  double input_max() const noexcept override { return 10.0; }
  pihyst::PreviewStatus preview_status() const noexcept override { return {}; }
  bool rate_dependent() const noexcept override { return false; }
  double rate() const noexcept override { return 0.0; }
  bool poison = false;
  int resets = 0;
};

TrajectorySpec triangle(double turnaround = 0.0) {
  TrajectorySpec s;
  s.kind = TrajectoryKind::triangle;
  s.triangle.frequency_hz = 10.0;
  s.triangle.z_min_um = 0.0;
  s.triangle.z_max_um = 8.0;
  s.triangle.turnaround = turnaround;
  return s;
}

SafetyConfig safety(double slew = 1e6, double ramp = 100.0, double safe = 0.0) {
  SafetyConfig c;
  c.safe_output_v = safe;
  c.output_min_v = 0.0;
  c.output_max_v = 10.0;
  c.slew_rate_v_per_s = slew;
  c.ramp_rate_v_per_s = ramp;
  return c;
}

// The shell's part, minus the thread and the driver: the reading is plant_gain x the
// command written last sample; a fault the axis raises latches the state.
struct Harness {
  Harness(const ControlConfig& cc, const SafetyConfig& sc, TrajectorySpec spec, double plant_gain = 2.0)
      : traj(spec), pipe(cc, sc, kRate, kPeriod, comp), gain(plant_gain) {
    pipe.begin();
  }
  AxisCommand step(LoopState state, bool stop_cut_due = false) {
    AxisSample in;
    in.index = index;
    in.state = state;
    in.measured_um = gain * pipe.last_command_v();
    in.stop_cut_due = stop_cut_due;
    AxisCommand out = pipe.command(in, traj);
    const LoopState end = out.fault != FaultCode::none ? LoopState::faulted : state;
    pipe.record(in, end, out.command_v, traj, out);
    ++index;
    return out;
  }
  LinearComp comp;
  Trajectory traj;
  AxisPipeline pipe;
  double gain;
  std::int64_t index = 0;
};

TEST(AxisPipeline, FeedforwardCommandsTheNextSetpointThroughTheInverse) {
  Harness h(ControlConfig{}, safety(), triangle());
  for (int i = 0; i < 45; ++i) {
    const AxisCommand c = h.step(LoopState::running);
    EXPECT_NEAR(c.desired_um, 0.16 * i, 1e-12) << i;          // z(i T)
    EXPECT_NEAR(c.command_v, 0.16 * (i + 1) / 2.0, 1e-12) << i;  // z((i + 1) T) / 2
    if (i > 0) {
      EXPECT_NEAR(c.model_um, 0.16 * i, 1e-12) << i;  // the model of the last command
      EXPECT_NEAR(c.error_um, 0.0, 1e-12) << i;      // the exact plant answers it exactly
      EXPECT_TRUE(c.flags & trace_tracking) << i;
    } else {
      EXPECT_FALSE(c.flags & trace_tracking) << "the first reading answers no running command";
    }
    EXPECT_EQ(c.fault, FaultCode::none);
  }
  const AxisStats s = h.pipe.stats();
  EXPECT_EQ(s.tracking_samples, 44u);
  EXPECT_NEAR(s.rmse_um, 0.0, 1e-12);
  EXPECT_EQ(s.slew_limited, 0u);
}

TEST(AxisPipeline, PlantGainErrorShowsAsTrackingError) {
  Harness h(ControlConfig{}, safety(), triangle(), 1.5);  // the plant gives 1.5 um/V, not 2
  double sum_sq = 0;
  int n = 0;
  for (int i = 0; i < 45; ++i) {
    const AxisCommand c = h.step(LoopState::running);
    if (i == 0) continue;
    // reading 1.5 x (0.16 i / 2) against 0.16 i: -0.04 i
    EXPECT_NEAR(c.error_um, -0.04 * i, 1e-12) << i;
    sum_sq += 0.04 * i * 0.04 * i;
    ++n;
  }
  EXPECT_NEAR(h.pipe.stats().rmse_um, std::sqrt(sum_sq / n), 1e-12);
  EXPECT_NEAR(h.pipe.stats().max_error_um, 0.04 * 44, 1e-12);
}

TEST(AxisPipeline, SlewLimitHoldsTheCommandToRateTimesPeriod) {
  // 20 V/s at 1 kHz: 0.02 V a sample, below the 0.08 V a sample the set-points ask for
  Harness h(ControlConfig{}, safety(20.0, 20.0), triangle());
  for (int i = 0; i < 30; ++i) {
    const AxisCommand c = h.step(LoopState::running);
    EXPECT_NEAR(c.command_v, 0.02 * (i + 1), 1e-12) << i;
    EXPECT_TRUE(c.flags & trace_slew_limited) << i;
    EXPECT_FALSE(c.flags & (trace_clamped_low | trace_clamped_high)) << i;
  }
  EXPECT_EQ(h.pipe.stats().slew_limited, 30u);
}

TEST(AxisPipeline, StopRampsFromTheLastCommandToItsSafeOutput) {
  // 40 running samples end at 0.08 x 40 = 3.2 V; at 70 V/s (0.07 V a sample) the ramp to a
  // safe output of 0.5 V takes ceil(2.7 / 0.07) = ceil(38.57) = 39 samples.
  Harness h(ControlConfig{}, safety(1e6, 70.0, 0.5), triangle());
  for (int i = 0; i < 40; ++i) h.step(LoopState::running);
  ASSERT_NEAR(h.pipe.last_command_v(), 3.2, 1e-12);
  int n = 0;
  AxisCommand c;
  do {
    c = h.step(LoopState::stopping);
    ++n;
    if (!c.reached_safe) {
      EXPECT_NEAR(c.command_v, 3.2 - 0.07 * n, 1e-9) << n;
    }
  } while (!c.reached_safe && n < 1000);
  EXPECT_EQ(n, 39);
  EXPECT_EQ(c.command_v, 0.5);
  EXPECT_FALSE(c.stop_cut);
}

TEST(AxisPipeline, StopCutGoesToTheSafeOutputAtOnce) {
  Harness h(ControlConfig{}, safety(1e6, 70.0, 0.5), triangle());
  for (int i = 0; i < 40; ++i) h.step(LoopState::running);
  (void)h.step(LoopState::stopping);
  const AxisCommand c = h.step(LoopState::stopping, true);
  EXPECT_TRUE(c.stop_cut);
  EXPECT_TRUE(c.flags & trace_stop_cut);
  EXPECT_FALSE(c.reached_safe);  // the ramp did not get there: the cut did
  EXPECT_EQ(c.command_v, 0.5);
}

TEST(AxisPipeline, FaultWritesTheSafeOutput) {
  Harness h(ControlConfig{}, safety(1e6, 100.0, 1.5), triangle());
  for (int i = 0; i < 20; ++i) h.step(LoopState::running);
  // latched by the shell: the safe output, at once (no ramp)
  AxisCommand c = h.step(LoopState::faulted);
  EXPECT_EQ(c.command_v, 1.5);
  EXPECT_EQ(c.fault, FaultCode::none);  // not this axis's fault
  // raised by the axis: a compensator answering NaN
  Harness g(ControlConfig{}, safety(1e6, 100.0, 1.5), triangle());
  for (int i = 0; i < 20; ++i) g.step(LoopState::running);
  g.comp.poison = true;
  c = g.step(LoopState::running);
  EXPECT_EQ(c.fault, FaultCode::command_not_finite);
  EXPECT_EQ(c.command_v, 1.5);
}

TEST(AxisPipeline, ArmRestartsTheCompensatorAndTheSetpoints) {
  Harness h(ControlConfig{}, safety(), triangle());
  for (int i = 0; i < 10; ++i) h.step(LoopState::running);
  h.pipe.on_arm();
  EXPECT_EQ(h.comp.resets, 1);
}

// A plant 20 % weaker than the model (1.6 um/V against 2): the learnt correction takes the
// error out over the periods. The P-type law with gain 0.5 leaves (1 - 0.5 x 0.8) = 0.6 of
// the error each period below Q's cut-off; the smooth triangle (turnaround 1: a sinusoid
// at 10 Hz) lies far below 100 Hz, so after 15 periods the rms is a small part of the first.
TEST(AxisPipeline, IlcLearnsOverPeriods) {
  ControlConfig cc;
  cc.ilc.enabled = true;
  cc.ilc.period_samples = 100;  // 10 Hz at 1 kHz
  cc.ilc.gain = 0.5;
  cc.ilc.lead_samples = 1;
  cc.ilc.q_taps = 15;
  cc.ilc.q_cutoff_hz = 100.0;
  Harness h(cc, safety(), triangle(1.0), 1.6);
  std::vector<double> rms;
  double sum = 0;
  int n = 0;
  for (int i = 0; i < 2000; ++i) {
    const AxisCommand c = h.step(LoopState::running);
    if (c.flags & trace_tracking) sum += c.error_um * c.error_um, ++n;
    if (i % 100 == 99) {
      rms.push_back(std::sqrt(sum / n));
      sum = 0;
      n = 0;
    }
  }
  ASSERT_EQ(rms.size(), 20u);
  // the first period: about 20 % of a 4 um amplitude sinusoid's rms (0.2 x 2.83 = 0.57 um)
  EXPECT_GT(rms[0], 0.3);
  EXPECT_LT(rms[15], 0.05 * rms[0]) << "first " << rms[0] << ", 16th " << rms[15];
  EXPECT_LT(rms[19], 0.05 * rms[0]);
  const ControlStats cs = h.pipe.control_stats();
  EXPECT_TRUE(cs.ilc_enabled);
  EXPECT_GE(cs.ilc_iterations, 18u);
}

// The real-time claim for the stage: command() and record() allocate nothing, with the
// feedback path, a notch and the ILC all on, across running, disarm, stop and fault.
TEST(AxisPipeline, StepAllocatesNothing) {
  ControlConfig cc;
  cc.mode = ControlMode::both;
  cc.pid.kp = 0.05;
  cc.pid.ki = 50.0;
  cc.notch.frequencies_hz = {200.0};
  cc.notch.depths_db = {20.0};
  cc.notch.widths_hz = {100.0};
  cc.ilc.enabled = true;
  cc.ilc.period_samples = 100;
  cc.ilc.q_taps = 15;
  cc.ilc.q_cutoff_hz = 100.0;
  cc.ilc.error_notch = true;
  Harness h(cc, safety(), triangle(1.0), 1.8);
  const long before = pihyst::test::g_allocations.load();
  for (int i = 0; i < 1000; ++i) h.step(LoopState::running);
  for (int i = 0; i < 50; ++i) h.step(LoopState::disarmed);
  h.pipe.on_arm();
  h.pipe.on_trajectory_switch();
  for (int i = 0; i < 500; ++i) h.step(LoopState::running);
  for (int i = 0; i < 10; ++i) h.step(LoopState::faulted);
  for (int i = 0; i < 10; ++i) h.step(LoopState::stopping, i == 5);
  (void)h.pipe.stats();
  (void)h.pipe.control_stats();
  EXPECT_EQ(pihyst::test::g_allocations.load() - before, 0);
}

}  // namespace
