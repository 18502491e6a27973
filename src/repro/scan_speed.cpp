#include "pihyst/repro/scan_speed.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include "pihyst/identify/dynamics.hpp"
#include "pihyst/rate_model.hpp"
#include "pihyst/repro/run_errors.hpp"
#include "pihyst/repro/table2.hpp"
#include "pihyst/runtime/plant_run.hpp"

namespace pihyst::repro {

const FeedbackRow* ScanSpeedStudy::row(const std::string& motion, const std::string& config, std::uint64_t periods) const {
  for (const FeedbackRow& r : rows)
    if (r.motion == motion && r.config == config && r.ilc_periods == periods) return &r;
  return nullptr;
}

runtime::SimPlantConfig scan_speed_plant(std::uint64_t seed) {
  runtime::SimPlantConfig p = feedback_plant(seed);
  p.natural_frequency_hz = 400.0;
  p.damping_ratio = 0.05;
  p.max_rate_v_per_s = 160.0;  // the paper's validated rate: beyond it the weights saturate (math.md §5.7)
  return p;
}

namespace {

// A record of steps (x held 20 ms at each of 50 seeded levels in the middle of the input
// range): they excite the resonance (math.md §7.4).
identify::DynamicsRecord step_record(const runtime::SimPlantConfig& plant, const io::ModelFile& model, double rate_hz,
                                     std::uint64_t seed) {
  runtime::OpenLoopSampler s(plant, 1.0 / rate_hz);
  std::mt19937_64 rng(seed * 7919 + 17);
  std::uniform_real_distribution<double> level(0.3 * model.input_max, 0.7 * model.input_max);
  const auto hold = static_cast<std::size_t>(std::llround(0.02 * rate_hz));
  std::vector<double> x;
  for (int i = 0; i < 50; ++i) x.insert(x.end(), hold, level(rng));
  // the model's output for these inputs: its quasi-static displacement (rate 0: a step's
  // rate is no scan's; the creep of the model included)
  RateModelParams<double> p = model.rate_params(1.0 / rate_hz);
  RateDependentPiModel<double> m;
  if (Error e = m.configure(p)) throw std::runtime_error(std::string("scan-speed: the identified model: ") + e.field);
  identify::DynamicsRecord r;
  r.source = "scan-speed steps";
  for (double xi : x) {
    const runtime::OpenLoopSample o = s.sample(xi);
    r.z_static.push_back(m.step(o.dac_v, 0.0));
    r.z.push_back(o.reading_um - model.output_offset);
  }
  r.fit_from = hold;  // the first hold: the plays leave their virgin state
  return r;
}

}  // namespace

ScanSpeedStudy scan_speed_setup(const ScanSpeedOptions& o) {
  ScanSpeedStudy st;
  st.plant = scan_speed_plant(o.seed);
  Table2Options t2;
  t2.seed = o.seed;
  t2.rate_hz = o.rate_hz;
  t2.creep_time_constants = {1e-3, 1e-2, 1e-1, 1.0, 10.0};
  const Table2Result id = identify_on_plant(st.plant, t2);
  st.model = id.model;
  st.model.name = "scan-speed-identified";
  st.model.description = "identified by pihyst repro scan-speed --seed " + std::to_string(o.seed) +
                         " from the records of the simulated plant with the 400 Hz resonance";
  // the law's range is the records' (math.md §5.7)
  if (!id.record_rates.empty()) st.model.rate.max_rate = *std::max_element(id.record_rates.begin(), id.record_rates.end());
  st.z_low_um = id.z_low_um;
  st.z_high_um = id.z_high_um;

  identify::DynamicsOptions dopt;
  dopt.sample_period = 1.0 / o.rate_hz;
  const identify::DynamicsFit fit = identify::fit_dynamics({step_record(st.plant, st.model, o.rate_hz, o.seed)}, dopt);
  st.dynamics = {fit.natural_frequency_hz, fit.damping_ratio, fit.delay_samples, fit.natural_frequency_se_hz,
                 fit.rms_residual_um, fit.rms_dynamic_um};
  const double f0 = st.dynamics.natural_frequency_hz;

  // FF + PID: feedback.cpp's loop shape, its gain scaled to the lower resonance (ki in
  // proportion to f0: the 1 kHz plant's 1000 /s), kp = ki / 15000, a notch on the
  // identified resonance.
  runtime::ControlConfig& fp = st.ff_pid;
  fp.mode = runtime::ControlMode::both;
  fp.inject = runtime::ControlInject::displacement;
  fp.sensor_delay_samples = static_cast<int>(st.dynamics.delay_samples);
  fp.pid.ki = 1000.0 * f0 / 1000.0;
  fp.pid.kp = fp.pid.ki / 15000.0;
  fp.pid.derivative_filter_s = 1e-4;
  fp.pid.output_min = -3.0;
  fp.pid.output_max = 3.0;
  fp.pid.back_calculation = 1000.0;
  fp.notch.frequencies_hz = {f0};
  fp.notch.depths_db = {20.0};
  fp.notch.widths_hz = {0.5 * f0};
  // The learning: a slower PID (ki / 10, as feedback.cpp's learning configuration) and the
  // ILC on the inverse of the identified resonance, zero-phase (control/ilc.hpp).
  runtime::ControlConfig& fl = st.learning;
  fl = fp;
  fl.pid.ki = fp.pid.ki / 10.0;
  fl.pid.kp = fl.pid.ki / 15000.0;
  fl.ilc.enabled = true;
  // gamma 0.6, Q 63 taps at 700 Hz: swept on seeds 1-3 over gamma 0.4, 0.6, Q 31/63 taps at
  // 700/1000/1300 Hz (docs/feedback.md "Scan speed"); L's gain grows as (f / f0)^2 above the
  // resonance, so Q must cut the sensor noise there. Lead 1: the loop's own sample (the
  // sensor delay is aligned by sensor_delay_samples).
  fl.ilc.gain = 0.6;
  fl.ilc.lead_samples = 1;
  fl.ilc.q_taps = 63;
  fl.ilc.q_cutoff_hz = 700.0;
  fl.ilc.plant_resonance_hz = f0;
  fl.ilc.plant_damping = st.dynamics.damping_ratio;

  const double lo = id.z_low_um, hi = id.z_high_um, mid = 0.5 * (lo + hi), half = 0.5 * (hi - lo);
  const auto P = [&](double hz) { return static_cast<std::size_t>(std::llround(o.rate_hz / hz)); };
  for (double hz : {20.0, 50.0, 100.0}) {
    runtime::TrajectorySpec r;
    r.kind = runtime::TrajectoryKind::triangle;
    r.triangle.frequency_hz = hz;
    r.triangle.z_min_um = mid - 6.0;
    r.triangle.z_max_um = mid + 6.0;
    r.triangle.turnaround = 0.8;
    st.motions.push_back({"raster-" + std::to_string(static_cast<int>(hz)) + "hz", r, P(hz)});
  }
  runtime::TrajectorySpec sines;
  sines.kind = runtime::TrajectoryKind::sines;
  sines.sines.offset_um = mid;
  sines.sines.amplitudes_um = {0.3 * half, 0.1 * half};
  sines.sines.frequencies_hz = {50.0, 150.0};
  sines.sines.phases_rad = {-1.5707963267948966, 0.0};
  st.motions.push_back({"sines-50hz", sines, P(50.0)});
  return st;
}

runtime::PlantRun scan_speed_learning_run(const ScanSpeedStudy& st, const ScanSpeedMotion& m, std::uint64_t periods,
                                          double rate_hz) {
  runtime::ControlConfig c = st.learning;
  c.ilc.period_samples = m.period_samples;
  const double seconds = static_cast<double>(periods) * static_cast<double>(m.period_samples) / rate_hz;
  return runtime::run_on_plant(st.plant, st.model, Method::singularity_free, runtime::offline_loop(rate_hz, seconds, c), m.spec);
}

ScanSpeedStudy scan_speed_study(const ScanSpeedOptions& o) {
  ScanSpeedStudy st = scan_speed_setup(o);
  const int delay = st.plant.sensor_delay_samples;
  for (const ScanSpeedMotion& m : st.motions) {
    const auto period = static_cast<std::int64_t>(m.period_samples);
    // ff, ff+pid: 11 periods, the first one's transient left out
    const runtime::ControlConfig ff;
    for (const auto& [name, control] : {std::pair<const char*, runtime::ControlConfig>{"ff", ff}, {"ff+pid", st.ff_pid}}) {
      const double seconds = 11.0 * static_cast<double>(m.period_samples) / o.rate_hz;
      const runtime::PlantRun run =
          runtime::run_on_plant(st.plant, st.model, Method::singularity_free, runtime::offline_loop(o.rate_hz, seconds, control), m.spec);
      FeedbackRow r;
      r.motion = m.name;
      r.config = name;
      window_errors(run, period, 11 * period, r);
      r.window_start_s = static_cast<double>(period) / o.rate_hz;
      r.window_end_s = static_cast<double>(11 * period) / o.rate_hz;
      r.sensor_floor_um = sensor_floor(run, period, 11 * period, delay);
      st.rows.push_back(r);
    }
    // ff+pid+ilc: one run; a row is the period after n learnt
    const std::uint64_t longest = *std::max_element(o.ilc_periods.begin(), o.ilc_periods.end());
    const runtime::PlantRun run = scan_speed_learning_run(st, m, longest + 1, o.rate_hz);
    for (std::uint64_t n : o.ilc_periods) {
      FeedbackRow r;
      r.motion = m.name;
      r.config = "ff+pid+ilc";
      r.ilc_periods = n;
      const auto from = static_cast<std::int64_t>(n) * period, to = from + period;
      window_errors(run, from, to, r);
      r.window_start_s = static_cast<double>(from) / o.rate_hz;
      r.window_end_s = static_cast<double>(to) / o.rate_hz;
      r.ilc_holds = run.loop.control.ilc_holds;
      r.sensor_floor_um = sensor_floor(run, from, to, delay);
      st.rows.push_back(r);
    }
  }
  return st;
}

}  // namespace pihyst::repro
