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
#include "pihyst/repro/repro_json.hpp"
#include "pihyst/repro/table2.hpp"
#include "plot.hpp"

namespace pihyst::app {
namespace {

using nlohmann::json;

}  // namespace

int run_table2(const Table2CommandOptions& o, const std::string& argv0) {
  repro::Table2Options opt;
  opt.seed = o.seed;
  if (!o.thresholds.empty()) opt.play_thresholds = o.thresholds;
  opt.keep_traces = !o.csv.empty() || !o.plot.empty();
  const repro::Table2Result r = repro::table2(opt);

  const json j = repro::table2_json(opt, r);

  if (!o.model.empty()) io::write_file_atomically(o.model, io::to_toml(r.model), "--write-model");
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
    // The user's --csv (by the output rule) and, for the plotter, a private temporary
    // (a unique name, mkstemp): the plotter never reads back a --csv that is a FIFO or a device.
    const std::vector<std::string> header{"motion", "method", "t", "desired", "measured"};
    const std::vector<const std::vector<double>*> columns{&motion, &method, &t, &desired, &measured};
    if (!o.csv.empty()) io::write_csv(o.csv, header, columns, "--csv");
    if (!o.plot.empty()) {
      char tmpl[] = "/tmp/pihyst-table2-XXXXXX";
      const int fd = ::mkstemp(tmpl);
      if (fd < 0) throw std::runtime_error("cannot create a temporary file for the plot data");
      ::close(fd);
      const std::string csv = tmpl;
      try {
        io::write_csv(csv, header, columns, "plot data");
        draw_plot("table2", csv, o.plot, argv0);
      } catch (...) {
        std::remove(csv.c_str());
        throw;
      }
      std::remove(csv.c_str());
    }
  }
  std::cout << j.dump(2) << std::endl;
  return 0;
}

}  // namespace pihyst::app
