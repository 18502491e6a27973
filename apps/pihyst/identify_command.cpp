#include "identify_command.hpp"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "pihyst/identify/fit.hpp"
#include "pihyst/number_text.hpp"
#include "pihyst/identify/layout.hpp"
#include "pihyst/io/atomic_file.hpp"
#include "pihyst/io/csv.hpp"
#include "pihyst/input_range_text.hpp"
#include "pihyst/io/model_file.hpp"
#include "cli_values.hpp"
#include "plot.hpp"

namespace pihyst::app {
namespace {

namespace io = pihyst::io;
namespace id = pihyst::identify;
using nlohmann::json;

// A progress bar on stderr, only when stderr is a terminal and the fit is long.
class Progress {
 public:
  explicit Progress(std::size_t samples) : on_(samples > 100000 && ::isatty(STDERR_FILENO) == 1) {}
  ~Progress() {
    if (on_ && drawn_) std::fputs("\r\033[K", stderr);
  }
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;
  void operator()(double f) {
    if (!on_) return;
    const int pct = static_cast<int>(std::clamp(f, 0.0, 1.0) * 100.0);
    if (pct == last_) return;
    last_ = pct;
    drawn_ = true;
    const int width = 40, filled = pct * width / 100;
    std::fprintf(stderr, "\ridentify [%.*s%*s] %3d%%", filled, "########################################",
                 width - filled, "", pct);
    std::fflush(stderr);
  }
  bool enabled() const { return on_; }

 private:
  bool on_;
  bool drawn_ = false;
  int last_ = -1;
};

id::FitMethod parse_method(const std::string& m) {
  if (m == "constrained") return id::FitMethod::constrained;
  if (m == "output-error") return id::FitMethod::output_error;
  if (m == "rate") return id::FitMethod::rate;
  return id::FitMethod::equation_error;
}

id::Constraints parse_constraints(const std::string& c) {
  if (c == "kuhnen") return id::Constraints::kuhnen;
  if (c == "none") return id::Constraints::none;
  return id::Constraints::invertibility;
}

std::string joined(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

}  // namespace

CLI::App* add_identify_command(CLI::App& app, IdentifyOptions& o) {
  auto* c = app.add_subcommand("identify", "Fit a model file (TOML) to measured records t,x,z (s, V, um)");
  c->add_option("--data", o.data, "Record CSV with columns t,x,z (repeat for several records)")->required();
  c->add_option("--plays", o.plays, "Number of play operators N")->check(pihyst::app::integer_in<std::size_t>(1, 200));
  c->add_option("--dead-zones", o.dead_zones, "Number of dead-zone operators M")->check(pihyst::app::integer_in<std::size_t>(1, 50));
  c->add_option("--method", o.method, "ls | constrained | output-error | rate")
      ->check(pihyst::app::one_of({"ls", "constrained", "output-error", "rate"}));
  c->add_option("--out", o.out, "Model file to write (TOML)")->required();
  c->add_option("--report", o.report, "Draw measured vs fitted loops and the error to this PNG");
  c->add_option("--layout", o.layout, "Play thresholds: one-sided (r_n = input max / 2, the paper) | uniform")
      ->check(pihyst::app::one_of({"one-sided", "uniform"}));
  c->add_option("--thresholds", o.thresholds, "Explicit play thresholds r (V), instead of --layout/--plays")
      ->check(pihyst::app::finite_number());
  c->add_option("--dz-thresholds", o.dz_thresholds,
                "Explicit inverse dead-zone thresholds d' on the displacement axis (um), overrides --dead-zones")
      ->check(pihyst::app::finite_number());
  c->add_option("--constraints", o.constraints, "constrained/output-error: invertibility (S_k >= eps) | kuhnen | none")
      ->check(pihyst::app::one_of({"invertibility", "kuhnen", "none"}));
  c->add_option("--dead-zone-weight", o.dead_zone_weight, "Normalisation: the first dead-zone weight ws_0 (default 1)")
      ->check(pihyst::app::finite_number());
  c->add_flag("--free-thresholds", o.free_thresholds, "output-error: also fit the thresholds (kept increasing)");
  c->add_option("--rate-signal", o.rate_signal, "rate: velocity of the output z (default) or of the input x")
      ->check(pihyst::app::one_of({"output", "input"}));
  c->add_option("--input-min", o.input_min, "Lowest input (V), default 0")
      ->check(pihyst::app::finite_number());
  c->add_option("--input-max", o.input_max, "Highest input (V), default 10")
      ->check(pihyst::app::finite_number());
  c->add_option("--max-evaluations", o.max_evaluations, "NLopt evaluation limit")->check(pihyst::app::integer_in<int>(1, 1000000));
  c->add_option("--name", o.name, "Model name written to the file");
  c->add_option("--creep", o.creep,
                "Creep operators (math.md §8): N thresholds in the plays' layout (0: none); needs a uniform time column")
      ->check(pihyst::app::integer_in<std::size_t>(0, 200));
  c->add_option("--creep-time-constants", o.creep_time_constants,
                "Creep time constants tau (s, comma-separated; default one per decade, 1e-3 ... 10)")
      ->delimiter(',')
      ->check(pihyst::app::finite_number());
  c->add_option("--creep-weights", o.creep_weights,
                "per-tau (one weight per threshold and tau, default) | averaged (one per threshold, Kuhnen's form)")
      ->check(pihyst::app::one_of({"per-tau", "averaged"}));
  c->add_option("--creep-ridge", o.creep_ridge,
                "Ridge on the column-scaled creep weights (default 1e-4; 0: plain least squares)")
      ->check(pihyst::app::finite_number());
  return c;
}

int run_identify(const IdentifyOptions& o, const std::string& argv0) {
  // Options that say the same thing twice must agree (no silent override).
  if (o.plays_given && !o.thresholds.empty() && o.thresholds.size() != o.plays)
    throw io::InputError("--plays " + std::to_string(o.plays) + " disagrees with the " +
                         std::to_string(o.thresholds.size()) + " --thresholds given (give one or the other)");
  if (o.dead_zones_given && !o.dz_thresholds.empty() && o.dz_thresholds.size() != o.dead_zones)
    throw io::InputError("--dead-zones " + std::to_string(o.dead_zones) + " disagrees with the " +
                         std::to_string(o.dz_thresholds.size()) + " --dz-thresholds given (give one or the other)");
  if (!(o.input_min < o.input_max))
    throw io::InputError("--input-min " + number_text(o.input_min) + " must be below --input-max " +
                         number_text(o.input_max));
  io::check_output_path(o.out, "--out");
  if (!o.report.empty()) io::check_output_path(o.report, "--report");
  const id::FitMethod method = parse_method(o.method);
  std::vector<id::Record> recs;
  std::size_t total = 0;
  double z_max = -HUGE_VAL;
  for (const std::string& path : o.data) {
    const io::CsvTable t = io::read_csv(path, {"t", "x", "z"});
    io::require_increasing_time(t, path);
    id::Record r;
    r.source = path;
    r.t = t.column("t");
    r.x = t.column("x");
    r.z = t.column("z");
    r.lines = t.lines;
    for (std::size_t i = 0; i < r.x.size(); ++i)
      if (r.x[i] < o.input_min || r.x[i] > o.input_max)
        throw io::InputError(outside_input_range_text(path + " line " + std::to_string(r.lines[i]), r.x[i],
                                                          o.input_min, o.input_max) +
                             " (--input-min/--input-max)");
    for (double z : r.z) z_max = std::max(z_max, z);
    total += r.x.size();
    recs.push_back(std::move(r));
  }

  id::FitOptions fo;
  fo.input_min = o.input_min;
  fo.input_max = o.input_max;
  try {
    fo.play_thresholds = o.thresholds.empty()
                             ? id::play_thresholds(o.layout == "uniform" ? id::Layout::uniform : id::Layout::one_sided,
                                                   o.plays, o.input_min, o.input_max)
                             : o.thresholds;
    fo.dz_output_thresholds =
        o.dz_thresholds.empty() ? id::dead_zone_output_thresholds(o.dead_zones, z_max) : o.dz_thresholds;
  } catch (const id::FitError& e) {
    throw io::InputError(std::string("identify: ") + e.what() + " (data: " + joined(o.data) + ")");
  }
  if (o.creep == 0 && (!o.creep_time_constants.empty()))
    throw io::InputError("--creep-time-constants needs --creep N (the number of creep thresholds)");
  if (o.creep > 0) {
    if (method == id::FitMethod::output_error)
      throw io::InputError("--creep " + std::to_string(o.creep) +
                           ": the output-error fit has no creep stage; use --method ls, constrained or rate");
    for (std::size_t i = 0; i < o.creep_time_constants.size(); ++i)
      if (!(o.creep_time_constants[i] > 0))
        throw io::InputError("--creep-time-constants: tau[" + std::to_string(i) + "] = " +
                             number_text(o.creep_time_constants[i]) + " must be finite and > 0 (s)");
    if (!(o.creep_ridge >= 0))
      throw io::InputError("--creep-ridge " + number_text(o.creep_ridge) + " must be >= 0");
    try {
      fo.creep.thresholds = o.creep == fo.play_thresholds.size()
                                ? fo.play_thresholds
                                : id::play_thresholds(o.layout == "uniform" ? id::Layout::uniform : id::Layout::one_sided,
                                                      o.creep, o.input_min, o.input_max);
    } catch (const id::FitError& e) {
      throw io::InputError(std::string("identify: --creep: ") + e.what());
    }
    fo.creep.time_constants = o.creep_time_constants.empty() ? std::vector<double>{1e-3, 1e-2, 1e-1, 1.0, 10.0}
                                                             : o.creep_time_constants;
    fo.creep.averaged = o.creep_weights == "averaged";
    fo.creep.ridge = o.creep_ridge;
    for (const id::Record& r : recs) {  // the time column must be uniform (named by line)
      const pihyst::UniformPeriod u = pihyst::uniform_period(r.t);
      if (!u.uniform())
        throw io::InputError(r.source + (u.bad < r.lines.size() ? " line " + std::to_string(r.lines[u.bad]) : "") +
                             ", column t: the step " + number_text(u.bad_step) + " s differs from the mean sample period " +
                             number_text(u.period) + " s by more than 1 % (--creep needs a uniform time column)");
    }
  }
  fo.dead_zone_first_weight = o.dead_zone_weight;
  fo.constraints = parse_constraints(o.constraints);
  fo.free_thresholds = o.free_thresholds;
  fo.max_evaluations = o.max_evaluations;
  fo.rate_signal = o.rate_signal == "input" ? id::RateSignal::input : id::RateSignal::output;
  Progress progress(total);
  if (progress.enabled()) fo.progress = [&progress](double f) { progress(f); };

  id::FittedModel m;
  try {
    m = id::fit(method, recs, fo);
  } catch (const id::FitError& e) {
    // the data's or the options' fault: exit 2, like every bad input; a failed solve: 1
    const std::string msg = "identify (" + joined(o.data) + "): " + e.what();
    if (e.kind() == id::FitError::Kind::result) throw std::runtime_error(msg);
    throw io::InputError(msg);
  }
  fo.progress = nullptr;

  io::ModelFile mf;
  mf.name = o.name;
  mf.description = "identified by pihyst identify --method " + o.method + " from " + joined(o.data);
  static_cast<OwnedModel<double>&>(mf) = m;  // play, dead zone, input range
  if (method == id::FitMethod::rate) {
    mf.rate_slopes = m.rate_slopes;
    const auto& t0 = recs.front().t;
    std::vector<double> dt;
    for (std::size_t i = 1; i < t0.size(); ++i) dt.push_back(t0[i] - t0[i - 1]);
    std::nth_element(dt.begin(), dt.begin() + static_cast<std::ptrdiff_t>(dt.size() / 2), dt.end());
    mf.rate.sample_period = dt[dt.size() / 2];
    mf.rate.source = o.rate_signal == "input" ? RateSource::input : RateSource::desired_output;
  }
  const std::string text = io::to_toml(mf);
  (void)io::parse_model(text, o.out);  // the file must load back (validation of the result)
  io::write_file_atomically(o.out, text);

  json j;
  j["samples"] = m.report.samples;
  j["records"] = recs.size();
  j["rms_error"] = m.report.rms_error;
  j["max_error"] = m.report.max_error;
  j["well_conditioned"] = m.report.well_conditioned;
  j["method"] = o.method;
  j["sign_pattern"] = m.report.sign_pattern;
  j["cumulative_sums"] = m.report.cumulative;
  j["equation_error_rms"] = m.report.equation_rms;
  j["condition_number"] = m.report.condition_number;
  j["parameters"] = m.report.parameters;
  j["solver"] = m.report.solver;
  j["play_thresholds"] = m.play_thresholds;
  j["play_weights"] = m.play_weights;
  if (method == id::FitMethod::rate) {
    j["rate_slopes"] = m.rate_slopes;
    j["record_velocities"] = m.report.record_velocities;
    j["sign_change_velocity"] = std::isnan(m.report.sign_change_velocity) ? json(nullptr)
                                                                           : json(m.report.sign_change_velocity);
  }
  if (m.has_creep()) {
    j["creep_thresholds"] = m.creep_thresholds;
    j["creep_time_constants"] = m.creep_time_constants;
    j["creep_weights"] = m.creep_weights;
    j["creep_weight_form"] = o.creep_weights;
  }
  j["warnings"] = m.report.warnings;
  for (const std::string& w : m.report.warnings) std::cerr << "pihyst identify: warning: " << w << "\n";
  j["dead_zone_thresholds"] = m.dz_thresholds;
  j["dead_zone_weights"] = m.dz_weights;
  j["units"] = "um";
  j["out"] = o.out;

  if (!o.report.empty()) {
    for (std::size_t r = 0; r < recs.size() && r < m.report.record_velocities.size(); ++r)
      recs[r].velocity = m.report.record_velocities[r];  // rate fits: predict at each record's velocity
    std::vector<double> rec_idx, tt, xx, zz, zf, err;
    for (std::size_t r = 0; r < recs.size(); ++r) {
      const auto zp = id::predict(m, recs[r]);
      for (std::size_t i = 0; i < zp.size(); ++i) {
        rec_idx.push_back(static_cast<double>(r));
        tt.push_back(recs[r].t[i]);
        xx.push_back(recs[r].x[i]);
        zz.push_back(recs[r].z[i]);
        zf.push_back(zp[i]);
        err.push_back(zp[i] - recs[r].z[i]);
      }
    }
    char tmpl[] = "/tmp/pihyst-identify-XXXXXX";
    const int fd = ::mkstemp(tmpl);
    if (fd < 0) throw std::runtime_error("cannot create a temporary file for the report data");
    ::close(fd);
    const std::string csv = tmpl;
    try {
      io::write_csv(csv, {"record", "t", "x", "z", "z_fit", "error"}, {&rec_idx, &tt, &xx, &zz, &zf, &err});
      draw_plot("identify", csv, o.report, argv0);
    } catch (...) {
      std::remove(csv.c_str());
      throw;
    }
    std::remove(csv.c_str());
    j["report"] = o.report;
  }
  std::cout << j.dump(2) << std::endl;
  return 0;
}

}  // namespace pihyst::app
