#include "pihyst/repro/feedback.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "pihyst/repro/run_errors.hpp"
#include "pihyst/repro/table2.hpp"
#include "pihyst/runtime/loop.hpp"
#include "pihyst/runtime/plant_run.hpp"

namespace pihyst::repro {
namespace {

using runtime::ControlConfig;
using runtime::ControlInject;
using runtime::ControlMode;
using runtime::TrajectoryKind;
using runtime::TrajectorySpec;

struct Motion {
  const char* name;
  runtime::TrajectorySpec spec;
  double seconds;       // without ILC
  std::size_t period;   // samples; 0: not periodic
};

}  // namespace

// The window's rms (run_errors.hpp) into a row.
void window_errors(const runtime::PlantRun& run, std::int64_t from, std::int64_t to, FeedbackRow& row) {
  const WindowErrors w = repro::window_errors(run, from, to);
  row.rms_measured_um = w.rms_measured_um;
  row.rms_true_um = w.rms_true_um;
  row.max_true_um = w.max_true_um;
}

namespace {

// Time from sample `from` until |true error| stays within `band` up to sample `to`
// (exclusive); -1 when it never does.
double settling_s(const runtime::PlantRun& run, std::int64_t from, std::int64_t to, double band, double rate_hz) {
  std::int64_t last_out = from - 1;
  bool seen = false;
  for (const runtime::TraceSample& s : run.traces) {
    if (s.index < from || s.index >= to) continue;
    const auto i = static_cast<std::size_t>(s.index);
    if (i >= run.truth.size()) continue;
    seen = true;
    if (!(std::fabs(run.truth[i] - s.desired_um) <= band)) last_out = s.index;
  }
  if (!seen || last_out >= to - 1) return -1.0;
  return static_cast<double>(last_out + 1 - from) / rate_hz;
}

}  // namespace

const FeedbackRow* FeedbackStudy::row(const std::string& motion, const std::string& config, std::uint64_t periods) const {
  for (const FeedbackRow& r : rows)
    if (r.motion == motion && r.config == config && r.ilc_periods == periods) return &r;
  return nullptr;
}

runtime::ControlConfig feedback_ff_pid(int sensor_delay_samples) {
  runtime::ControlConfig fp;
  fp.mode = runtime::ControlMode::both;
  fp.inject = runtime::ControlInject::displacement;
  fp.sensor_delay_samples = sensor_delay_samples;
  fp.pid.ki = 1000.0;
  fp.pid.kp = fp.pid.ki / 15000.0;
  fp.pid.derivative_filter_s = 1e-4;
  fp.pid.output_min = -3.0;
  fp.pid.output_max = 3.0;
  fp.pid.back_calculation = 1000.0;
  fp.notch.frequencies_hz = {1000.0};
  fp.notch.depths_db = {20.0};
  fp.notch.widths_hz = {500.0};
  return fp;
}

runtime::ControlConfig feedback_ff_pid_learning(int sensor_delay_samples) {
  runtime::ControlConfig fl = feedback_ff_pid(sensor_delay_samples);
  fl.pid.ki = 100.0;
  fl.pid.kp = fl.pid.ki / 15000.0;
  return fl;
}

runtime::IlcConfig feedback_ilc() {
  runtime::IlcConfig ilc;
  ilc.enabled = true;
  ilc.gain = 0.3;
  ilc.lead_samples = 1;
  ilc.q_taps = 63;
  ilc.q_cutoff_hz = 500.0;
  return ilc;
}

runtime::SimPlantConfig feedback_plant(std::uint64_t seed) {
  runtime::SimPlantConfig p = runtime::SimPlantConfig::defaults();
  p.seed = seed;
  p.dynamics = true;
  p.natural_frequency_hz = 1000.0;
  p.damping_ratio = 0.05;
  p.sensor_delay_samples = 1;
  p.creep.enabled = true;  // the logarithmic creep of [backend.sim.creep] at its defaults (math.md §8.6)
  return p;
}

FeedbackStudy feedback_study(const FeedbackStudyOptions& o) {
  FeedbackStudy st;
  st.plant = feedback_plant(o.seed);
  Table2Options t2;
  t2.seed = o.seed;
  t2.rate_hz = o.rate_hz;
  t2.creep_time_constants = {1e-3, 1e-2, 1e-1, 1.0, 10.0};  // as `pihyst identify --creep 12`
  const Table2Result id = identify_on_plant(st.plant, t2);
  st.model = id.model;
  st.model.name = "feedback-identified-creep";
  st.model.description =
      "identified by pihyst repro feedback --seed " + std::to_string(o.seed) +
      " from the records of the simulated plant with the 1 kHz resonance, one sample of sensor delay and creep";
  const Table2Motions m2 = table2_motions(id, t2);
  st.z_low_um = id.z_low_um;
  st.z_high_um = id.z_high_um;
  const double lo = id.z_low_um, hi = id.z_high_um, mid = 0.5 * (lo + hi), half = 0.5 * (hi - lo);

  // The controllers. FF + PID: the PID's output (um) before the inverse, which makes the
  // loop close to unity gain below the resonance; a notch on the resonance.
  // One tuning rule for both configurations (docs/feedback.md): kp = ki / 15000, and ki the
  // largest of the grid 500, 750, 1000, 1500, 2250 /s (the PID alone: divided by the mean
  // slope) whose 1.5 x still settles on every motion - a gain margin of 1.5 measured on the
  // plant. Measured: 1500 settles for both and 2250 oscillates for both, so 1000 for both.
  st.ff_pid = feedback_ff_pid(st.plant.sensor_delay_samples);
  const runtime::ControlConfig& fp = st.ff_pid;
  // The PID alone drives the D/A: the same loop shape with the gains divided by the plant's
  // mean slope (um per D/A volt over its major loop).
  runtime::ControlConfig& pa = st.pid_alone;
  pa = fp;
  pa.mode = runtime::ControlMode::feedback;
  pa.inject = runtime::ControlInject::voltage;
  const double slope = (hi - lo) / 10.0;
  pa.pid.kp = fp.pid.kp / slope;
  pa.pid.ki = fp.pid.ki / slope;
  pa.pid.output_min = 0.0;
  pa.pid.output_max = 10.0;

  // The learning configuration (configs/scan-ilc.toml): the PID is there for what does not
  // repeat (the load step), the ILC removes what does; the PID's gain passes sensor noise to
  // the true position (~0.005-0.007 um at ki = 1000/s) that the ILC cannot remove, so it is
  // slower: ki = 100 /s, kp = ki / 15000 as above. ILC: the P-type law, gamma 0.3,
  // delta 1, Q 63 taps at 500 Hz. Swept on the raster, seeds 1-5 (docs/feedback.md).
  st.ff_pid_learning = feedback_ff_pid_learning(st.plant.sensor_delay_samples);
  const runtime::ControlConfig& fl = st.ff_pid_learning;
  st.ilc = feedback_ilc();

  // The motions. The raster (the learning scan): a 20 Hz triangle, 12 um peak to peak about
  // the middle, turnarounds rounded over 0.8 of each half-period, so that the plant reverses
  // at 114-142 V/s (within the paper's validated 160 V/s) although it scans at up to ~480 V/s.
  runtime::TrajectorySpec raster;
  raster.kind = runtime::TrajectoryKind::triangle;
  raster.triangle.frequency_hz = 20.0;
  raster.triangle.z_min_um = mid - 6.0;
  raster.triangle.z_max_um = mid + 6.0;
  raster.triangle.turnaround = 0.8;
  runtime::TrajectorySpec scan;
  scan.kind = runtime::TrajectoryKind::sines;
  scan.sines.offset_um = mid;
  scan.sines.amplitudes_um = {0.3 * half, 0.1 * half};
  scan.sines.frequencies_hz = {50.0, 150.0};
  scan.sines.phases_rad = {-1.5707963267948966, 0.0};
  runtime::TrajectorySpec step;
  step.kind = runtime::TrajectoryKind::csv;
  step.csv.t = {0.0, 0.05, 0.05 + 1.0 / o.rate_hz, 0.6};
  step.csv.z = {0.0, 0.0, 10.0, 10.0};
  const double disturbance_s = 0.3;
  const auto P = [&](double hz) { return static_cast<std::size_t>(std::llround(o.rate_hz / hz)); };
  const Motion motions[] = {
      {"triangle-8hz", m2.triangle, 11.0 / 8.0, P(8.0)},
      {"raster-20hz", raster, 11.0 / 20.0, P(20.0)},
      {"scan-50hz", scan, 11.0 / 50.0, P(50.0)},
      {"nonperiodic", m2.nonperiodic, 1.0, 0},
      {"step-disturbance", step, 0.6, 0},
  };
  st.settle_band_um = 0.2;  // 2 % of the 10 um step
  const auto steps = [&](double s) { return static_cast<std::int64_t>(std::llround(s * o.rate_hz)); };
  for (const Motion& m : motions) {
    runtime::SimPlantConfig plant = st.plant;
    if (m.period == 0 && std::string(m.name) == "step-disturbance") plant.disturbance = {true, disturbance_s, -1.0};
    struct Config {
      const char* name;
      runtime::ControlConfig control;
    };
    runtime::ControlConfig ff;  // feed-forward alone
    for (const Config& c : {Config{"pid", pa}, Config{"ff", ff}, Config{"ff+pid", fp}, Config{"ff+pid-learning", fl}}) {
      const runtime::PlantRun run =
          runtime::run_on_plant(plant, st.model, Method::singularity_free, runtime::offline_loop(o.rate_hz, m.seconds, c.control), m.spec);
      FeedbackRow r;
      r.motion = m.name;
      r.config = c.name;
      // periodic: periods 2..11 (the first one's transient left out); else the whole run
      // (the step: from 10 ms after the step on; its settling is reported apart)
      const std::int64_t from = m.period ? static_cast<std::int64_t>(m.period)
                                         : (std::string(m.name) == "step-disturbance" ? steps(0.06) : 0);
      const std::int64_t to = steps(m.seconds);
      window_errors(run, from, to, r);
      r.window_start_s = static_cast<double>(from) / o.rate_hz;
      r.window_end_s = static_cast<double>(to) / o.rate_hz;
      if (std::string(m.name) == "step-disturbance") {
        r.settle_step_s = settling_s(run, steps(0.05), steps(disturbance_s), st.settle_band_um, o.rate_hz);
        r.settle_disturbance_s = settling_s(run, steps(disturbance_s), to, st.settle_band_um, o.rate_hz);
      }
      r.sensor_floor_um = sensor_floor(run, from, to, st.plant.sensor_delay_samples);
      if (std::string(m.name) == "raster-20hz" && std::string(c.name) == "ff") st.sensor_floor_um = r.sensor_floor_um;
      st.rows.push_back(r);
    }
    if (m.period == 0) continue;
    st.ilc.period_samples = m.period;
    // FF + PID + ILC (and, for comparison, FF + ILC without the PID): one run to the longest
    // count each; a window is the period after N learnt.
    for (const char* name : {"ff+pid+ilc", "ff+ilc"}) {
      runtime::ControlConfig fi = fl;
      if (std::string(name) == "ff+ilc") fi.mode = runtime::ControlMode::feedforward;
      fi.ilc = st.ilc;
      fi.ilc.period_samples = m.period;
      const std::uint64_t longest = *std::max_element(o.ilc_periods.begin(), o.ilc_periods.end());
      const double seconds = static_cast<double>(longest + 1) * static_cast<double>(m.period) / o.rate_hz;
      const runtime::PlantRun run =
          runtime::run_on_plant(plant, st.model, Method::singularity_free, runtime::offline_loop(o.rate_hz, seconds, fi), m.spec);
      for (std::uint64_t n : o.ilc_periods) {
        FeedbackRow r;
        r.motion = m.name;
        r.config = name;
        r.ilc_periods = n;
        const auto from = static_cast<std::int64_t>(n * m.period), to = from + static_cast<std::int64_t>(m.period);
        window_errors(run, from, to, r);
        r.window_start_s = static_cast<double>(from) / o.rate_hz;
        r.window_end_s = static_cast<double>(to) / o.rate_hz;
        r.ilc_holds = run.loop.control.ilc_holds;
        r.sensor_floor_um = sensor_floor(run, from, to, st.plant.sensor_delay_samples);
        st.rows.push_back(r);
      }
    }
  }
  return st;
}

}  // namespace pihyst::repro
