#include "pihyst/repro/table2.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <stdexcept>
#include <thread>
#include <utility>

#include "pihyst/text/error_text.hpp"
#include "pihyst/identify/fit.hpp"
#include "pihyst/identify/layout.hpp"
#include "pihyst/rate_model.hpp"
#include "pihyst/runtime/loop.hpp"
#include "pihyst/runtime/plant_run.hpp"
#include "pihyst/runtime/rt_compensator.hpp"
#include "pihyst/text/number_text.hpp"

namespace pihyst::repro {
namespace {

namespace id = pihyst::identify;
using runtime::SimPlant;
using runtime::SimPlantConfig;

[[noreturn]] void bad(const std::string& field, double v, const std::string& why) {
  throw std::invalid_argument("table2." + field + " = " + text::number_text(v) + ": " + why);
}

// An identification record: a 0 -> 10 -> 0 V input triangle at `hz` from the virgin
// state, as a DAQ would take it (commanded D/A volts, measured displacement).
id::Record record_triangle(const runtime::SimPlantConfig& plant_cfg, double hz, double periods, double rate_hz) {
  const double dt = 1.0 / rate_hz;
  runtime::OpenLoopSampler plant(plant_cfg, dt);
  const auto n = static_cast<std::size_t>(std::llround(periods * rate_hz / hz));
  id::Record r;
  r.source = "sim plant, " + std::to_string(hz) + " Hz input triangle";
  r.t.reserve(n);
  r.x.reserve(n);
  r.z.reserve(n);
  for (std::size_t k = 0; k < n; ++k) {
    const double phase = std::fmod(static_cast<double>(k) * dt * hz, 1.0);
    const runtime::OpenLoopSample s = plant.sample(10.0 * (phase < 0.5 ? 2.0 * phase : 2.0 - 2.0 * phase));
    r.t.push_back(static_cast<double>(k) / rate_hz);
    r.x.push_back(s.dac_v);       // what the D/A put out (its code)
    r.z.push_back(s.reading_um);  // after one period at that voltage
  }
  return r;
}

id::FittedModel fit_or_throw(id::FitMethod method, const std::vector<id::Record>& recs, const id::FitOptions& fo,
                             const char* what) {
  try {
    return id::fit(method, recs, fo);
  } catch (const id::FitError& e) {
    throw std::runtime_error(std::string("table2: ") + what + " failed: " + e.what());
  }
}

io::ModelFile to_model_file(const id::FittedModel& m, const std::string& name, const std::string& description) {
  io::ModelFile mf;
  mf.name = name;
  mf.description = description;
  static_cast<OwnedModel<double>&>(mf) = m;  // play, dead zone, input range
  mf.rate_slopes = m.rate_slopes;
  // The round trip through the loader validates the result.
  return io::parse_model(io::to_toml(mf), name);
}

std::string signs_at(const io::ModelFile& m, double v) {
  std::string s;
  double acc = 0;
  for (std::size_t k = 0; k < m.play_weights.size(); ++k) {
    acc += affine_weight(m.play_weights[k], m.rate_slopes.empty() ? 0.0 : m.rate_slopes[k], v);
    s += acc > 0 ? '+' : acc < 0 ? '-' : '0';
  }
  return s;
}

Table2Row run_motion(const runtime::SimPlantConfig& plant_cfg, const io::ModelFile& model, Method method,
                     const runtime::TrajectorySpec& motion, double seconds, const Table2Options& o) {
  const runtime::PlantRun run = runtime::run_on_plant(plant_cfg, model, method, runtime::offline_loop(o.rate_hz, seconds), motion);
  Table2Row row;
  row.loop = run.loop;
  row.method = method == Method::classical ? "without-mapping"
               : method == Method::singularity_free ? "with-mapping"
                                                    : "preview";
  double sum_sq = 0;
  std::size_t count = 0;
  const std::vector<double>& truth = run.truth;
  for (const runtime::TraceSample& s : run.traces) {
    if (!(s.flags & runtime::trace_tracking)) continue;
    const auto i = static_cast<std::size_t>(s.index);
    if (i < truth.size()) {
      const double e = truth[i] - s.desired_um;
      sum_sq += e * e;
      ++count;
    }
    if (o.keep_traces) {
      row.t.push_back(static_cast<double>(s.index) / o.rate_hz);
      row.desired.push_back(s.desired_um);
      row.measured.push_back(s.measured_um);
    }
  }
  row.true_rms_um = count ? std::sqrt(sum_sq / static_cast<double>(count)) : 0.0;
  return row;
}

// z at 10 V and back at 0 V on the model's major loop (x: 0 -> 10 -> 0 -> 10). With a
// creep stage, what the loop reaches once the creep has settled: x runs 0 -> 10 -> 0 V
// triangles at triangle_hz (sampled at rate_hz) for 10 periods, the range of the 11th.
std::pair<double, double> major_loop_range(const io::ModelFile& m, double rate, const Table2Options& o) {
  RateDependentPiModel<double> g;  // Gamma_v (math.md §5) at the fixed rate
  if (Error e = g.configure(m.rate_params(1.0 / o.rate_hz))) throw std::runtime_error("table2: identified model: " + text::to_string(e));
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  if (m.has_creep()) {
    const auto n = static_cast<std::int64_t>(std::llround(o.rate_hz / o.triangle_hz));
    for (std::int64_t k = 0; k <= 11 * n; ++k) {
      const double phase = static_cast<double>(k % n) / static_cast<double>(n);
      const double z = g.step(10.0 * (phase < 0.5 ? 2.0 * phase : 2.0 - 2.0 * phase), rate);
      if (k >= 10 * n) {
        lo = std::min(lo, z);
        hi = std::max(hi, z);
      }
    }
    return {lo, hi};
  }
  for (int leg = 0; leg < 3; ++leg)
    for (int k = 0; k <= 1000; ++k) {
      const double x = leg % 2 == 0 ? 0.01 * k : 10.0 - 0.01 * k;
      const double z = g.step(x, rate);
      if (leg >= 1) {
        lo = std::min(lo, z);
        hi = std::max(hi, z);
      }
    }
  return {lo, hi};
}

}  // namespace

void Table2Options::validate() const {
  if (!(std::isfinite(rate_hz) && rate_hz >= 100 && rate_hz <= 100000)) bad("rate_hz", rate_hz, "must be in [100, 100000]");
  if (play_thresholds.size() < 2)
    throw std::invalid_argument("table2.play_thresholds: " + std::to_string(play_thresholds.size()) +
                                " given, at least two needed");
  for (std::size_t k = 0; k < play_thresholds.size(); ++k)
    if (!(std::isfinite(play_thresholds[k]) && (k == 0 ? play_thresholds[k] == 0 : play_thresholds[k] > play_thresholds[k - 1])))
      bad("play_thresholds[" + std::to_string(k) + "]", play_thresholds[k], "must start at 0 and increase");
  if (play_thresholds.size() > runtime::max_loop_plays || dead_zones < 1 || dead_zones > runtime::max_loop_dead_zones)
    throw std::invalid_argument("table2: " + std::to_string(play_thresholds.size()) + " play thresholds and " +
                                std::to_string(dead_zones) + " dead zones: the loop takes 1 to " +
                                std::to_string(runtime::max_loop_plays) + " plays and 1 to " +
                                std::to_string(runtime::max_loop_dead_zones) + " dead zones");
  if (identification_hz.size() < 2)
    throw std::invalid_argument("table2.identification_hz: " + std::to_string(identification_hz.size()) +
                                " speed(s) given, the rate law needs at least two");
  for (double f : identification_hz)
    if (!(std::isfinite(f) && f > 0 && f <= rate_hz / 100)) bad("identification_hz", f, "must be in (0, rate_hz / 100]");
  if (!(identification_periods >= 1 && identification_periods <= 100))
    bad("identification_periods", identification_periods, "must be in [1, 100]");
  if (!(triangle_hz > 0 && triangle_hz <= rate_hz / 100)) bad("triangle_hz", triangle_hz, "must be in (0, rate_hz / 100]");
  for (auto [f, v] : {std::pair<const char*, double>{"triangle_s", triangle_s}, {"ramps_s", ramps_s}, {"sines_s", sines_s}})
    if (!(std::isfinite(v) && v > 0 && v <= 60)) bad(f, v, "must be in (0, 60] s");
  if (!(std::isfinite(rate_filter_s) && rate_filter_s >= 0 && rate_filter_s <= 1))
    bad("rate_filter_s", rate_filter_s, "must be in [0, 1] s");
}

const Table2Row* Table2Result::row(const std::string& motion, const std::string& method) const {
  for (const Table2Row& r : rows)
    if (r.motion == motion && r.method == method) return &r;
  return nullptr;
}

double Table2Result::reduction(const std::string& motion) const {
  const Table2Row* without = row(motion, "without-mapping");
  const Table2Row* with = row(motion, "with-mapping");
  if (!without || !with || !(without->loop.rmse_um > 0)) return std::numeric_limits<double>::quiet_NaN();
  return (with->loop.rmse_um - without->loop.rmse_um) / without->loop.rmse_um;
}

Table2Result identify_on_plant(const runtime::SimPlantConfig& plant, const Table2Options& o) {
  o.validate();
  Table2Result res;

  // 1. Records: input triangles at several speeds, each from the virgin state.
  std::vector<id::Record> recs;
  double z_max = 0;
  for (std::size_t i = 0; i < o.identification_hz.size(); ++i) {
    runtime::SimPlantConfig c = plant;
    c.seed = o.seed * 1000 + i + 1;  // independent noise per record
    recs.push_back(record_triangle(c, o.identification_hz[i], o.identification_periods, o.rate_hz));
    for (double z : recs.back().z) z_max = std::max(z_max, z);
  }

  // 2. Identification: the rate law on the desired-output rate |dz/dt| (the compensator
  // knows it from the set-points), and a rate-independent fit of the fastest record.
  id::FitOptions fo;
  fo.play_thresholds = o.play_thresholds;
  fo.dz_output_thresholds = id::dead_zone_output_thresholds(o.dead_zones, z_max);
  fo.rate_signal = id::RateSignal::output;
  if (!o.creep_time_constants.empty()) {
    fo.creep.thresholds = o.play_thresholds;
    fo.creep.time_constants = o.creep_time_constants;
  }
  const id::FittedModel rate_fit = fit_or_throw(id::FitMethod::rate, recs, fo, "rate fit");
  res.model = to_model_file(rate_fit, "table2-identified-rate",
                            "identified by pihyst repro table2 from the simulated plant's records");
  res.model.rate.source = RateSource::desired_output;
  res.model.rate.sample_period = 1.0 / o.rate_hz;
  res.model.rate.time_constant = o.rate_filter_s;
  res.fit_rms_um = rate_fit.report.rms_error;
  res.fit_max_um = rate_fit.report.max_error;
  res.record_rates = rate_fit.report.record_velocities;
  res.sign_change_rate = rate_fit.report.sign_change_velocity;

  const std::size_t fastest = static_cast<std::size_t>(
      std::max_element(o.identification_hz.begin(), o.identification_hz.end()) - o.identification_hz.begin());
  const id::FittedModel fast_fit = fit_or_throw(id::FitMethod::equation_error, {recs[fastest]}, fo, "fit of the fastest record");
  res.model_fast = to_model_file(fast_fit, "table2-identified-fast",
                                 "identified by pihyst repro table2 from the fastest record");
  res.fast_fit_rms_um = fast_fit.report.rms_error;
  if (!res.record_rates.empty()) {
    res.sign_pattern_slow = signs_at(res.model, *std::min_element(res.record_rates.begin(), res.record_rates.end()));
    res.sign_pattern_fast = signs_at(res.model, *std::max_element(res.record_rates.begin(), res.record_rates.end()));
  }

  // 3. The motions, inside the identified model's major loop at the triangle's rate.
  const auto [lo, hi] = major_loop_range(res.model_fast, 0.0, o);
  res.z_low_um = lo;
  res.z_high_um = hi;
  return res;
}

Table2Motions table2_motions(const Table2Result& res, const Table2Options& o) {
  const double lo = res.z_low_um, hi = res.z_high_um;
  runtime::TrajectorySpec tri;
  tri.kind = runtime::TrajectoryKind::triangle;
  tri.triangle = {o.triangle_hz, lo, hi};
  runtime::TrajectorySpec ramps;
  ramps.kind = runtime::TrajectoryKind::ramps;
  ramps.ramps.seed = o.seed;
  ramps.ramps.z_min_um = lo;
  ramps.ramps.z_max_um = hi;
  ramps.ramps.velocity_min_um_s = 50.0;
  ramps.ramps.velocity_max_um_s = 2.0 * (hi - lo) * o.triangle_hz;  // up to the triangle's speed
  runtime::TrajectorySpec sines;
  sines.kind = runtime::TrajectoryKind::sines;
  const double mid = 0.5 * (lo + hi), half = 0.5 * (hi - lo);
  sines.sines.offset_um = mid;
  sines.sines.amplitudes_um = {0.5 * half, 0.28 * half, 0.14 * half};  // Fig. 19: varying frequency and amplitude
  sines.sines.frequencies_hz = {2.0, 5.3, 11.7};
  sines.sines.phases_rad = {-1.5707963267948966, -1.5707963267948966, -1.5707963267948966};
  return {tri, ramps, sines};
}

Table2Result table2(const Table2Options& o) {
  runtime::SimPlantConfig plant = runtime::SimPlantConfig::defaults();
  plant.seed = o.seed;
  Table2Result res = identify_on_plant(plant, o);
  const auto [tri, ramps, sines] = table2_motions(res, o);
  struct Motion {
    const char* name;
    runtime::TrajectorySpec spec;
    double seconds;
  };
  for (const Motion& m : {Motion{"triangle", tri, o.triangle_s}, Motion{"nonperiodic", ramps, o.ramps_s},
                          Motion{"sines", sines, o.sines_s}}) {
    for (Method method : {Method::classical, Method::singularity_free, Method::preview}) {
      const io::ModelFile& model = method == Method::preview ? res.model_fast : res.model;
      Table2Row r = run_motion(plant, model, method, m.spec, m.seconds, o);
      r.motion = m.name;
      res.rows.push_back(std::move(r));
    }
  }
  return res;
}

}  // namespace pihyst::repro
