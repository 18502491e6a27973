// The loop with more than one axis: one IoDriver serving A axes (here A
// independent simulated plants), each axis with its own model, control, safety limits and
// trajectory. The independent check: with uncoupled axes, each axis of the A-axis loop must
// compute exactly (bit for bit) what the one-axis loop computes for that axis alone on the
// same plant - the same commands written, sample by sample, and the same statistics.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <pihyst/driver/axes_driver.hpp>
#include <pihyst/ffctl/ffctl_config.hpp>
#include <pihyst/io/model_file.hpp>
#include <pihyst/runtime/loop.hpp>
#include <pihyst/runtime/coupled_sim_plant.hpp>
#include <pihyst/runtime/sim_plant.hpp>
#include <pihyst/runtime/stats_json.hpp>

#include "allocation_counter.hpp"

using pihyst::test::g_allocations;
using namespace pihyst::runtime;
using namespace pihyst::driver;
using namespace pihyst::ffctl;

namespace {

constexpr std::size_t kMaxRecord = 40000;

// What one axis's D/A was given in each sample (the last write of the sample: after a failed
// write, the safe output written again), preallocated.
struct AxisRecord {
  std::vector<double> written = std::vector<double>(kMaxRecord, NAN);
  std::vector<double> position = std::vector<double>(kMaxRecord, NAN);  // the reading's position
};

// Axis 0: the embedded configuration (the identified rate-dependent model, a triangle).
FfctlConfig axis0() { return embedded_default_config(); }

// Axis 1: the paper's static model, two sines, another noise seed, another safe output.
FfctlConfig axis1() {
  FfctlConfig c = embedded_default_config();
  c.model_path = PIHYST_SOURCE_DIR "/configs/models/tan2009-sec3d.toml";
  c.model = pihyst::io::load_model_file(c.model_path);
  c.trajectory.kind = TrajectoryKind::sines;
  c.trajectory.sines.offset_um = 7.0;
  c.trajectory.sines.amplitudes_um = {3.0, 1.0};
  c.trajectory.sines.frequencies_hz = {10.0, 27.0};
  c.sim.seed = 7;
  c.loop.safety.safe_output_v = 1.5;
  c.loop.safety.ramp_rate_v_per_s = 40.0;
  return c;
}

std::unique_ptr<RtCompensator> compensator(const FfctlConfig& c) {
  return make_compensator(c.model, c.method, false, c.model_path, 1.0 / c.loop.rate_hz);
}

// Drains the trace ring until the loop stops (unpaced runs wait for the consumer).
std::vector<TraceSample> drain(ControlLoop& loop) {
  std::vector<TraceSample> out;
  TraceSample buf[512];
  for (;;) {
    const bool done = loop.finished();
    const std::size_t n = loop.traces().pop(buf, 512);
    out.insert(out.end(), buf, buf + n);
    if (done && n == 0) break;
    if (n == 0) std::this_thread::yield();
  }
  loop.wait();
  return out;
}

struct OneRun {
  std::vector<TraceSample> trace;
  LoopStats stats;
  AxisRecord rec;
};

// A one-axis driver: a simulated plant that records each sample's reading and last write.
struct RecordingPlant final : IoDriver {
  explicit RecordingPlant(SimPlantConfig sc) : p(std::move(sc)) {}
  void configure(double x) override { p.configure(x); }
  void activate() override { p.activate(); }
  void deactivate() override { p.deactivate(); }
  IoStatus read(std::int64_t now, Reading& out) noexcept override {
    const IoStatus s = p.read(now, out);
    ++k;
    if (k - 1 < kMaxRecord) rec.position[k - 1] = out.position_um;
    return s;
  }
  IoStatus write(const Command& cmd) noexcept override {
    if (k - 1 < kMaxRecord) rec.written[k - 1] = cmd.volts;
    return p.write(cmd);
  }
  IoStatus disable_output() noexcept override {
    ++disables;
    return p.disable_output();
  }
  OutputRange output_range() const noexcept override { return p.output_range(); }
  const char* name() const noexcept override { return "alone"; }
  SimPlant p;
  AxisRecord rec;
  std::size_t k = 0;
  int disables = 0;
};

// Today's one-axis path: the one-axis constructor and a one-axis driver.
OneRun run_alone(FfctlConfig c, std::uint64_t samples) {
  c.loop.paced = false;
  c.loop.max_samples = samples;
  RecordingPlant d(c.sim);
  auto comp = compensator(c);
  ControlLoop loop(c.loop, d, *comp, Trajectory(c.trajectory));
  loop.start();
  OneRun r;
  r.trace = drain(loop);
  r.stats = loop.stats();
  r.rec = d.rec;
  return r;
}

// A axes: independent simulated plants behind one driver, read and written all at once
// (never through the one-axis read/write), recording each axis's reading and last write.
class Plants final : public IoDriver {
 public:
  explicit Plants(const std::vector<FfctlConfig>& cs) {
    for (const auto& c : cs) plants.push_back(std::make_unique<SimPlant>(c.sim));
    rec.resize(cs.size());
  }
  void configure(double p) override {
    for (auto& pl : plants) pl->configure(p);
  }
  void activate() override {
    for (auto& pl : plants) pl->activate();
  }
  void deactivate() override {
    for (auto& pl : plants) pl->deactivate();
  }
  IoStatus read(std::int64_t, Reading&) noexcept override { return IoStatus::error; }  // never called
  IoStatus write(const Command&) noexcept override { return IoStatus::error; }
  IoStatus disable_output() noexcept override {
    ++disables;
    for (auto& pl : plants) (void)pl->disable_output();
    return IoStatus::ok;
  }
  OutputRange output_range() const noexcept override { return plants[0]->output_range(); }
  OutputRange axis_output_range(std::size_t a) const noexcept override { return plants[a]->output_range(); }
  const char* name() const noexcept override { return "plants"; }
  std::size_t axes() const noexcept override { return plants.size(); }
  void read_all(std::int64_t now, Reading* out, IoStatus* status) noexcept override {
    ++k;
    for (std::size_t a = 0; a < plants.size(); ++a) {
      status[a] = plants[a]->read(now, out[a]);
      if (k - 1 < kMaxRecord) rec[a].position[k - 1] = out[a].position_um;
    }
  }
  IoStatus write_all(const Command* cmds) noexcept override {
    ++write_calls;
    if (k == fail_at && fail_times > 0) {  // the device refuses the write
      --fail_times;
      return IoStatus::error;
    }
    IoStatus worst = IoStatus::ok;
    for (std::size_t a = 0; a < plants.size(); ++a) {
      if (k - 1 < kMaxRecord) rec[a].written[k - 1] = cmds[a].volts;
      const IoStatus s = plants[a]->write(cmds[a]);
      if (s != IoStatus::ok && worst == IoStatus::ok) worst = s;
    }
    return worst;
  }
  std::vector<std::unique_ptr<SimPlant>> plants;
  std::vector<AxisRecord> rec;
  std::size_t k = 0;  // samples read
  std::uint64_t write_calls = 0, disables = 0;
  std::size_t fail_at = 0;  // the sample (counted from 1) whose first fail_times writes fail
  int fail_times = 0;
};

struct MultiRun {
  std::unique_ptr<Plants> driver;
  std::vector<std::unique_ptr<RtCompensator>> comps;
  std::unique_ptr<ControlLoop> loop;
  std::vector<TraceSample> trace;
  std::vector<AxisTraceRecord> axis_trace;  // the per-axis ring, after the run
  LoopStats stats;
};

std::vector<AxisTraceRecord> drain_axes(ControlLoop& loop) {
  std::vector<AxisTraceRecord> out;
  if (!loop.axis_traces()) return out;
  std::vector<AxisTraceRecord> buf(256);
  while (const std::size_t n = loop.axis_traces()->pop(buf.data(), buf.size())) out.insert(out.end(), buf.begin(), buf.begin() + n);
  return out;
}

std::unique_ptr<MultiRun> build_multi(const std::vector<FfctlConfig>& cs, LoopConfig lc, std::vector<double> coupling = {}) {
  auto r = std::make_unique<MultiRun>();
  r->driver = std::make_unique<Plants>(cs);
  std::vector<AxisSetup> setups;
  for (const auto& c : cs) {
    r->comps.push_back(compensator(c));
    setups.push_back(AxisSetup{*r->comps.back(), c.loop.control, c.loop.safety, Trajectory(c.trajectory)});
  }
  r->loop = std::make_unique<ControlLoop>(lc, *r->driver, std::move(setups), std::move(coupling));
  return r;
}

std::unique_ptr<MultiRun> run_multi(const std::vector<FfctlConfig>& cs, std::uint64_t samples) {
  LoopConfig lc = cs[0].loop;
  lc.paced = false;
  lc.max_samples = samples;
  auto r = build_multi(cs, lc);
  r->loop->start();
  r->trace = drain(*r->loop);
  r->axis_trace = drain_axes(*r->loop);  // (unpaced runs shorter than the ring: nothing dropped)
  r->stats = r->loop->stats();
  return r;
}

// Bit for bit (NaN equal to NaN: a sample without a reading).
bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
std::size_t first_difference(const std::vector<double>& a, const std::vector<double>& b, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i)
    if (!same_bits(a[i], b[i])) return i;
  return n;
}

void expect_same_axis_stats(const AxisStats& multi, const LoopStats& alone, const char* what) {
  SCOPED_TRACE(what);
  EXPECT_EQ(multi.tracking_samples, alone.tracking_samples);
  EXPECT_TRUE(same_bits(multi.rmse_um, alone.rmse_um)) << multi.rmse_um << " vs " << alone.rmse_um;
  EXPECT_TRUE(same_bits(multi.max_error_um, alone.max_error_um)) << multi.max_error_um << " vs " << alone.max_error_um;
  EXPECT_EQ(multi.slew_limited, alone.slew_limited);
  EXPECT_EQ(multi.clamped, alone.clamped);
  EXPECT_EQ(multi.weights_held, alone.weights_held);
  EXPECT_EQ(multi.control.ilc_iterations, alone.control.ilc_iterations);
  EXPECT_TRUE(same_bits(multi.control.ilc_period_rms_um, alone.control.ilc_period_rms_um));
}

}  // namespace

// Two uncoupled axes, each its own model, trajectory and limits: each axis computes bit for
// bit what the one-axis loop computes for it alone - every command written, every reading,
// the error statistics; and the trace ring (axis 0) is the one-axis run's, field by field.
TEST(MultiAxisLoop, UncoupledAxesComputeWhatEachAxisComputesAlone) {
  constexpr std::uint64_t n = 6000;
  const OneRun alone0 = run_alone(axis0(), n), alone1 = run_alone(axis1(), n);
  const auto multi = run_multi({axis0(), axis1()}, n);
  ASSERT_EQ(multi->stats.axes.size(), 2u);
  ASSERT_GT(alone0.stats.tracking_samples, 5000u);
  ASSERT_GT(alone1.stats.tracking_samples, 5000u);
  EXPECT_EQ(multi->stats.faults, 0u);
  EXPECT_EQ(multi->stats.stop_end, StopEnd::ramp);
  // The stop ends when every axis is at its safe output: not before either axis alone stops.
  EXPECT_EQ(multi->stats.samples, std::max(alone0.stats.samples, alone1.stats.samples));
  const OneRun* alone[2] = {&alone0, &alone1};
  const double safe[2] = {axis0().loop.safety.safe_output_v, axis1().loop.safety.safe_output_v};
  for (std::size_t a = 0; a < 2; ++a) {
    SCOPED_TRACE("axis " + std::to_string(a));
    const std::size_t m = alone[a]->stats.samples;
    EXPECT_EQ(first_difference(multi->driver->rec[a].written, alone[a]->rec.written, m), m);
    EXPECT_EQ(first_difference(multi->driver->rec[a].position, alone[a]->rec.position, m), m);
    // after its own stop, the axis holds its safe output until the other one's ends
    for (std::size_t k = m; k < multi->stats.samples; ++k) ASSERT_EQ(multi->driver->rec[a].written[k], safe[a]) << k;
    expect_same_axis_stats(multi->stats.axes[a], alone[a]->stats, a == 0 ? "axis 0" : "axis 1");
  }
  // LoopStats' one-axis fields are axis 0's.
  EXPECT_TRUE(same_bits(multi->stats.rmse_um, alone0.stats.rmse_um));
  EXPECT_EQ(multi->stats.tracking_samples, alone0.stats.tracking_samples);
  // The trace ring is axis 0's: the one-axis run's records are its first records, bit for bit.
  ASSERT_GE(multi->trace.size(), alone0.trace.size());
  const std::int64_t t0m = multi->trace.front().t_ns, t0a = alone0.trace.front().t_ns;
  for (std::size_t i = 0; i < alone0.trace.size(); ++i) {
    const TraceSample &x = multi->trace[i], &y = alone0.trace[i];
    ASSERT_EQ(x.index, y.index) << i;
    ASSERT_EQ(x.t_ns - t0m, y.t_ns - t0a) << i;
    ASSERT_TRUE(same_bits(x.desired_um, y.desired_um)) << i;
    ASSERT_TRUE(same_bits(x.command_v, y.command_v)) << i;
    ASSERT_TRUE(same_bits(x.measured_um, y.measured_um)) << i;
    ASSERT_TRUE(same_bits(x.model_um, y.model_um)) << i;
    ASSERT_TRUE(same_bits(x.error_um, y.error_um)) << i;
    ASSERT_EQ(x.flags, y.flags) << i;
  }
  // The summary: an axes array with A > 1 only (a one-axis summary keeps today's keys).
  const nlohmann::json j = loop_stats_json(multi->stats);
  ASSERT_TRUE(j.contains("axes"));
  ASSERT_EQ(j["axes"].size(), 2u);
  EXPECT_EQ(j["axes"][1]["rmse_um"].get<double>(), alone1.stats.rmse_um);
  EXPECT_EQ(j["axes"][1]["axis"].get<int>(), 1);
  EXPECT_FALSE(loop_stats_json(alone0.stats).contains("axes"));

  // The per-axis trace: one record per sample, each axis's values as its one-axis run traced
  // them (the loop's flags | the axis's = the one-axis run's flags).
  EXPECT_EQ(multi->loop->axis_trace_dropped(), 0u);
  ASSERT_EQ(multi->axis_trace.size(), multi->trace.size());
  for (std::size_t a = 0; a < 2; ++a) {
    SCOPED_TRACE("axis trace " + std::to_string(a));
    const std::vector<TraceSample>& ref = alone[a]->trace;
    for (std::size_t i = 0; i < ref.size(); ++i) {
      const AxisTraceRecord& r = multi->axis_trace[i];
      ASSERT_EQ(r.axes, 2u);
      ASSERT_EQ(r.index, ref[i].index) << i;
      const AxisTraceValues& v = r.axis[a];
      ASSERT_TRUE(same_bits(v.desired_um, ref[i].desired_um)) << i;
      ASSERT_TRUE(same_bits(v.command_v, ref[i].command_v)) << i;
      ASSERT_TRUE(same_bits(v.measured_um, ref[i].measured_um)) << i;
      ASSERT_TRUE(same_bits(v.model_um, ref[i].model_um)) << i;
      ASSERT_TRUE(same_bits(v.error_um, ref[i].error_um)) << i;
      ASSERT_EQ(r.loop_flags | v.flags, ref[i].flags) << i;
    }
  }
}

// Many axes from one-axis drivers (a device per axis, as a CAN node per axis): the loop over
// AxesDriver{one driver per axis} computes bit for bit what it computes over one driver that
// serves every axis itself.
TEST(MultiAxisLoop, AxesDriverOfOneAxisDriversIsADriverOfEveryAxis) {
  constexpr std::uint64_t n = 4000;
  const auto multi = run_multi({axis0(), axis1()}, n);
  std::vector<std::unique_ptr<IoDriver>> nodes;
  nodes.push_back(std::make_unique<RecordingPlant>(axis0().sim));
  nodes.push_back(std::make_unique<RecordingPlant>(axis1().sim));
  AxesDriver axes(std::move(nodes));
  EXPECT_EQ(axes.axes(), 2u);
  EXPECT_EQ(axes.axis_output_range(1).max_v, axis1().sim.dac_max_v);
  std::vector<std::unique_ptr<RtCompensator>> comps;
  std::vector<AxisSetup> setups;
  for (const FfctlConfig& c : {axis0(), axis1()}) {
    comps.push_back(compensator(c));
    setups.push_back(AxisSetup{*comps.back(), c.loop.control, c.loop.safety, Trajectory(c.trajectory)});
  }
  LoopConfig lc = axis0().loop;
  lc.paced = false;
  lc.max_samples = n;
  ControlLoop loop(lc, axes, std::move(setups));
  loop.start();
  (void)drain(loop);
  const LoopStats st = loop.stats();
  ASSERT_EQ(st.samples, multi->stats.samples);
  for (std::size_t a = 0; a < 2; ++a) {
    SCOPED_TRACE("axis " + std::to_string(a));
    const auto& node = static_cast<const RecordingPlant&>(axes.axis(a));
    EXPECT_EQ(first_difference(node.rec.written, multi->driver->rec[a].written, st.samples), st.samples);
    EXPECT_EQ(first_difference(node.rec.position, multi->driver->rec[a].position, st.samples), st.samples);
    EXPECT_TRUE(same_bits(st.axes[a].rmse_um, multi->stats.axes[a].rmse_um));
  }
}

// AxesDriver's own rules: every axis is written even after one refused (each device gets
// this sample's command), the worst status comes back, the output is disabled on every axis.
TEST(MultiAxisLoop, AxesDriverWritesEveryAxisAndReturnsTheWorstStatus) {
  struct Fake final : IoDriver {
    IoStatus answer = IoStatus::ok;
    double last = NAN;
    int disables = 0;
    void configure(double) override {}
    void activate() override {}
    void deactivate() override {}
    IoStatus read(std::int64_t, Reading& out) noexcept override {
      out.position_um = 1.0;
      return answer;
    }
    IoStatus write(const Command& c) noexcept override {
      last = c.volts;
      return answer;
    }
    IoStatus disable_output() noexcept override {
      ++disables;
      return IoStatus::ok;
    }
    OutputRange output_range() const noexcept override { return {0.0, 10.0}; }
    const char* name() const noexcept override { return "fake"; }
  };
  std::vector<std::unique_ptr<IoDriver>> v;
  for (int i = 0; i < 3; ++i) v.push_back(std::make_unique<Fake>());
  AxesDriver d(std::move(v));
  auto& f0 = static_cast<Fake&>(d.axis(0));
  auto& f1 = static_cast<Fake&>(d.axis(1));
  auto& f2 = static_cast<Fake&>(d.axis(2));
  f0.answer = IoStatus::error;
  f1.answer = IoStatus::readback_mismatch;
  const Command cmds[3] = {{0, 1.0}, {0, 2.0}, {0, 3.0}};
  EXPECT_EQ(d.write_all(cmds), IoStatus::error);
  EXPECT_EQ(f0.last, 1.0);
  EXPECT_EQ(f1.last, 2.0);
  EXPECT_EQ(f2.last, 3.0);  // written after axis 0 refused
  f0.answer = IoStatus::ok;
  EXPECT_EQ(d.write_all(cmds), IoStatus::readback_mismatch);
  f1.answer = IoStatus::no_data;
  EXPECT_EQ(d.write_all(cmds), IoStatus::no_data);
  Reading r[3];
  IoStatus st[3];
  d.read_all(0, r, st);
  EXPECT_EQ(st[0], IoStatus::ok);
  EXPECT_EQ(st[1], IoStatus::no_data);  // each axis's own status
  EXPECT_EQ(d.disable_output(), IoStatus::ok);
  EXPECT_EQ(f0.disables + f1.disables + f2.disables, 3);
  EXPECT_THROW(AxesDriver(std::vector<std::unique_ptr<IoDriver>>{}), DriverError);
  std::vector<std::unique_ptr<IoDriver>> with_null;
  with_null.push_back(nullptr);
  EXPECT_THROW(AxesDriver(std::move(with_null)), DriverError);
}

TEST(MultiAxisLoop, OneAxisHasNoPerAxisTrace) {
  const OneRun r = run_alone(axis0(), 10);
  FfctlConfig c = axis0();
  Plants one({c});
  auto comp = compensator(c);
  ControlLoop loop(c.loop, one, *comp, Trajectory(c.trajectory));
  EXPECT_EQ(loop.axis_traces(), nullptr);
  EXPECT_EQ(r.stats.axes.size(), 1u);
}

// A trajectory handed to axis 1 switches axis 1 alone: axis 1 then computes what it computes
// alone with that trajectory, and axis 0 (and its trace) does not see the switch.
TEST(MultiAxisLoop, TrajectoryHandOverIsPerAxis) {
  constexpr std::uint64_t n = 4000;
  FfctlConfig other = axis1();
  other.trajectory.sines.amplitudes_um = {2.0, 0.5};
  other.trajectory.sines.frequencies_hz = {20.0, 35.0};
  const OneRun alone0 = run_alone(axis0(), n), alone1 = run_alone(other, n);
  LoopConfig lc = axis0().loop;
  lc.paced = false;
  lc.max_samples = n;
  auto multi = build_multi({axis0(), axis1()}, lc);
  EXPECT_THROW((void)multi->loop->submit_trajectory(2, Trajectory(other.trajectory)), std::out_of_range);
  ASSERT_TRUE(multi->loop->submit_trajectory(1, Trajectory(other.trajectory)));  // switches at sample 0
  EXPECT_TRUE(multi->loop->trajectory_pending(1));
  EXPECT_FALSE(multi->loop->trajectory_pending(0));
  EXPECT_FALSE(multi->loop->submit_trajectory(1, Trajectory(other.trajectory)));  // one hand-over at a time
  multi->loop->start();
  multi->trace = drain(*multi->loop);
  multi->stats = multi->loop->stats();
  const std::size_t m0 = alone0.stats.samples, m1 = alone1.stats.samples;
  EXPECT_EQ(first_difference(multi->driver->rec[0].written, alone0.rec.written, m0), m0);
  EXPECT_EQ(first_difference(multi->driver->rec[1].written, alone1.rec.written, m1), m1);
  expect_same_axis_stats(multi->stats.axes[1], alone1.stats, "axis 1, switched");
  for (const TraceSample& t : multi->trace) ASSERT_EQ(t.flags & trace_trajectory_switch, 0u) << t.index;
}

// A fault on axis 1 (a NaN reading) latches the loop, and in the very sample that detects it
// both axes write their own safe outputs (0 V and 1.5 V), and hold them.
TEST(MultiAxisLoop, FaultOnOneAxisStopsEveryAxisAtItsOwnSafeOutputInTheSameSample) {
  FfctlConfig c1 = axis1();
  c1.sim.fault.kind = FaultKind::nan_reading;
  c1.sim.fault.start_s = 0.3;
  c1.sim.fault.duration_s = 0.01;
  const auto multi = run_multi({axis0(), c1}, 5000);
  ASSERT_GE(multi->stats.faults, 1u);
  EXPECT_EQ(multi->stats.fault_events[0].code, FaultCode::reading_not_finite);
  EXPECT_EQ(multi->stats.fault_events[0].axis, 1);  // the axis whose reading was NaN
  EXPECT_EQ(loop_stats_json(multi->stats).at("fault_events").at(0).at("axis"), 1);
  const auto k = static_cast<std::size_t>(multi->stats.fault_events[0].sample);
  ASSERT_GT(k, 2000u);  // 0.3 s at 10 kHz
  const double safe0 = axis0().loop.safety.safe_output_v, safe1 = c1.loop.safety.safe_output_v;
  ASSERT_NE(safe0, safe1);
  // the sample before: both axes tracking, away from their safe outputs
  EXPECT_NE(multi->driver->rec[0].written[k - 1], safe0);
  EXPECT_NE(multi->driver->rec[1].written[k - 1], safe1);
  for (std::size_t i = k; i < multi->stats.samples; ++i) {
    ASSERT_EQ(multi->driver->rec[0].written[i], safe0) << i;
    ASSERT_EQ(multi->driver->rec[1].written[i], safe1) << i;
  }
  ASSERT_GT(multi->trace.size(), k);
  EXPECT_NE(multi->trace[k].flags & trace_fault_event, 0u);
  EXPECT_NE(multi->trace[k].flags & trace_faulted, 0u);
  EXPECT_EQ(multi->trace[k - 1].flags & trace_faulted, 0u);
  EXPECT_EQ(multi->trace[k].command_v, safe0);
  EXPECT_EQ(multi->stats.final_state, LoopState::stopped);
}

// A stop request (loop.max_samples) ramps every axis to its own safe output at its own ramp
// rate; the loop stops when the last one arrives, the first holding its safe output till then.
TEST(MultiAxisLoop, StopRampsEveryAxisToItsOwnSafeOutput) {
  FfctlConfig c0 = axis0(), c1 = axis1();
  c0.loop.safety.safe_output_v = 2.5;
  c0.loop.safety.ramp_rate_v_per_s = 20.0;
  c1.loop.safety.safe_output_v = 1.5;
  c1.loop.safety.ramp_rate_v_per_s = 40.0;
  constexpr std::uint64_t n = 3000;
  const auto multi = run_multi({c0, c1}, n);
  EXPECT_EQ(multi->stats.faults, 0u);
  EXPECT_EQ(multi->stats.stop_end, StopEnd::ramp);
  EXPECT_EQ(multi->stats.final_state, LoopState::stopped);
  const std::size_t end = multi->stats.samples;
  ASSERT_GT(end, n + 10);
  const double period = 1.0 / c0.loop.rate_hz;
  const FfctlConfig* cs[2] = {&c0, &c1};
  bool last_arrives_at_end = false;
  for (std::size_t a = 0; a < 2; ++a) {
    SCOPED_TRACE("axis " + std::to_string(a));
    const auto& w = multi->driver->rec[a].written;
    const double safe = cs[a]->loop.safety.safe_output_v;
    const double step = cs[a]->loop.safety.ramp_rate_v_per_s * period * (1 + 1e-9);  // the ramp's step, rounding allowed
    EXPECT_NE(w[n - 1], safe);  // tracking when the stop came
    for (std::size_t k = n; k < end; ++k) {
      ASSERT_LE(std::fabs(w[k] - w[k - 1]), step) << k;
      ASSERT_LE(std::fabs(w[k] - safe), std::fabs(w[k - 1] - safe)) << k;  // towards the safe output
    }
    EXPECT_EQ(w[end - 1], safe);
    if (w[end - 2] != safe) last_arrives_at_end = true;
  }
  EXPECT_TRUE(last_arrives_at_end);  // the stop ended when the last axis arrived
}

// A refused write makes every axis safe and writes again (both axes' safe outputs in that
// sample); a second refusal disables the output.
TEST(MultiAxisLoop, WriteErrorWritesEveryAxisSafeThenDisablesTheOutput) {
  for (int times : {1, 2}) {
    SCOPED_TRACE(times == 1 ? "the second write succeeds" : "the second write fails too");
    LoopConfig lc = axis0().loop;
    lc.paced = false;
    lc.max_samples = 3000;
    auto multi = build_multi({axis0(), axis1()}, lc);
    multi->driver->fail_at = 2000;
    multi->driver->fail_times = times;
    multi->loop->start();
    multi->trace = drain(*multi->loop);
    multi->stats = multi->loop->stats();
    ASSERT_EQ(multi->stats.faults, 1u);
    EXPECT_EQ(multi->stats.fault_events[0].code, FaultCode::write_error);
    EXPECT_EQ(multi->stats.fault_events[0].axis, -1);  // the write is every axis's
    EXPECT_EQ(multi->stats.fault_events[0].sample, 1999);  // the 2000th sample
    if (times == 1) {
      EXPECT_EQ(multi->driver->disables, 0u);
      EXPECT_EQ(multi->driver->rec[0].written[1999], axis0().loop.safety.safe_output_v);
      EXPECT_EQ(multi->driver->rec[1].written[1999], axis1().loop.safety.safe_output_v);
      EXPECT_EQ(multi->trace[1999].flags & trace_output_disabled, 0u);
    } else {
      EXPECT_EQ(multi->driver->disables, 1u);
      EXPECT_NE(multi->trace[1999].flags & trace_output_disabled, 0u);
      EXPECT_NE(multi->trace.back().flags & trace_output_disabled, 0u);
    }
  }
}

// The real-time claim with two axes: after start, nothing allocates, including a trajectory
// hand-over on axis 1, disarm/arm and a fault on axis 1.
TEST(MultiAxisLoop, RunningTwoAxisLoopAllocatesNothing) {
  FfctlConfig c1 = axis1();
  c1.sim.fault.kind = FaultKind::nan_reading;
  c1.sim.fault.start_s = 0.9;
  c1.sim.fault.duration_s = 0.01;
  LoopConfig lc = axis0().loop;
  lc.max_samples = 14000;
  // with the decoupling stage (w = K^-1 z every sample) in the path too
  auto multi = build_multi({axis0(), c1}, lc, {1.0, 0.03, 0.02, 1.0});
  FfctlConfig other = axis1();
  other.trajectory.sines.frequencies_hz = {20.0, 35.0};
  Trajectory prebuilt(other.trajectory);
  multi->loop->start();
  auto wait_for = [&](std::uint64_t s) {
    while (multi->loop->samples() < s && !multi->loop->finished()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  };
  wait_for(2000);
  const long before = g_allocations.load();
  const bool accepted = multi->loop->submit_trajectory(1, std::move(prebuilt));
  wait_for(4000);
  multi->loop->disarm();
  wait_for(6000);
  multi->loop->arm();
  wait_for(12000);  // the fault comes at 0.9 s
  const long after = g_allocations.load();
  multi->loop->wait();
  EXPECT_TRUE(accepted);
  EXPECT_EQ(after - before, 0);
  EXPECT_GE(multi->loop->faults(), 1u);
  EXPECT_EQ(multi->loop->last_fault(), FaultCode::reading_not_finite);
}

// Bad input: more axes than the capacity, a driver serving another count, an axis's limits.
TEST(MultiAxisLoop, RefusesMoreAxesThanTheCapacityAndAMismatchedDriver) {
  static_assert(ControlLoop::max_axes == 4, "the capacity the message below names");
  const std::vector<FfctlConfig> five(5, axis0());
  try {
    (void)build_multi(five, axis0().loop);
    FAIL() << "5 axes accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "axes");
    EXPECT_EQ(e.value(), "5");
    EXPECT_NE(std::string(e.what()).find("1 to 4 axes"), std::string::npos) << e.what();
  }
  // a two-axis loop on a one-axis driver
  FfctlConfig c = axis0();
  Plants one({c});
  auto comp0 = compensator(c), comp1 = compensator(c);
  std::vector<AxisSetup> two;
  two.push_back(AxisSetup{*comp0, c.loop.control, c.loop.safety, Trajectory(c.trajectory)});
  two.push_back(AxisSetup{*comp1, c.loop.control, c.loop.safety, Trajectory(c.trajectory)});
  try {
    ControlLoop loop(c.loop, one, std::move(two));
    FAIL() << "two axes on a one-axis driver accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "axes");
    EXPECT_NE(std::string(e.what()).find("serves 1 axes"), std::string::npos) << e.what();
  }
  // an axis's own limits, named with the axis
  FfctlConfig bad = axis1();
  bad.loop.safety.output_max_v = 20.0;  // the D/A goes to 10 V
  try {
    (void)build_multi({axis0(), bad}, axis0().loop);
    FAIL() << "axis 1's output_max_v = 20 V accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "axis[1].safety.output_max_v");
    EXPECT_EQ(e.value(), "20");
  }
}

namespace {

// The coupled stage (coupled_sim_plant.hpp): each axis's displacement is sum_j K_ij g_j, g_j
// what axis j's plant alone would do with the same commands (the reference: two SimPlants
// run beside it, combined with K here). No noise, no dynamics: the displacements agree
// to round-off (1e-12 um).
TEST(MultiAxisLoop, CoupledPlantAppliesKToTheAxesActuators) {
  SimPlantConfig c0 = axis0().sim, c1 = axis1().sim;
  c0.sensor_noise_um = c1.sensor_noise_um = 0.0;
  const double k[4] = {1.0, 0.03, 0.05, 0.98};
  CoupledSimPlant stage({c0, c1}, {k[0], k[1], k[2], k[3]});
  SimPlant r0(c0), r1(c1);
  for (IoDriver* d : std::initializer_list<IoDriver*>{&stage, &r0, &r1}) {
    d->configure(1e-4);
    d->activate();
  }
  ASSERT_EQ(stage.axes(), 2u);
  for (int i = 0; i < 3000; ++i) {
    const double t = i * 1e-4;
    const Command cmd[2] = {{0, 5.0 + 4.5 * std::sin(2 * M_PI * 8 * t)}, {0, 3.0 + 2.0 * std::sin(2 * M_PI * 21 * t)}};
    ASSERT_EQ(stage.write_all(cmd), IoStatus::ok);
    ASSERT_EQ(r0.write(cmd[0]), IoStatus::ok);
    ASSERT_EQ(r1.write(cmd[1]), IoStatus::ok);
    Reading rd[2], q;
    IoStatus st[2];
    stage.read_all(0, rd, st);
    ASSERT_EQ(st[0], IoStatus::ok);
    ASSERT_EQ(st[1], IoStatus::ok);
    ASSERT_EQ(r0.read(0, q), IoStatus::ok);
    ASSERT_EQ(r1.read(0, q), IoStatus::ok);
    const double g0 = r0.true_position_um(), g1 = r1.true_position_um();
    ASSERT_NEAR(stage.axis(0).true_position_um(), k[0] * g0 + k[1] * g1, 1e-12) << i;
    ASSERT_NEAR(stage.axis(1).true_position_um(), k[2] * g0 + k[3] * g1, 1e-12) << i;
  }
  // K is validated once, its errors named
  try {
    CoupledSimPlant bad({c0, c1}, {1.0, 2.0, 0.5, 1.0});
    FAIL() << "a singular K accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "backend.sim.coupling.matrix");
  }
}

// The loop's decoupling stage takes the coupling it is given: K validated (named
// "coupling.matrix"), the preview inverse refused with it.
TEST(MultiAxisLoop, DecouplingStageValidatesK) {
  FfctlConfig c = axis0();
  Plants two({c, c});
  auto comp0 = compensator(c), comp1 = compensator(c);
  auto setups = [&] {
    std::vector<AxisSetup> v;
    v.push_back(AxisSetup{*comp0, c.loop.control, c.loop.safety, Trajectory(c.trajectory)});
    v.push_back(AxisSetup{*comp1, c.loop.control, c.loop.safety, Trajectory(c.trajectory)});
    return v;
  };
  try {
    ControlLoop loop(c.loop, two, setups(), {1.0, 0.0, 0.0});
    FAIL() << "a 3-entry K for 2 axes accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "coupling.matrix");
  }
  try {
    ControlLoop loop(c.loop, two, setups(), {1.0, 1.0, 1.0, 1.0 + 1e-9});
    FAIL() << "an ill-conditioned K accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("1e6"), std::string::npos) << e.what();
  }
  ControlLoop ok(c.loop, two, setups(), {1.0, 0.03, 0.03, 1.0});
  EXPECT_EQ(ok.axis_count(), 2u);
}

}  // namespace
