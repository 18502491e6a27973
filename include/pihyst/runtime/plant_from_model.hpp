#pragma once
// The simulated plant made from a model file (an identified actuator): ffctl's
// `backend.sim.model_file` and pihyst.sim.Plant(model_file=..., model=...) both call it, so
// the plant is the model, with the D/A, amplifier and sensor around it sized to fit it.
#include "pihyst/io/model_file.hpp"
#include "pihyst/runtime/sim_plant.hpp"

namespace pihyst::runtime {

// Sets cfg's actuator to the model: its plays (weights as the rate-0 weights, its rate
// slopes when the law is on the input's rate), dead zone and creep (model_creep_*); the
// sensor offset to the model's [output] offset; the D/A and amplifier ranges to the model's
// input range (the amplifier's gain kept); and the sensor's range to the model's reachable
// output range widened by half its span on each side (the rate law, creep and a feedback
// path move the output past the static major loop), in the sensor's coordinates. The
// caller applies explicit settings afterwards, which win. Throws driver::ConfigError naming
// `field` (e.g. "backend.sim.model_file") for a model the plant cannot be: a rate law on
// another rate than the input's, or a log-law creep already switched on.
void apply_model(SimPlantConfig& cfg, const io::ModelFile& model, const std::string& field);

}  // namespace pihyst::runtime
