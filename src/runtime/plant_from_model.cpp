#include "pihyst/runtime/plant_from_model.hpp"

#include <algorithm>

#include "pihyst/model.hpp"
#include "pihyst/reachable_range.hpp"

namespace pihyst::runtime {

void apply_model(SimPlantConfig& cfg, const io::ModelFile& model, const std::string& field) {
  const std::string what = model.source.empty() ? std::string("the model") : model.source;
  if (model.rate_dependent() && model.rate.source != RateSource::input)
    throw driver::ConfigError(field, what,
                              "its rate law is on another rate than the input's (rate.source); the simulated "
                              "plant's weights follow its input's rate (V/s): give a model identified with "
                              "rate.source = \"input\", or a rate-independent one");
  if (model.has_creep() && cfg.creep.enabled)
    throw driver::ConfigError(field, what,
                              "the model has creep and backend.sim.creep.enabled is true: give one creep, not both");
  cfg.play_thresholds = model.play_thresholds;
  cfg.weight_alpha = model.play_weights;
  cfg.weight_beta = model.rate_dependent() ? model.rate_slopes : std::vector<double>(model.play_weights.size(), 0.0);
  if (model.rate_dependent()) {
    cfg.velocity_filter_s = model.rate.time_constant;
    cfg.max_rate_v_per_s = model.rate.max_rate;  // the law's range (math.md §5.7), V/s as the plant's
  }
  cfg.dz_thresholds = model.dz_thresholds;
  cfg.dz_weights = model.dz_weights;
  cfg.model_creep_thresholds = model.creep_thresholds;
  cfg.model_creep_time_constants = model.creep_time_constants;
  cfg.model_creep_weights = model.creep_weights;
  cfg.sensor_offset_um = model.output_offset;
  // the input range through the D/A and the amplifier, its gain kept
  cfg.dac_min_v = model.input_min;
  cfg.dac_max_v = model.input_max;
  cfg.amplifier_min_v = cfg.amplifier_gain * model.input_min;
  cfg.amplifier_max_v = cfg.amplifier_gain * model.input_max;
  // the sensor: the major loop's output with creep (reachable_range.hpp), widened
  PiModel<double> g;
  ReachableRange<double> z{};
  if (!g.configure(model.params()))
    z = reachable_model_range<double, dynamic_size>(Span<const double>(model.play_thresholds),
                                                    Span<const double>(model.play_weights), Span<const double>(),
                                                    model.input_min, model.input_max, g.dead_zone(), model.creep_params());
  const double margin = std::max(0.5 * z.span(), 1e-3);
  cfg.sensor_min_um = model.sensor_z(z.lo - margin);
  cfg.sensor_max_um = model.sensor_z(z.hi + margin);
}

}  // namespace pihyst::runtime
