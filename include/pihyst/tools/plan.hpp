#pragma once
// Off-line feed-forward planning: the input voltage for a whole desired trajectory and
// the displacement the model predicts for it (pihyst plan).
#include <cstddef>
#include <limits>
#include <cstdint>
#include <string>
#include <vector>

#include "pihyst/compensator.hpp"
#include "pihyst/io/model_file.hpp"

namespace pihyst::tools {

struct PlanResult {
  std::vector<double> x;        // input, volts
  std::vector<double> z_model;  // predicted displacement
  std::vector<double> error;    // z_model - z_desired
  std::vector<std::uint32_t> flags;  // each sample's StepResult::flags (StepFlag bits)
  double rms_error = 0.0;
  double max_error = 0.0;
  std::size_t clamped = 0;  // samples whose input touched the range by round-off only
  PreviewStatus preview{};  // Method::preview only
};

// Runs the compensator over z_desired (Method::preview gets the next turning point of
// the whole trajectory as its preview). A set-point that needs an input outside
// [input.min, input.max] (beyond a relative 1e-9 of the range) is refused with an
// InputError naming `source`, the line (from `lines`, if given) and the values (its
// field() "z", index() the sample, value() the set-point). A model with creep needs the
// trajectory's sample period (s).
PlanResult plan_trajectory(const io::ModelFile& model, Method method, const std::vector<double>& z_desired,
                           const std::string& source, const std::vector<std::size_t>& lines = {},
                           double sample_period = std::numeric_limits<double>::quiet_NaN());

}  // namespace pihyst::tools
