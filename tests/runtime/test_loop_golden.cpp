// Regression check of the loop split: the shell + per-axis pipeline must compute
// exactly what the one-body ControlLoop::iterate() computed. Each case runs the unpaced loop
// on the simulated plant and hashes every trace field (and the run's statistics) bit by bit.
//
// The golden hashes below were recorded with the pre-split loop, commit cb9b0c8 (run this test
// with PIHYST_GOLDEN_PRINT=1 to print the current ones). They are not the code under test checking
// itself: they compare two implementations of the same loop, the old and the new, sample by sample.
// A change of the loop's behaviour on purpose re-records them, saying so in the commit.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <pihyst/ffctl/ffctl_config.hpp>
#include <pihyst/io/model_file.hpp>
#include <pihyst/runtime/loop.hpp>
#include <pihyst/runtime/sim_plant.hpp>

namespace {

using namespace pihyst::runtime;
using namespace pihyst::ffctl;

const std::string kConfigs = std::string(PIHYST_SOURCE_DIR) + "/configs";

FfctlConfig file_config(const std::string& name) {
  std::ifstream in(kConfigs + "/" + name);
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_ffctl_config(ss.str(), name, kConfigs);
}

// FNV-1a, 64 bit, over the bytes of each value (never over struct padding).
struct Hash {
  std::uint64_t h = 1469598103934665603ull;
  template <class T>
  void add(const T& v) {
    unsigned char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    for (unsigned char c : b) h = (h ^ c) * 1099511628211ull;
  }
};

struct Case {
  const char* name;
  std::function<FfctlConfig()> make;
  std::uint64_t samples;
  std::function<void(ControlLoop&)> before_start = nullptr;
};

std::uint64_t run_hash(const Case& c, std::size_t& records, std::uint32_t* flags_seen = nullptr) {
  FfctlConfig cfg = c.make();
  cfg.loop.paced = false;
  cfg.loop.max_samples = c.samples;
  SimPlant plant(cfg.sim);
  auto comp = make_compensator(cfg.model, cfg.method, false, cfg.model_path, 1.0 / cfg.loop.rate_hz);
  ControlLoop loop(cfg.loop, plant, *comp, Trajectory(cfg.trajectory));
  if (c.before_start) c.before_start(loop);
  std::vector<TraceSample> traces;
  traces.reserve(c.samples + 100000);
  loop.start();
  TraceSample buf[512];
  for (;;) {
    const bool done = loop.finished();
    const std::size_t n = loop.traces().pop(buf, 512);
    traces.insert(traces.end(), buf, buf + n);
    if (done && n == 0) break;
    if (n == 0) std::this_thread::yield();
  }
  loop.wait();
  Hash h;
  records = traces.size();
  const std::int64_t t0 = traces.empty() ? 0 : traces.front().t_ns;  // the clock at start()
  for (const TraceSample& t : traces) {
    if (flags_seen) *flags_seen |= t.flags;
    h.add(t.index);
    h.add(t.t_ns - t0);
    h.add(t.desired_um);
    h.add(t.command_v);
    h.add(t.measured_um);
    h.add(t.model_um);
    h.add(t.error_um);
    h.add(t.flags);
  }
  const LoopStats s = loop.stats();
  h.add(s.samples);
  h.add(s.faults);
  h.add(s.tracking_samples);
  h.add(s.rmse_um);
  h.add(s.max_error_um);
  h.add(s.slew_limited);
  h.add(s.clamped);
  h.add(s.weights_held);
  for (std::size_t i = 0; i < s.recorded_fault_events(); ++i) {
    h.add(s.fault_events[i].code);
    h.add(s.fault_events[i].sample);
  }
  h.add(s.final_state);
  h.add(s.stop_end);
  h.add(s.stop_samples);
  h.add(s.control.feedback_output);
  h.add(s.control.integrator);
  h.add(s.control.ilc_iterations);
  h.add(s.control.ilc_period_rms_um);
  h.add(s.control.ilc_state);
  h.add(s.control.ilc_holds);
  h.add(s.holds);
  for (std::size_t i = 0; i < s.holds && i < s.hold_drift_um.size(); ++i) h.add(s.hold_drift_um[i]);
  return h.h;
}

FfctlConfig with_fault(FfctlConfig cfg, FaultKind k, double start_s, double duration_s) {
  cfg.sim.fault.kind = k;
  cfg.sim.fault.start_s = start_s;
  cfg.sim.fault.duration_s = duration_s;
  return cfg;
}

FfctlConfig static_model(FfctlConfig cfg) {
  cfg.model_path = kConfigs + "/models/tan2009-sec3d.toml";
  cfg.model = pihyst::io::load_model_file(cfg.model_path);
  cfg.trajectory.triangle.z_min_um = 0.594;
  cfg.trajectory.triangle.z_max_um = 15.29;
  return cfg;
}

const std::vector<Case>& cases() {
  static const std::vector<Case> all = {
      {"FeedforwardDefault", [] { return embedded_default_config(); }, 3000},
      {"FeedforwardPreview",
       [] {
         FfctlConfig c = static_model(embedded_default_config());
         c.method = pihyst::Method::preview;
         return c;
       },
       3000},
      {"FeedforwardClassical",
       [] {
         FfctlConfig c = embedded_default_config();  // rate law: weights held where S_0 <= 0
         c.method = pihyst::Method::classical;
         return c;
       },
       3000},
      {"SlewAndClampLimited",
       [] {
         FfctlConfig c = embedded_default_config();
         c.loop.safety.output_max_v = 7.0;
         c.loop.safety.slew_rate_v_per_s = 300.0;
         c.loop.safety.ramp_rate_v_per_s = 100.0;
         c.loop.safety.max_stop_s = 1.0;
         return c;
       },
       3000},
      {"StopRampFromHigh",
       [] {
         FfctlConfig c = embedded_default_config();
         c.loop.safety.safe_output_v = 2.5;
         c.loop.safety.ramp_rate_v_per_s = 20.0;
         return c;
       },
       600},
      {"PidNotchDisplacement", [] { return file_config("feedback.toml"); }, 4000},
      {"PidNotchVoltageLowPass",
       [] {
         FfctlConfig c = file_config("feedback.toml");
         c.loop.control.inject = ControlInject::voltage;
         c.loop.control.pid.output_min = -1.0;
         c.loop.control.pid.output_max = 1.0;
         c.loop.control.pid.kp = 0.01;
         c.loop.control.pid.ki = 100.0;
         c.loop.control.low_pass_hz = 2000.0;
         return c;
       },
       4000},
      {"PidAlone",
       [] {
         FfctlConfig c = file_config("feedback.toml");
         c.loop.control.mode = ControlMode::feedback;
         c.loop.control.inject = ControlInject::voltage;
         c.loop.control.pid.output_min = 0.0;
         c.loop.control.pid.output_max = 10.0;
         c.loop.control.pid.kp = 0.02;
         c.loop.control.pid.ki = 200.0;
         return c;
       },
       4000},
      {"Ilc", [] { return file_config("scan-ilc.toml"); }, 10000},
      {"IlcErrorNotchFeedforward",
       [] {
         FfctlConfig c = file_config("scan-ilc.toml");
         c.loop.control.mode = ControlMode::feedforward;
         c.loop.control.ilc.error_notch = true;
         return c;
       },
       10000},
      {"IlcHeldByFault",
       [] { return with_fault(file_config("scan-ilc.toml"), FaultKind::nan_reading, 0.5, 0.01); }, 8000},
      {"FaultNanReading", [] { return with_fault(embedded_default_config(), FaultKind::nan_reading, 0.1, 0.01); }, 3000},
      {"FaultSensorDropout",
       [] { return with_fault(embedded_default_config(), FaultKind::sensor_dropout, 0.1, 0.01); }, 3000},
      {"FaultStuckDac", [] { return with_fault(embedded_default_config(), FaultKind::stuck_dac, 0.1, 0.0); }, 3000},
      {"FaultDriverError",
       [] { return with_fault(embedded_default_config(), FaultKind::driver_error, 0.1, 0.0); }, 3000},
      {"LateSamples",
       [] {
         FfctlConfig c = with_fault(embedded_default_config(), FaultKind::late_samples, 0.1, 0.05);
         c.sim.fault.late_by_s = 0.0003;
         return c;
       },
       3000},
      {"StartDisarmed",
       [] {
         FfctlConfig c = embedded_default_config();
         c.loop.start_armed = false;
         return c;
       },
       500},
      {"TrajectorySwitchAtStart", [] { return embedded_default_config(); }, 3000,
       [](ControlLoop& loop) {
         TrajectorySpec sines;
         sines.kind = TrajectoryKind::sines;
         sines.sines.offset_um = 7.0;
         sines.sines.amplitudes_um = {3.0, 1.0};
         sines.sines.frequencies_hz = {10.0, 27.0};
         ASSERT_TRUE(loop.submit_trajectory(Trajectory(sines)));
       }},
  };
  return all;
}

struct Golden {
  const char* name;
  std::uint64_t hash;
  std::size_t records;
  std::uint32_t flags_seen;  // every flag some sample carried: what the case exercises
};

// Recorded with the pre-split loop, commit cb9b0c8; the 14 cases on the embedded (rate-law)
// model recorded again when the rate law's fast path came (math.md §5.6: Table I's points from
// each sign-pattern interval's two parts, equal to derive()'s to round-off, test_rate_intervals):
// their record counts and flags stayed the same, and the four static-model cases' hashes too.
const Golden kGolden[] = {
    {"FeedforwardDefault", 0x7f316f65f8d1f0deull, 3833, 0x9},
    {"FeedforwardPreview", 0xfea0cc19b81210a0ull, 3829, 0x9},
    {"FeedforwardClassical", 0x2db464d088c2c8f0ull, 3831, 0x8069},
    {"SlewAndClampLimited", 0x901a738a0e4134c1ull, 3701, 0xe9},
    {"StopRampFromHigh", 0x19eeb791c23a853eull, 4179, 0x89},
    {"PidNotchDisplacement", 0x510925166692b735ull, 4469, 0x9},
    {"PidNotchVoltageLowPass", 0x8df480d2c0787962ull, 4468, 0x9},
    {"PidAlone", 0x367b637e0602bed9ull, 4403, 0x9},
    {"Ilc", 0x421f0394784f7a10ull, 10072, 0x89},
    {"IlcErrorNotchFeedforward", 0x4c60d0561a9f0d61ull, 10072, 0x89},
    {"IlcHeldByFault", 0x5d756522580762d9ull, 8001, 0x195},
    {"FaultNanReading", 0x51874af3d122f650ull, 3001, 0x115},
    {"FaultSensorDropout", 0xf4bb5ce92cb15c67ull, 3001, 0x115},
    {"FaultStuckDac", 0xb47816af3c2701dbull, 3001, 0x2015},
    {"FaultDriverError", 0x7b72566a8303c3acull, 3001, 0x2115},
    {"LateSamples", 0x8eb938e1d80254b7ull, 3833, 0x209},
    {"StartDisarmed", 0x9ab04b63bfb3911eull, 501, 0xa},
    {"TrajectorySwitchAtStart", 0xced44edbcd141e73ull, 3493, 0x4089},
};

TEST(LoopGolden, EveryTraceFieldMatchesThePreSplitLoop) {
  const bool print = std::getenv("PIHYST_GOLDEN_PRINT") != nullptr;
  for (const Case& c : cases()) {
    std::size_t records = 0;
    std::uint32_t seen = 0;
    const std::uint64_t h = run_hash(c, records, &seen);
    if (print) std::printf("    {\"%s\", 0x%016llxull, %zu, 0x%x},\n", c.name, static_cast<unsigned long long>(h), records, seen);
    const Golden* g = nullptr;
    for (const Golden& x : kGolden)
      if (std::strcmp(x.name, c.name) == 0) g = &x;
    if (!print) {
      ASSERT_NE(g, nullptr) << c.name << ": no golden hash";
      EXPECT_EQ(records, g->records) << c.name;
      EXPECT_EQ(h, g->hash) << c.name;
      EXPECT_EQ(seen, g->flags_seen) << c.name;
    }
  }
}

// The loop is deterministic unpaced: two runs of one case give one hash (else the golden
// comparison above would mean nothing).
TEST(LoopGolden, UnpacedRunsAreDeterministic) {
  const Case& c = cases()[8];  // ILC, feedback and notches: the most state
  std::size_t r1 = 0, r2 = 0;
  EXPECT_EQ(run_hash(c, r1), run_hash(c, r2));
  EXPECT_EQ(r1, r2);
}

}  // namespace
