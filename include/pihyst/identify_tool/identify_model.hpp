#pragma once
// Identification as `pihyst identify` runs it, from records already read: the options
// as the tool spells them, the records' checks, the fit, the model file it writes and
// the report it prints (the tool and the Python module's pihyst.identify). Target
// pihyst::identify_tool (links pihyst::identify: Eigen, NLopt).
#include <cstddef>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "pihyst/identify/dynamics.hpp"
#include "pihyst/identify/fitted_model.hpp"
#include "pihyst/identify/records.hpp"
#include "pihyst/identify_tool/structure_search.hpp"
#include "pihyst/io/model_file.hpp"

namespace pihyst::identify_tool {

// The choices and ranges of `pihyst identify`'s options: the one list that the command line
// (its validators and --help) and check_identify_settings (every caller: the tool, Python)
// read.
struct IdentifyChoices {
  static inline const std::vector<std::string> method{"ls", "constrained", "output-error", "rate"};
  static inline const std::vector<std::string> layout{"one-sided", "uniform"};
  static inline const std::vector<std::string> constraints{"invertibility", "kuhnen", "none"};
  static inline const std::vector<std::string> rate_signal{"output", "input"};
  static inline const std::vector<std::string> creep_weights{"per-tau", "averaged"};
  static inline const std::vector<std::string> creep_source{"joint", "holds"};
  static constexpr std::size_t max_plays = 200, max_dead_zones = 50, max_creep = 200;
  static constexpr int max_evaluations = 1000000;
};

// --creep's default time constants (s): one per decade (fit_once leaves out those under 5
// sample periods).
inline constexpr double default_creep_time_constants[] = {1e-3, 1e-2, 1e-1, 1.0, 10.0};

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
  // The model's input range (V); NaN: the records' own lowest and highest x.
  double input_min = std::numeric_limits<double>::quiet_NaN(), input_max = std::numeric_limits<double>::quiet_NaN();
  // The sensor's reading where the model's output is 0 (output.offset, µm); NaN: found
  // from the records (docs/cli.md "Records as recorded").
  double z_offset = std::numeric_limits<double>::quiet_NaN();
  // Seconds at the start of each record whose error is left out of the fit (the operators
  // still run through them); NaN: none for a record that starts at x = 0 (the plays' zero
  // state), else until the input has wiped the plays' memory.
  double skip_start = std::numeric_limits<double>::quiet_NaN();
  // (--auto's start search) the plays' initial states taken as unknown even where a record
  // starts at x = 0: its errors count once the input has wiped their memory ("memory
  // wiped"), as for a record starting elsewhere. A real actuator at rest at 0 V keeps the
  // remanence of its last motion, which the zero state does not have.
  bool start_unknown = false;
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
  // --auto: the structure (plays, dead zones, layout, creep) chosen by validation on
  // held-out parts of the records (structure_search.hpp); the structure options stay unset.
  bool auto_structure = false;
  // leave out the hold-offset check of hold_offset_warning (--auto's candidates: it compares
  // them on held-out data instead)
  bool no_hold_check = false;
  // --dynamics: also fit the linear dynamics (resonance, damping, delay) to the residual of
  // the fitted model (math.md §7.4, identify/dynamics.hpp); needs a uniform time column.
  bool dynamics = false;
};

// The options' own checks, before any data is read (InputError, field() the option).
void check_identify_settings(const IdentifySettings& s);

// A record from its columns (t may be empty; lines, if given, name each sample's line in
// messages, else its index): every x within [input_min, input_max], t (if given)
// strictly increasing and as long as x and z. InputError naming source, line and value.
identify::Record identify_record(const std::string& source, std::vector<double> t, std::vector<double> x,
                                 std::vector<double> z, std::vector<std::size_t> lines, const IdentifySettings& s);

// How a record's start was treated: the first sample whose error counts and why.
struct RecordStart {
  std::string source;
  std::size_t fit_from = 0;
  double skipped_s = 0;
  std::string rule;  // "virgin" | "memory wiped" | "given" | "never wiped"
};

struct IdentifiedModel {
  io::ModelFile model;          // what `pihyst identify --out` writes (validated by loading it back)
  identify::FittedModel fit;  // the fitted parameters and identify::FitReport (z re-referenced by the offset)
  double input_min = 0, input_max = 0;
  bool input_range_from_records = false;
  double z_offset = 0;          // subtracted from the records' z before the fit (model.output_offset)
  std::string z_offset_rule;    // "given" | "first sample" | "lowest reading" | "none"
  std::vector<std::string> offsets_tried;  // each candidate offset and its fit's rms (or why it could not fit)
  std::vector<RecordStart> starts;
  std::size_t dead_zones = 0;   // the dead zones the returned model has (fewer than asked if those were not invertible)
  std::vector<std::string> warnings;  // the fit's and these choices'
  std::optional<StructureSearch> search;  // --auto: what it tried and why it chose
  std::optional<identify::DynamicsFit> dynamics;  // --dynamics
  double dynamics_sample_period = 0;             // s, the records' step it was fitted at
};

// A sensor offset identify_model() tries (IdentifiedModel::z_offset and its rule).
struct OffsetCandidate {
  double offset = 0;
  std::string rule;
};
std::vector<OffsetCandidate> offset_candidates(const std::vector<identify::Record>& records, const IdentifySettings& s);

// What identify_model() fits: the records with z in the model's coordinates (choices.z_offset
// subtracted) and their fit_from set; the input range and the starts, in `choices`.
std::vector<identify::Record> prepared_records(const std::vector<identify::Record>& records, const IdentifySettings& s,
                                               IdentifiedModel& choices);

// Fits the records. Bad data or options: InputError (field/index/value from the fit's
// FitError); a failed solve: std::runtime_error. `data` names the records in messages,
// `model_source` the model file in the message if the result does not load back.
IdentifiedModel identify_model(const std::vector<identify::Record>& records, const IdentifySettings& s,
                               const std::string& data, const std::string& model_source = "identified model");

// --auto (identify_model calls it when s.auto_structure): the search of structure_search.hpp,
// then the chosen structure fitted on all the records. InputError for records too short to
// hold out a validation part (naming the sample counts).
IdentifiedModel identify_auto(const std::vector<identify::Record>& records, const IdentifySettings& s,
                              const std::string& data, const std::string& model_source);

// A creep fit with the joint source (`fitted`, from `records` with settings `s`) on records
// with holds: a warning when its error over the records' holds (from the hold settle on)
// exceeds hold_offset_factor x the noise floor seen there (the rms of the reading's
// sample-to-sample change / sqrt 2), or when its compensator, asked for a step to 60 % of
// the records' top held as long as their longest hold, holds it further off than that as a
// 48-play model with the creep from the holds (fitted here to the same records) predicts;
// "" if neither (or the records have no holds).
inline constexpr double hold_offset_factor = 1.5;
std::string hold_offset_warning(const IdentifiedModel& fitted, const std::vector<identify::Record>& records,
                                const IdentifySettings& s, const std::string& data);

// The mean offset (µm, model coordinates) of a step 0 -> level, after 0.05 s at rest, held
// hold_s s: the singularity-free compensator of `compensate` gives the input, `reference`
// the displacement, counted from `settle` s after the step. NaN if it cannot compensate.
double compensated_step_offset(const io::ModelFile& compensate, const identify::FittedModel& reference, double level,
                               double hold_s, double period, double settle);

// What `pihyst identify` prints (without "out" and "report").
nlohmann::json identify_json(const IdentifiedModel& m, const IdentifySettings& s, std::size_t records);

}  // namespace pihyst::identify_tool
