#pragma once
// Identification as `pihyst identify` runs it, from records already read: the options
// as the tool spells them, the records' checks, the fit, the model file it writes and
// the report it prints (the tool and the Python module's pihyst.identify). Target
// pihyst::identify_tool (links pihyst::identify: Eigen, NLopt).
#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "pihyst/identify/fitted_model.hpp"
#include "pihyst/identify/records.hpp"
#include "pihyst/io/model_file.hpp"

namespace pihyst::identify_tool {

// The options of `pihyst identify` (docs/cli.md), with its defaults.
struct IdentifySettings {
  std::size_t plays = 12;
  std::size_t dead_zones = 3;
  bool plays_given = false, dead_zones_given = false;  // given explicitly (they must agree with the thresholds)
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
  std::function<void(double)> progress;  // fraction done (0..1), may be empty
  // creep (math.md §8): N thresholds in the plays' layout (0: no creep), the time
  // constants (default one per decade, 1 ms ... 10 s), the weight form, the ridge
  std::size_t creep = 0;
  std::vector<double> creep_time_constants;
  std::string creep_weights = "per-tau";  // per-tau | averaged
  double creep_ridge = 1e-4;
  std::string creep_source = "joint";  // joint | holds (math.md §8.5)
  double creep_hold_settle = 0.01;    // s: a hold's start that is not creep
};

// The options' own checks, before any data is read (InputError, field() the option).
void check_identify_settings(const IdentifySettings& s);

// A record from its columns (t may be empty; lines, if given, name each sample's line in
// messages, else its index): every x within [input_min, input_max], t (if given)
// strictly increasing and as long as x and z. InputError naming source, line and value.
identify::Record identify_record(const std::string& source, std::vector<double> t, std::vector<double> x,
                                 std::vector<double> z, std::vector<std::size_t> lines, const IdentifySettings& s);

struct IdentifiedModel {
  io::ModelFile model;          // what `pihyst identify --out` writes (validated by loading it back)
  identify::FittedModel fit;  // the fitted parameters and identify::FitReport
};

// Fits the records. Bad data or options: InputError (field/index/value from the fit's
// FitError); a failed solve: std::runtime_error. `data` names the records in messages,
// `model_source` the model file in the message if the result does not load back.
IdentifiedModel identify_model(const std::vector<identify::Record>& records, const IdentifySettings& s,
                               const std::string& data, const std::string& model_source = "identified model");

// What `pihyst identify` prints (without "out" and "report").
nlohmann::json identify_json(const IdentifiedModel& m, const IdentifySettings& s, std::size_t records);

}  // namespace pihyst::identify_tool
