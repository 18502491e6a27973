#pragma once
// pihyst identify: fit a model file to measured records (t,x,z).
#include <cstddef>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

namespace pihyst::app {

struct IdentifyOptions {
  std::vector<std::string> data;  // REC.csv files, header t,x,z (s, V, µm)
  std::size_t plays = 12;
  std::size_t dead_zones = 3;
  bool plays_given = false, dead_zones_given = false;  // on the command line (they must agree with the thresholds)
  std::string method = "ls";             // ls | constrained | output-error | rate
  std::string layout = "one-sided";      // uniform | one-sided
  std::vector<double> thresholds;        // explicit r (overrides the layout)
  std::vector<double> dz_thresholds;     // explicit d' on the displacement axis (µm)
  std::string constraints = "invertibility";  // kuhnen | invertibility | none
  double dead_zone_weight = 1.0;         // normalisation: forward ws_0
  bool free_thresholds = false;
  std::string rate_signal = "output";    // output | input
  double input_min = 0.0, input_max = 10.0;
  int max_evaluations = 3000;
  std::string name;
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
