#pragma once
// pihyst identify: fit a model file to measured records (t,x,z).
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "pihyst/io/identify_model.hpp"

namespace pihyst::app {

// The fit's options (io::IdentifySettings) and the files.
struct IdentifyOptions : io::IdentifySettings {
  std::vector<std::string> data;  // REC.csv files, header t,x,z (s, V, µm)
  std::string out;
  std::string report;  // PNG
  // creep (math.md §8): N thresholds in the plays' layout (0: no creep), the time
  // constants (default: one per decade, 1 ms ... 10 s), the weight form, the ridge
  std::size_t creep = 0;
  std::vector<double> creep_time_constants;
  std::string creep_weights = "per-tau";  // per-tau | averaged
  double creep_ridge = 1e-4;
};

// Registers the subcommand; the options are filled when it is parsed.
CLI::App* add_identify_command(CLI::App& app, IdentifyOptions& o);

// Runs it: throws io::InputError for bad data (exit 2), std::exception otherwise.
int run_identify(const IdentifyOptions& o, const std::string& argv0);

}  // namespace pihyst::app
