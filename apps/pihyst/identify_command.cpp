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
#include "pihyst/text/number_text.hpp"
#include "pihyst/identify/layout.hpp"
#include "pihyst/io/atomic_file.hpp"
#include "pihyst/io/csv.hpp"
#include "pihyst/text/input_range_text.hpp"
#include "pihyst/io/model_file.hpp"
#include "pihyst/io/coupled_model_file.hpp"
#include "pihyst/identify_tool/coupled_identify.hpp"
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

std::string joined(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

// Records of `axes` axes: K and each axis's model (coupled_identify.hpp); --out is the
// coupled model file, each axis's model file beside it (<out stem>.<axis name>.toml).
int run_identify_axes(const IdentifyOptions& o, std::size_t axes) {
  namespace tool = pihyst::identify_tool;
  if (!o.report.empty())
    throw io::InputError("--report: the report is drawn for one-axis records (t,x,z) only, not for records of " +
                             std::to_string(axes) + " axes",
                         "--report");
  std::vector<tool::AxesRecord> recs;
  for (const std::string& path : o.data) {
    std::vector<std::string> cols{"t"};
    for (char c : {'x', 'z'})
      for (std::size_t i = 0; i < axes; ++i) cols.push_back(std::string(1, c) + std::to_string(i));
    io::CsvTable t = io::read_csv(path, cols);
    io::require_increasing_time(t, path);
    tool::AxesRecord r;
    r.source = path;
    r.t = t.column("t");
    r.lines = t.lines;
    for (std::size_t i = 0; i < axes; ++i) {
      r.x.push_back(t.column("x" + std::to_string(i)));
      r.z.push_back(t.column("z" + std::to_string(i)));
    }
    recs.push_back(std::move(r));
  }
  const tool::CoupledIdentified m = tool::identify_coupled(recs, o, joined(o.data));
  io::CoupledModelFile file;
  file.description = "identified by pihyst identify from " + joined(o.data) + "; diag(K) = 1 (math.md §9.6)";
  file.coupling = m.coupling;
  std::string stem = o.out;
  if (stem.size() > 5 && stem.compare(stem.size() - 5, 5, ".toml") == 0) stem.resize(stem.size() - 5);
  const std::size_t slash = stem.find_last_of('/');
  for (std::size_t i = 0; i < axes; ++i) {
    const std::string path = stem + "." + m.axes[i].model.name + ".toml";
    io::check_output_path(path, "--out");
    file.names.push_back(m.axes[i].model.name);
    file.model_files.push_back(slash == std::string::npos ? path : path.substr(slash + 1));
  }
  for (std::size_t i = 0; i < axes; ++i)
    io::write_file_atomically(stem + "." + m.axes[i].model.name + ".toml", io::to_toml(m.axes[i].model), "--out");
  io::write_file_atomically(o.out, io::to_toml(file), "--out");
  (void)io::load_coupled_model_file(o.out);  // it loads back (validation of what was written)
  json j = tool::coupled_identify_json(m, o, recs.size());
  for (const auto& w : j["warnings"]) std::cerr << "pihyst identify: warning: " << w.get<std::string>() << "\n";
  j["out"] = o.out;
  json files = json::array();
  for (std::size_t i = 0; i < axes; ++i) files.push_back(stem + "." + m.axes[i].model.name + ".toml");
  j["axis_model_files"] = files;
  std::cout << j.dump(2) << std::endl;
  return 0;
}

}  // namespace

CLI::App* add_identify_command(CLI::App& app, IdentifyOptions& o) {
  using C = pihyst::identify_tool::IdentifyChoices;  // the choices' one list (check_identify_settings reads it too)
  auto* c = app.add_subcommand("identify", "Fit a model file (TOML) to measured records t,x,z (s, V, um)");
  c->add_option("--data", o.data, "Record CSV with columns t,x,z, or t,x0..x{A-1},z0..z{A-1} for A coupled axes (repeat for several records)")->required();
  c->add_option("--plays", o.plays, "Number of play operators N")->check(pihyst::app::integer_in<std::size_t>(1, C::max_plays));
  c->add_option("--dead-zones", o.dead_zones, "Number of dead-zone operators M")->check(pihyst::app::integer_in<std::size_t>(1, C::max_dead_zones));
  c->add_option("--method", o.method, "ls | constrained | output-error | rate")
      ->check(pihyst::app::one_of(C::method));
  c->add_flag("--auto", o.auto_structure,
              "Choose the plays, dead zones, layout and creep by validation on held-out blocks (25 %) of each record, "
              "then fit that structure on all of it (the JSON lists the candidates)");
  c->add_flag("--dynamics", o.dynamics,
              "Also fit the linear dynamics (resonance, damping, delay) to the residual of the fitted model "
              "(math.md 7.4; needs a uniform time column and records fast enough to excite the resonance); "
              "the JSON adds `dynamics`");
  c->add_option("--out", o.out, "Model file to write (TOML)")->required();
  c->add_option("--report", o.report, "Draw measured vs fitted loops and the error to this PNG");
  c->add_option("--layout", o.layout, "Play thresholds: one-sided (r_n = input max / 2, the paper) | uniform")
      ->check(pihyst::app::one_of(C::layout));
  c->add_option("--thresholds", o.thresholds, "Explicit play thresholds r (V, comma-separated), instead of --layout/--plays")
      ->delimiter(',')
      ->check(pihyst::app::finite_number());
  c->add_option("--dz-thresholds", o.dz_thresholds,
                "Explicit inverse dead-zone thresholds d' on the displacement axis (um, comma-separated), overrides --dead-zones")
      ->delimiter(',')
      ->check(pihyst::app::finite_number());
  c->add_option("--constraints", o.constraints, "constrained/output-error: invertibility (S_k >= eps) | kuhnen | none")
      ->check(pihyst::app::one_of(C::constraints));
  c->add_option("--dead-zone-weight", o.dead_zone_weight, "Normalisation: the first dead-zone weight ws_0 (default 1)")
      ->check(pihyst::app::finite_number());
  c->add_flag("--free-thresholds", o.free_thresholds, "output-error: also fit the thresholds (kept increasing)");
  c->add_option("--rate-signal", o.rate_signal, "rate: velocity of the output z (default) or of the input x")
      ->check(pihyst::app::one_of(C::rate_signal));
  c->add_option("--input-min", o.input_min, "Lowest input (V); default: the records' lowest x")
      ->check(pihyst::app::finite_number());
  c->add_option("--input-max", o.input_max, "Highest input (V); default: the records' highest x")
      ->check(pihyst::app::finite_number());
  c->add_option("--z-offset", o.z_offset,
                "The sensor's reading (um) where the model's output is 0 (the model's output.offset); default: found "
                "from the records (docs/cli.md \"Records as recorded\")")
      ->check(pihyst::app::finite_number());
  c->add_option("--skip-start", o.skip_start,
                "Seconds at the start of each record left out of the fit (the operators still run through them); "
                "default: none for a record starting at x = 0, else until the input has wiped the plays' memory")
      ->check(pihyst::app::finite_number());
  c->add_option("--sample-rate", o.sample_rate,
                "Records without a header, two columns x,z (comma, tab or space separated): the sample rate (Hz) "
                "that builds t = i / rate")
      ->check(pihyst::app::finite_number());
  c->add_option("--max-evaluations", o.max_evaluations, "NLopt evaluation limit")->check(pihyst::app::integer_in<int>(1, C::max_evaluations));
  c->add_option("--name", o.name, "Model name written to the file");
  c->add_option("--creep", o.creep,
                "Creep operators (math.md §8): N thresholds in the plays' layout (0: none); needs a uniform time column")
      ->check(pihyst::app::integer_in<std::size_t>(0, C::max_creep));
  c->add_option("--creep-time-constants", o.creep_time_constants,
                "Creep time constants tau (s, comma-separated; default one per decade, 1e-3 ... 10)")
      ->delimiter(',')
      ->check(pihyst::app::finite_number());
  c->add_option("--creep-weights", o.creep_weights,
                "per-tau (one weight per threshold and tau, default) | averaged (one per threshold, Kuhnen's form)")
      ->check(pihyst::app::one_of(C::creep_weights));
  c->add_option("--creep-source", o.creep_source,
                "Where the creep weights come from: joint (eq (6) with H, default) or holds (what the output does "
                "while the input is held, in proportion to the plays; math.md §8.5)")
      ->check(pihyst::app::one_of(C::creep_source));
  c->add_option("--creep-hold-settle", o.creep_hold_settle,
                "Seconds at the start of each hold that are the actuator's transient, not creep (default 0.01)")
      ->check(pihyst::app::finite_number());
  c->add_option("--creep-ridge", o.creep_ridge,
                "Ridge on the column-scaled creep weights (default 1e-4; 0: plain least squares)")
      ->check(pihyst::app::finite_number());
  return c;
}

int run_identify(const IdentifyOptions& o, const std::string& argv0) {
  check_identify_settings(o);
  if (!std::isnan(o.sample_rate) && !(o.sample_rate > 0))
    throw io::InputError("--sample-rate " + pihyst::text::number_text(o.sample_rate) + " must be > 0 (Hz)", "--sample-rate");
  io::check_output_path(o.out, "--out");
  if (!o.report.empty()) io::check_output_path(o.report, "--report");
  // Records of many axes (t, x0..x{A-1}, z0..z{A-1}): the coupled identification.
  std::size_t axes = 0;
  // (--sample-rate: headerless records of one axis, x,z: no header to read axes from)
  for (std::size_t f = 0; std::isnan(o.sample_rate) && f < o.data.size(); ++f) {
    const std::size_t a = pihyst::identify_tool::record_axes(io::read_csv(o.data[f], {}).header, o.data[f]);
    if (f > 0 && a != axes)
      throw io::InputError(o.data[f] + ": " + (a ? std::to_string(a) + " axes" : std::string("one axis (t,x,z)")) + ", " +
                               o.data[0] + " " + (axes ? std::to_string(axes) + " axes" : std::string("one axis (t,x,z)")) +
                               ": every record has the same columns",
                           "--data");
    axes = a;
  }
  if (axes > 0) return run_identify_axes(o, axes);
  std::vector<id::Record> recs;
  std::size_t total = 0;
  for (const std::string& path : o.data) {
    if (o.sample_rate > 0) {  // x,z as recorded, without a header: t from the rate
      io::CsvTable t = io::read_columns(path, {"x", "z"});
      std::vector<double> tt(t.rows());
      for (std::size_t i = 0; i < tt.size(); ++i) tt[i] = static_cast<double>(i) / o.sample_rate;
      recs.push_back(pihyst::identify_tool::identify_record(path, std::move(tt), t.column("x"), t.column("z"), t.lines, o));
    } else {
      io::CsvTable t = io::read_csv(path, {"t", "x", "z"});
      io::require_increasing_time(t, path);
      recs.push_back(pihyst::identify_tool::identify_record(path, t.column("t"), t.column("x"), t.column("z"), t.lines, o));
    }
    total += recs.back().x.size();
  }

  Progress progress(total);
  pihyst::identify_tool::IdentifySettings settings = o;
  if (progress.enabled()) settings.progress = [&progress](double f) { progress(f); };
  const pihyst::identify_tool::IdentifiedModel im = pihyst::identify_tool::identify_model(recs, settings, joined(o.data), o.out);
  const id::FittedModel& m = im.fit;
  io::write_file_atomically(o.out, io::to_toml(im.model), "--out");

  json j = pihyst::identify_tool::identify_json(im, o, recs.size());
  for (const std::string& w : im.warnings) std::cerr << "pihyst identify: warning: " << w << "\n";
  j["out"] = o.out;

  if (!o.report.empty()) {
    // --auto: the chosen structure as fitted on the training parts, counted on the held-out parts
    const pihyst::identify_tool::StructureSearch* search = im.search ? &*im.search : nullptr;
    const id::FittedModel& drawn = search ? search->validation_fit : m;
    const double drawn_offset = search ? search->validation_z_offset : im.z_offset;
    for (std::size_t r = 0; r < recs.size() && r < m.report.record_velocities.size(); ++r)
      recs[r].velocity = m.report.record_velocities[r];  // rate fits: predict at each record's velocity
    std::vector<double> rec_idx, tt, xx, zz, zf, err, used;
    for (std::size_t r = 0; r < recs.size(); ++r) {
      const auto zp = id::predict(drawn, recs[r]);  // the model's coordinates: the records' less the offset
      const std::size_t from = r < im.starts.size() ? im.starts[r].fit_from : 0;
      for (std::size_t i = 0; i < zp.size(); ++i) {
        rec_idx.push_back(static_cast<double>(r));
        tt.push_back(recs[r].t[i]);
        xx.push_back(recs[r].x[i]);
        zz.push_back(recs[r].z[i]);
        zf.push_back(drawn_offset + zp[i]);
        err.push_back(zf.back() - recs[r].z[i]);
        bool counted = i >= from;
        if (search) {  // the held-out blocks only
          counted = false;
          for (const auto& [b0, b1] : search->validation_blocks[r]) counted = counted || (i >= b0 && i < b1 && i >= from);
        }
        used.push_back(counted ? 1.0 : 0.0);
      }
    }
    char tmpl[] = "/tmp/pihyst-identify-XXXXXX";
    const int fd = ::mkstemp(tmpl);
    if (fd < 0) throw std::runtime_error("cannot create a temporary file for the report data");
    ::close(fd);
    const std::string csv = tmpl;
    try {
      io::write_csv(csv, {"record", "t", "x", "z", "z_fit", "error", "used"}, {&rec_idx, &tt, &xx, &zz, &zf, &err, &used});
      draw_plot(search ? "holdout" : "identify", csv, o.report, argv0, "--report");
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
