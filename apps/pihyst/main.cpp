// pihyst: reproduce the paper, plan feed-forward inputs, simulate and inspect models.
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <limits>
#include <optional>
#include <iostream>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "pihyst/compensator.hpp"
#include "pihyst/paper.hpp"
#include "pihyst/text/error_text.hpp"
#include "pihyst/text/number_text.hpp"
#include "pihyst/io/atomic_file.hpp"
#include "pihyst/io/csv.hpp"
#include "pihyst/text/input_range_text.hpp"
#include "pihyst/io/model_file.hpp"
#include "pihyst/text/method_text.hpp"
#include "pihyst/tools/plan.hpp"
#include "pihyst/tools/model_info.hpp"
#include "pihyst/io/preview_json.hpp"
#include "pihyst/tools/simulate.hpp"
#include "pihyst/tools/run_period.hpp"
#include "pihyst/tools/validate.hpp"
#include "pihyst/repro/feedback.hpp"
#include "pihyst/repro/repro.hpp"
#include "pihyst/repro/repro_json.hpp"
#include "cli_values.hpp"
#include "identify_command.hpp"
#include "table2_command.hpp"
#include "plot.hpp"

namespace {

using nlohmann::json;
namespace io = pihyst::io;
using pihyst::text::number_text;

constexpr int exit_bad_input = 2;

// The figure's data: written to the user's --csv (by the output rule: a file atomically,
// a device or FIFO in place) and, for the plotter, to a private temporary file that is
// removed afterwards (the plotter never reads back a --csv that may be /dev/stdout or a FIFO).
class PlotData {
 public:
  PlotData(std::string csv_path, bool plot) : csv_(std::move(csv_path)) {
    if (plot) {
      char tmpl[] = "/tmp/pihyst-plot-XXXXXX";
      const int fd = ::mkstemp(tmpl);
      if (fd < 0) throw std::runtime_error("cannot create a temporary file for the plot data");
      ::close(fd);
      tmp_ = tmpl;
    }
  }
  ~PlotData() {
    if (!tmp_.empty()) std::remove(tmp_.c_str());
  }
  PlotData(const PlotData&) = delete;
  PlotData& operator=(const PlotData&) = delete;
  void write(const std::vector<std::string>& header, const std::vector<const std::vector<double>*>& columns) const {
    if (!csv_.empty()) io::write_csv(csv_, header, columns, "--csv");
    if (!tmp_.empty()) io::write_csv(tmp_, header, columns, "plot data");
  }
  const std::string& plot_path() const { return tmp_; }

 private:
  std::string csv_, tmp_;
};

void emit(const json& j) { std::cout << j.dump(2) << std::endl; }

// pihyst repro feedback: docs/feedback.md's table (JSON).
int run_feedback(std::uint64_t seed, const std::string& model) {
  pihyst::repro::FeedbackStudyOptions o;
  o.seed = seed;
  const pihyst::repro::FeedbackStudy st = pihyst::repro::feedback_study(o);
  if (!model.empty()) io::write_file_atomically(model, io::to_toml(st.model), "--write-model");
  emit(pihyst::repro::feedback_json(seed, st));
  return 0;
}

// pihyst repro xy: the coupled XY stage (docs/feedback.md "An XY stage"; JSON).
int run_xy(std::uint64_t seed) {
  pihyst::repro::XyStudyOptions o;
  o.seed = seed;
  emit(pihyst::repro::xy_json(seed, pihyst::repro::xy_study(o)));
  return 0;
}

// pihyst repro scan-speed: docs/feedback.md's scan-speed table (JSON).
int run_scan_speed(std::uint64_t seed, const std::string& model) {
  pihyst::repro::ScanSpeedOptions o;
  o.seed = seed;
  const pihyst::repro::ScanSpeedStudy st = pihyst::repro::scan_speed_study(o);
  if (!model.empty()) io::write_file_atomically(model, io::to_toml(st.model), "--write-model");
  emit(pihyst::repro::scan_speed_json(seed, st));
  return 0;
}

int run_repro(const std::string& figure, const std::string& csv, const std::string& plot, const std::string& argv0) {
  const bool want_data = !csv.empty() || !plot.empty();
  if (figure == "eq9" || figure == "fig5") {
    const auto r = pihyst::repro::eq9();
    const json j = pihyst::repro::eq9_json(figure, r);
    if (want_data) {
      const PlotData data(csv, !plot.empty());
      data.write({"x", "y", "x_recovered"}, {&r.x, &r.y, &r.x_recovered});
      if (!plot.empty()) pihyst::app::draw_plot(figure, data.plot_path(), plot, argv0);
    }
    emit(j);
    return 0;
  }
  const auto r = pihyst::repro::fig11();
  const json j = pihyst::repro::fig11_json(r);
  if (want_data) {
    const PlotData data(csv, !plot.empty());
    data.write({"sample", "x_path", "z_desired", "x_with", "z_with", "x_without", "z_without"},
               {&r.t, &r.x_path, &r.z_desired, &r.x_with, &r.z_with, &r.x_without, &r.z_without});
    if (!plot.empty()) pihyst::app::draw_plot("fig11", data.plot_path(), plot, argv0);
  }
  emit(j);
  return 0;
}

int run_nonperiodic(std::uint64_t seed, const std::string& csv, const std::string& plot, const std::string& argv0) {
  const auto r = pihyst::repro::nonperiodic(seed);
  const json j = pihyst::repro::nonperiodic_json(seed, r);
  if (!csv.empty() || !plot.empty()) {
    const PlotData data(csv, !plot.empty());
    data.write({"sample", "z_desired", "z_classical", "z_singularity_free", "z_preview", "x_preview"},
               {&r.sample, &r.z_desired, &r.z_classical, &r.z_singularity_free, &r.z_preview, &r.x_preview});
    if (!plot.empty()) pihyst::app::draw_plot("nonperiodic", data.plot_path(), plot, argv0);
  }
  emit(j);
  return 0;
}

// The run's sample period (tools::run_sample_period): the CSV's time column, uniform where
// the model needs a period, must agree with the rate law's.
double run_period(const io::ModelFile& model, const std::string& model_path, const io::CsvTable& csv,
                  const std::string& csv_path) {
  const std::optional<double> t_period =
      pihyst::tools::needs_run_period(model)
          ? std::optional<double>(io::require_uniform_period(
                csv, csv_path,
                std::string(model.rate_dependent() ? "the model's rate law" : "the model's creep") + " ([" +
                    (model.rate_dependent() ? "rate" : "creep") + "] in " + model_path + ")"))
          : std::nullopt;
  return pihyst::tools::run_sample_period(model, t_period, std::nullopt, csv_path);
}

int run_plan(const std::string& model_path, const std::string& traj_path, const std::string& method_name,
             const std::string& out_path) {
  io::check_output_path(out_path, "--out");
  const io::ModelFile model = io::load_model_file(model_path);
  const io::CsvTable traj = io::read_csv(traj_path, {"t", "z"});
  io::require_increasing_time(traj, traj_path);
  const pihyst::Method method = *pihyst::text::parse_method(method_name);  // the option accepts pihyst::text::method_texts() only
  const double period = run_period(model, model_path, traj, traj_path);
  const pihyst::tools::PlanResult plan = pihyst::tools::plan_trajectory(model, method, traj.column("z"), traj_path, traj.lines, period);
  io::write_csv(out_path, {"t", "z_desired", "x", "z_model", "error"},
                {&traj.column("t"), &traj.column("z"), &plan.x, &plan.z_model, &plan.error}, "--out");
  json j;
  j["samples"] = traj.rows();
  j["rms_error"] = plan.rms_error;
  j["max_error"] = plan.max_error;
  j["method"] = pihyst::method_name(method);
  j["clamped_samples"] = plan.clamped;
  if (method == pihyst::Method::preview) j.update(io::preview_json(plan.preview));
  j["model"] = model_path;
  j["out"] = out_path;
  emit(j);
  return 0;
}

int run_simulate(const std::string& model_path, const std::string& input_path, const std::string& out_path) {
  io::check_output_path(out_path, "--out");
  const io::ModelFile model = io::load_model_file(model_path);
  const io::CsvTable in = io::read_csv(input_path, {"t", "x"});
  io::require_increasing_time(in, input_path);
  const double period = run_period(model, model_path, in, input_path);
  const auto& x = in.column("x");
  const std::vector<double> z = pihyst::tools::simulate_model(model, x.data(), x.size(), input_path, in.lines, period);
  io::write_csv(out_path, {"t", "x", "z"}, {&in.column("t"), &x, &z}, "--out");
  json j;
  j["samples"] = x.size();
  j["out"] = out_path;
  emit(j);
  return 0;
}

int run_validate(const std::string& model_path, const std::vector<std::string>& data, double skip_start,
                 const std::string& report, const std::string& argv0) {
  if (!report.empty()) io::check_output_path(report, "--report");
  const io::ModelFile model = io::load_model_file(model_path);
  std::vector<pihyst::tools::ValidationRecord> recs;
  for (const std::string& path : data) {
    io::CsvTable t = io::read_csv(path, {"t", "x", "z"});
    io::require_increasing_time(t, path);
    recs.push_back({path, t.column("t"), t.column("x"), t.column("z"), t.lines});
  }
  const pihyst::tools::Validation v = pihyst::tools::validate_model(model, recs, skip_start);
  json j = pihyst::tools::validation_json(v);
  j["model"] = model_path;
  if (!report.empty()) {
    std::vector<double> rec_idx, tt, xx, zz, zf, err, used;
    for (std::size_t r = 0; r < recs.size(); ++r)
      for (std::size_t i = 0; i < recs[r].x.size(); ++i) {
        rec_idx.push_back(static_cast<double>(r));
        tt.push_back(recs[r].t[i]);
        xx.push_back(recs[r].x[i]);
        zz.push_back(recs[r].z[i]);
        zf.push_back(v.records[r].z_model[i]);
        err.push_back(v.records[r].z_model[i] - recs[r].z[i]);
        used.push_back(i >= v.records[r].fit_from ? 1.0 : 0.0);
      }
    const PlotData plot_data("", true);
    plot_data.write({"record", "t", "x", "z", "z_fit", "error", "used"}, {&rec_idx, &tt, &xx, &zz, &zf, &err, &used});
    pihyst::app::draw_plot("validate", plot_data.plot_path(), report, argv0, "--report");
    j["report"] = report;
  }
  emit(j);
  return 0;
}

int run_info(const std::string& model_path) {
  json j = pihyst::tools::model_info_json(io::load_model_file(model_path));
  j["model"] = model_path;
  emit(j);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"pihyst: Prandtl-Ishlinskii hysteresis models, singularity-free inverses and feed-forward planning"};
  app.require_subcommand(1);

  std::string figure, csv, plot;
  auto* repro = app.add_subcommand("repro", "Reproduce the paper's numbers (JSON on stdout) and figures");
  repro->add_option("figure", figure,
                    "eq9 | fig5 | fig11 | nonperiodic | table2 (simulated plant) | feedback (PID and ILC beside the "
                    "feed-forward, simulated plant with a resonance) | xy (a coupled XY stage: identification of K, decoupling, ILC) | "
                    "scan-speed (learning on the 400 Hz resonance's plant)")
      ->required()
      ->check(pihyst::app::one_of({"eq9", "fig5", "fig11", "nonperiodic", "table2", "feedback", "xy", "scan-speed"}));
  std::uint64_t seed = 1;
  repro->add_option("--seed", seed, "nonperiodic, table2, feedback, xy, scan-speed: seed of the random extrema / the plant's noise")
      ->check(pihyst::app::integer_in<std::uint64_t>());
  std::string table2_model;
  std::vector<double> table2_thresholds;
  repro->add_option("--write-model", table2_model, "table2, feedback, scan-speed: write the identified rate-dependent model (TOML)");
  repro->add_option("--thresholds", table2_thresholds,
                    "table2: play thresholds of the identified model (V, comma-separated; default: the paper's "
                    "Section III-D layout)")
      ->delimiter(',')
      ->check(pihyst::app::finite_number());
  repro->add_option("--csv", csv, "Also write the reproduced curves to this CSV file");
  repro->add_option("--plot", plot, "Draw the figure to this PNG file");

  std::string model, trajectory, method = "singularity-free", out;
  auto* plan = app.add_subcommand("plan", "Input voltage for a desired trajectory (t,z), and the model's prediction");
  plan->add_option("--model", model, "Model file (TOML)")->required();
  plan->add_option("--trajectory", trajectory, "Desired trajectory CSV with columns t,z (s, um)")->required();
  plan->add_option("--method", method, "classical | singularity-free (or singularity_free) | preview")
      ->check(pihyst::app::one_of(pihyst::text::method_texts()));
  plan->add_option("--out", out, "Output CSV: t,z_desired,x,z_model,error")->required();

  std::string input;
  auto* sim = app.add_subcommand("simulate", "Run a model forward on an input trajectory (t,x) -> t,x,z");
  sim->add_option("--model", model, "Model file (TOML)")->required();
  sim->add_option("--input", input, "Input CSV with columns t,x (s, V)")->required();
  sim->add_option("--out", out, "Output CSV: t,x,z")->required();

  std::vector<std::string> validate_data;
  std::string validate_report;
  double validate_skip = std::numeric_limits<double>::quiet_NaN();
  auto* validate = app.add_subcommand("validate", "A model against measured records t,x,z: rms and max error, and a straight line's");
  validate->add_option("--model", model, "Model file (TOML)")->required();
  validate->add_option("--data", validate_data, "Record CSV with columns t,x,z (s, V, um; repeat for several records)")->required();
  validate->add_option("--skip-start", validate_skip,
                       "Seconds at the start of each record left out of the errors; default: none for a record starting "
                       "at x = 0, else until the input has wiped the plays' memory")
      ->check(pihyst::app::finite_number());
  validate->add_option("--report", validate_report, "Draw measured vs model loops and the error to this PNG");

  auto* info = app.add_subcommand("info", "Conditioning, transformed weights, Table I points and the usable output range of a model");
  info->add_option("--model", model, "Model file (TOML)")->required();

  pihyst::app::IdentifyOptions identify_options;
  auto* identify = pihyst::app::add_identify_command(app, identify_options);

  pihyst::app::refuse_options_as_values(app);

  // CLI11 reports a mistyped command only as "A subcommand is required"; name it.
  if (argc > 1 && argv[1][0] != '-') {
    std::string names;
    bool known = false;
    for (const CLI::App* sub : static_cast<const CLI::App&>(app).get_subcommands([](const CLI::App*) { return true; })) {
      names += (names.empty() ? "" : ", ") + sub->get_name();
      known = known || sub->get_name() == argv[1];
    }
    if (!known) {
      std::cerr << "pihyst: unknown command '" << argv[1] << "' (expected one of: " << names
                << ")\nRun with --help for more information.\n";
      return static_cast<int>(CLI::ExitCodes::ExtrasError);
    }
  }
  if (const std::string e = pihyst::app::empty_list_item(argc, argv, {"--thresholds", "--dz-thresholds", "--creep-time-constants"});
      !e.empty()) {
    std::cerr << "pihyst: " << e << "\n";
    return exit_bad_input;
  }
  CLI11_PARSE(app, argc, argv);
  identify_options.plays_given = identify->get_option("--plays")->count() > 0;
  identify_options.dead_zones_given = identify->get_option("--dead-zones")->count() > 0;
  try {
    // outputs are checked before any work, so a refused path costs nothing
    if (*repro) {
      // an option the figure does not take is refused, not ignored
      const bool curves = figure != "feedback" && figure != "xy" && figure != "scan-speed";
      const bool model_out = figure == "table2" || figure == "feedback" || figure == "scan-speed";
      for (const auto& [opt, given, takes] :
           {std::tuple<const char*, bool, bool>{"--csv", !csv.empty(), curves}, {"--plot", !plot.empty(), curves},
            {"--write-model", !table2_model.empty(), model_out}, {"--thresholds", !table2_thresholds.empty(), figure == "table2"}})
        if (given && !takes)
          throw io::InputError(std::string(opt) + ": repro " + figure + " does not take it (see pihyst repro --help)", opt);
      if (!csv.empty()) io::check_output_path(csv, "--csv");
      if (!plot.empty()) io::check_output_path(plot, "--plot");
      if (!table2_model.empty()) io::check_output_path(table2_model, "--write-model");
    }
    if (*repro && figure == "nonperiodic") return run_nonperiodic(seed, csv, plot, argv[0]);
    if (*repro && figure == "feedback") return run_feedback(seed, table2_model);
    if (*repro && figure == "xy") return run_xy(seed);
    if (*repro && figure == "scan-speed") return run_scan_speed(seed, table2_model);
    if (*repro && figure == "table2") return pihyst::app::run_table2({seed, csv, plot, table2_model, table2_thresholds}, argv[0]);
    if (*repro) return run_repro(figure, csv, plot, argv[0]);
    if (*plan) return run_plan(model, trajectory, method, out);
    if (*sim) return run_simulate(model, input, out);
    if (*info) return run_info(model);
    if (*validate) return run_validate(model, validate_data, validate_skip, validate_report, argv[0]);
    if (*identify) return pihyst::app::run_identify(identify_options, argv[0]);
  } catch (const io::InputError& e) {
    std::cerr << "pihyst: " << e.what() << "\n";
    return exit_bad_input;
  } catch (const std::invalid_argument& e) {  // a validation of the options (e.g. table2.*)
    std::cerr << "pihyst: " << e.what() << "\n";
    return exit_bad_input;
  } catch (const std::exception& e) {
    std::cerr << "pihyst: " << e.what() << "\n";
    return 1;
  }
  return 1;
}
