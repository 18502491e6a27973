#pragma once
// Validating a model on measured records (pihyst validate, the Python module's
// Model.validate): the model run forward on each record's input, from its initial state,
// against the displacement as recorded (the sensor's coordinates: output.offset). The
// errors count from the sample where the record's start no longer matters (as
// identification treats it); a straight line z = a + b x fitted to the same samples is
// the baseline a hysteresis model has to beat.
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "pihyst/io/model_file.hpp"

namespace pihyst::tools {

struct ValidationRecord {
  std::string source = "record";
  std::vector<double> t, x, z;     // t may be empty (then the model must need no sample period)
  std::vector<std::size_t> lines;  // optional: the source line of each sample, for messages
};

struct RecordValidation {
  std::string source;
  std::size_t samples = 0, fit_from = 0;  // the errors count from fit_from on
  double skipped_s = 0;
  // "virgin" | "memory wiped" | "given" | "initial state estimated" (a record whose input
  // never wipes the plays' memory: the turning point u of "zero state -> u -> x0" that
  // fits best; NaN if the first loading curve did)
  std::string rule;
  double initial_turning_point = std::numeric_limits<double>::quiet_NaN();
  double rms_error = 0, max_error = 0;    // model - measured (µm)
  double mean_error = 0;                  // its mean: a sensor offset of this record's own shows here
  double straight_line_rms_error = 0;     // the best line a + b x on the same samples
  std::vector<double> z_model;            // every sample, sensor coordinates
};

struct Validation {
  std::vector<RecordValidation> records;
  std::size_t samples = 0;  // counted samples, all records
  double rms_error = 0, max_error = 0, mean_error = 0, straight_line_rms_error = 0;
};

// skip_start (s): NaN = a record starting at x = 0 counts from its first sample, one
// starting elsewhere from the sample where the input has wiped the plays' memory
// (offline::memory_wiped_at with the model's largest threshold). InputError on bad
// records (empty, columns of different lengths, x outside the model's range, non-uniform
// t where the model needs a sample period).
Validation validate_model(const io::ModelFile& model, const std::vector<ValidationRecord>& records,
                          double skip_start = std::numeric_limits<double>::quiet_NaN());

// What `pihyst validate` prints (and Model.validate returns), without "model" and "report".
nlohmann::json validation_json(const Validation& v);

}  // namespace pihyst::tools
