#pragma once
// The TOML model file (docs/model-file.md): play operators, dead zones, input range,
// singularity-free options. Parsing validates everything and refuses unknown keys.
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "pihyst/compensator.hpp"
#include "pihyst/model.hpp"
#include "pihyst/owned_model.hpp"
#include "pihyst/rate_model.hpp"
#include "pihyst/io/input_error.hpp"

namespace pihyst::io {

// The model's parameters (OwnedModel: play, dead zone, input range) and what else a
// model file holds.
struct ModelFile : OwnedModel<double> {
  std::string name;         // optional, informational
  std::string description;  // optional, informational
  std::string source;       // where it was read from (parse_model's source), for messages; not written
  double c = 1.0;
  double zero_tolerance = default_zero_tolerance<double>();
  MajorLoop<double> loop{};
  // Rate-dependent models (docs/library.md "Rate-dependent models", docs/model-file.md): w_k(v) = weights_k +
  // rate_slopes_k * v. Empty rate_slopes: a rate-independent model ([rate] not allowed).
  std::vector<double> rate_slopes;
  RateOptions<double> rate{};
  // [output] offset: the sensor's reading where the model's output is 0, so that records
  // and set-points stay in the sensor's own coordinates (an arbitrary sensor offset):
  // z_sensor = output_offset + Gamma[x]. These two are its one home; every tool and the
  // loop convert through them.
  double output_offset = 0.0;
  double sensor_z(double model_z) const { return output_offset + model_z; }
  double model_z(double sensor_z_value) const { return sensor_z_value - output_offset; }

  bool rate_dependent() const { return !rate_slopes.empty(); }
  // With creep, its coefficients need the run's sample period (s): the loop period or
  // the input's time column. NaN: the model is refused if it has creep.
  RateModelParams<double> rate_params(double creep_sample_period = std::numeric_limits<double>::quiet_NaN()) const;
  CompensatorOptions<double> compensator_options(Method method) const;
};

// |output.offset| above this is refused (a sensor reading in µm; its square stays finite).
inline constexpr double max_output_offset = 1e12;

// `source` names the text in error messages (usually the path).
ModelFile parse_model(std::string_view toml_text, const std::string& source);
ModelFile load_model_file(const std::string& path);
// TOML text that parse_model reads back to the same numbers (17 significant digits).
std::string to_toml(const ModelFile& model);

}  // namespace pihyst::io
