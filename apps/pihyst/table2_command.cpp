#include "table2_command.hpp"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <iostream>
#include <vector>

#include <nlohmann/json.hpp>

#include "pihyst/io/atomic_file.hpp"
#include "pihyst/io/csv.hpp"
#include "pihyst/io/model_file.hpp"
#include "pihyst/repro/table2.hpp"
#include "pihyst/runtime/stats_json.hpp"
#include "plot.hpp"

namespace pihyst::app {
namespace {

using nlohmann::json;

// Table II of the paper (measured on the P-885.50 stack): rms and max error, µm.
struct PaperRow {
  const char* motion;
  double rms_without, max_without, rms_with, max_with;
};
constexpr PaperRow paper_rows[] = {
    {"triangle", 0.2580, 0.5478, 0.1544, 0.4222},
    {"nonperiodic", 0.2267, 0.4959, 0.1328, 0.3473},
    {"sines", NAN, NAN, 0.14436, NAN},
};

json number_or_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

}  // namespace

int run_table2(const Table2CommandOptions& o, const std::string& argv0) {
  repro::Table2Options opt;
  opt.seed = o.seed;
  if (!o.thresholds.empty()) opt.play_thresholds = o.thresholds;
  opt.keep_traces = !o.csv.empty() || !o.plot.empty();
  const repro::Table2Result r = repro::table2(opt);

  json j;
  j["figure"] = "table2";
  j["seed"] = o.seed;
  j["units"] = "um";
  j["error"] = "desired - measured (interferometer noise and quantisation included); true_rmse_um: against the true displacement";
  j["identification"] = {
      {"records_input_triangle_hz", opt.identification_hz},
      {"record_rates_um_per_s", r.record_rates},
      {"play_thresholds", r.model.play_thresholds},
      {"dz_thresholds", r.model.dz_thresholds},
      {"dead_zones", opt.dead_zones},
      {"fit_rms", r.fit_rms_um},
      {"fit_max", r.fit_max_um},
      {"fastest_record_fit_rms", r.fast_fit_rms_um},
      {"sign_pattern_slowest", r.sign_pattern_slow},
      {"sign_pattern_fastest", r.sign_pattern_fast},
      {"sign_change_rate_um_per_s", number_or_null(r.sign_change_rate)},
      {"motion_range", {r.z_low_um, r.z_high_um}},
  };
  json rows = json::array();
  for (const repro::Table2Row& row : r.rows) {
    json jr = runtime::loop_stats_json(row.loop);  // the keys of ffctl's summary
    jr["motion"] = row.motion;
    jr["method"] = row.method;
    jr["true_rmse_um"] = row.true_rms_um;
    rows.push_back(jr);
  }
  j["rows"] = rows;
  json red, paper;
  for (const PaperRow& p : paper_rows) {
    red[p.motion] = number_or_null(r.reduction(p.motion));
    paper[p.motion] = {{"rms_without", number_or_null(p.rms_without)},
                       {"max_without", number_or_null(p.max_without)},
                       {"rms_with", p.rms_with},
                       {"max_with", number_or_null(p.max_with)},
                       {"reduction", number_or_null((p.rms_with - p.rms_without) / p.rms_without)}};
  }
  j["reduction_with_mapping"] = red;
  j["paper"] = paper;

  if (!o.model.empty()) io::write_file_atomically(o.model, io::to_toml(r.model));
  if (opt.keep_traces) {
    std::vector<double> motion, method, t, desired, measured;
    for (std::size_t i = 0; i < r.rows.size(); ++i) {
      const repro::Table2Row& row = r.rows[i];
      for (std::size_t k = 0; k < row.t.size(); ++k) {
        motion.push_back(static_cast<double>(i / 3));
        method.push_back(static_cast<double>(i % 3));
        t.push_back(row.t[k]);
        desired.push_back(row.desired[k]);
        measured.push_back(row.measured[k]);
      }
    }
    // A temporary CSV (a unique name, mkstemp) when only the plot is asked for.
    std::string csv = o.csv;
    if (csv.empty()) {
      char tmpl[] = "/tmp/pihyst-table2-XXXXXX";
      const int fd = ::mkstemp(tmpl);
      if (fd < 0) throw std::runtime_error("cannot create a temporary file for the plot data");
      ::close(fd);
      csv = tmpl;
    }
    try {
      io::write_csv(csv, {"motion", "method", "t", "desired", "measured"}, {&motion, &method, &t, &desired, &measured});
      if (!o.plot.empty()) draw_plot("table2", csv, o.plot, argv0);
    } catch (...) {
      if (o.csv.empty()) std::remove(csv.c_str());
      throw;
    }
    if (o.csv.empty()) std::remove(csv.c_str());
  }
  std::cout << j.dump(2) << std::endl;
  return 0;
}

}  // namespace pihyst::app
