#include "pihyst/repro/xy.hpp"

#include <cmath>
#include <stdexcept>

#include "pihyst/identify_tool/coupled_identify.hpp"
#include "pihyst/repro/feedback.hpp"
#include "pihyst/repro/run_errors.hpp"
#include "pihyst/runtime/plant_run.hpp"

namespace pihyst::repro {
namespace {

// A 0-10-0 V input triangle at hz, sample k at k / rate_hz (Table II's record input).
double input_triangle(double hz, std::size_t k, double rate_hz) {
  const double phase = std::fmod(static_cast<double>(k) / rate_hz * hz, 1.0);
  return 10.0 * (phase < 0.5 ? 2.0 * phase : 2.0 - 2.0 * phase);
}

}  // namespace

const XyRow* XyStudy::row(const std::string& config, const std::string& axis) const {
  for (const XyRow& r : rows)
    if (r.config == config && r.axis == axis) return &r;
  return nullptr;
}

XyStudy xy_study(const XyStudyOptions& o) {
  XyStudy st;
  const std::size_t a = 2;
  for (std::size_t i = 0; i < a; ++i) {
    runtime::SimPlantConfig p = feedback_plant(o.seed * 10 + i);  // each axis its own noise
    st.plant.push_back(p);
  }
  st.coupling_true = {1.0, o.coupling, o.coupling, 1.0};

  // 1. Records: both axes at once, each an input triangle from the virgin state, at
  // frequencies whose ratios are not whole numbers (so that one axis's displacement is not
  // a function of the other's: K's off-diagonals need them apart), as Table II's speeds
  // (1-8 Hz) on x and the same span on y; each record 3 periods of its slower axis.
  const double fx[] = {1.0, 2.0, 4.0, 6.0, 8.0};
  const double fy[] = {2.7, 4.9, 1.3, 8.3, 6.1};
  std::vector<identify_tool::AxesRecord> recs;
  for (std::size_t r = 0; r < 5; ++r) {
    std::vector<runtime::SimPlantConfig> plants = st.plant;
    for (std::size_t i = 0; i < a; ++i) plants[i].seed = o.seed * 1000 + 10 * r + i + 1;  // independent noise per record
    const auto n = static_cast<std::size_t>(std::llround(3.0 * o.rate_hz / std::min(fx[r], fy[r])));
    std::vector<std::vector<double>> x(a, std::vector<double>(n));
    for (std::size_t k = 0; k < n; ++k) {
      x[0][k] = input_triangle(fx[r], k, o.rate_hz);
      x[1][k] = input_triangle(fy[r], k, o.rate_hz);
    }
    const runtime::AxesOpenLoopRun run = runtime::sample_axes(plants, st.coupling_true, x, 1.0 / o.rate_hz);
    identify_tool::AxesRecord rec;
    rec.source = "sim XY stage, record " + std::to_string(r + 1);
    for (std::size_t k = 0; k < n; ++k) rec.t.push_back(static_cast<double>(k) / o.rate_hz);
    rec.x = run.dac_v;        // what the D/As put out (their codes)
    rec.z = run.reading_um;   // after one period at those voltages
    recs.push_back(std::move(rec));
  }

  // 2. Identification as repro feedback's (the rate law on the set-points' rate, Table II's
  // play layout, a creep stage with one threshold per play and tau one per decade), per
  // axis on w = K⁻¹ z, and K (math.md §9.6). The sensors read 0 at rest before the records.
  identify_tool::IdentifySettings s;
  s.method = "rate";
  s.thresholds = {0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.2, 1.6, 2.4, 3.2, 4, 5};
  s.dead_zones = 3;
  s.creep = s.thresholds.size();
  s.creep_time_constants = {1e-3, 1e-2, 1e-1, 1.0, 10.0};
  s.z_offset = 0.0;
  s.no_hold_check = true;  // the records have no holds
  s.name = "xy";
  const identify_tool::CoupledIdentified id = identify_tool::identify_coupled(recs, s, "the XY stage's records");
  st.coupling_identified = id.coupling;
  st.coupling_condition_number = id.condition_number;
  st.fit_rms_um = id.rms_error;
  for (std::size_t i = 0; i < a; ++i) {
    io::ModelFile m = id.axes[i].model;
    m.name = i == 0 ? "xy-identified-x" : "xy-identified-y";
    m.rate.time_constant = 0.002;  // the compensator's |dz/dt| low-pass, as Table II's (a tuning)
    st.models.push_back(io::parse_model(io::to_toml(m), m.name));
  }

  // 3. The raster: x a 20 Hz line-rate triangle 12 um peak to peak (repro feedback's
  // raster-20hz, turnarounds rounded over 0.8 of each half-line), y a ramp over 4 lines up
  // and 4 down (a 2.5 Hz triangle), both in the middle of the plant's range (repro
  // feedback's 0.668-15.652 um) with K's 3 % of the other axis's travel in reserve.
  st.line_rate_hz = 20.0;
  st.lines = 4;
  st.z_min_um = 2.16;
  st.z_max_um = 14.16;
  runtime::TrajectorySpec fast, slow;
  fast.kind = slow.kind = runtime::TrajectoryKind::raster;
  for (runtime::TrajectorySpec* t : {&fast, &slow}) {
    t->raster.line_rate_hz = st.line_rate_hz;
    t->raster.lines = static_cast<long long>(st.lines);
    t->raster.z_min_um = st.z_min_um;
    t->raster.z_max_um = st.z_max_um;
    t->raster.turnaround = 0.8;
  }
  fast.raster.axis = runtime::RasterAxis::fast;
  slow.raster.axis = runtime::RasterAxis::slow;
  slow.raster.slow = runtime::RasterSlow::ramp;
  st.frame_samples = static_cast<std::size_t>(std::llround(fast.raster.frame_period_s() * o.rate_hz));
  const auto P = static_cast<std::int64_t>(st.frame_samples);

  // The controllers: repro feedback's, per axis (docs/feedback.md).
  runtime::ControlConfig ff;
  ff.sensor_delay_samples = st.plant[0].sensor_delay_samples;  // the measured error aligned
  const runtime::ControlConfig fp = feedback_ff_pid(st.plant[0].sensor_delay_samples);
  runtime::ControlConfig fl = feedback_ff_pid_learning(st.plant[0].sensor_delay_samples);  // slow PID + ILC
  fl.ilc = feedback_ilc();
  fl.ilc.period_samples = st.frame_samples;

  struct Config {
    const char* name;
    runtime::ControlConfig control;
    bool decouple;
    std::uint64_t frames_learnt;  // ILC: the window is the frame after these
  };
  const Config configs[] = {{"ff-uncoupled", ff, false, 0}, {"ff", ff, true, 0}, {"ff+pid", fp, true, 0},
                            {"ff+pid+ilc", fl, true, o.ilc_periods}};
  const char* axis_names[] = {"x", "y"};
  const char* motions[] = {"raster-fast", "raster-slow"};
  for (const Config& c : configs) {
    // without ILC: frames 1-3 (the first one's transient left out); with it: the frame after N
    const std::int64_t from = c.frames_learnt ? static_cast<std::int64_t>(c.frames_learnt) * P : P;
    const std::int64_t to = c.frames_learnt ? from + P : 4 * P;
    std::vector<runtime::CoupledAxisRun> axes;
    for (std::size_t i = 0; i < a; ++i) axes.push_back({st.plant[i], st.models[i], c.control, i == 0 ? fast : slow});
    const runtime::CoupledPlantRun run = runtime::run_on_coupled_plant(
        axes, st.coupling_true, c.decouple ? st.coupling_identified : std::vector<double>{}, Method::singularity_free,
        runtime::offline_loop(o.rate_hz, static_cast<double>(to) / o.rate_hz, c.control));
    for (std::size_t i = 0; i < a; ++i) {
      const runtime::PlantRun ax = axis_run(run, i);
      const WindowErrors w = window_errors(ax, from, to);
      XyRow r;
      r.config = c.name;
      r.axis = axis_names[i];
      r.motion = motions[i];
      r.ilc_periods = c.frames_learnt;
      r.window_start_s = static_cast<double>(from) / o.rate_hz;
      r.window_end_s = static_cast<double>(to) / o.rate_hz;
      r.rms_true_um = w.rms_true_um;
      r.rms_measured_um = w.rms_measured_um;
      r.max_true_um = w.max_true_um;
      r.sensor_floor_um = sensor_floor(ax, from, to, st.plant[i].sensor_delay_samples);
      st.rows.push_back(r);
    }
  }
  return st;
}

}  // namespace pihyst::repro
