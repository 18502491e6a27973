#include "pihyst/tools/model_info.hpp"

#include <vector>

#include "pihyst/compensator.hpp"
#include "pihyst/conditioning.hpp"
#include "pihyst/model.hpp"
#include "pihyst/reachable_range.hpp"
#include "pihyst/text/error_text.hpp"

namespace pihyst::tools {

namespace {

// The output range a trajectory can use once the actuator has been through its major
// loop (the initial, e.g. virgin, state is left behind): the play states after loading
// to input.max (a monotone segment ends where a jump ends: each play clamps, eq (2)),
// then the major loop from there (reachable_range.hpp), through the dead zone (eq 5);
// the loop's bottom after unloading to input.min and its top at input.max. Rate-independent
// weights, without creep's drift. In the sensor's coordinates (output.offset).
nlohmann::json usable_range_json(const io::ModelFile& m) {
  PiModel<double> g;
  if (g.configure(m.params())) return nullptr;  // the loader validated it
  (void)g.step(m.input_max);
  const Span<const double> loaded = g.pi().bank().state();
  const std::vector<double> p(loaded.begin(), loaded.end());
  const ReachableRange<double> y = reachable_pi_range<double, dynamic_size>(
      Span<const double>(m.play_thresholds), Span<const double>(m.play_weights), Span<const double>(p), m.input_min,
      m.input_max);
  const ReachableRange<double> z = reachable_output_range(y, g.dead_zone());
  const double top = g.output();
  const double bottom = g.step(m.input_min);
  return {{"lo", m.sensor_z(z.lo)}, {"hi", m.sensor_z(z.hi)}, {"loop_bottom", m.sensor_z(bottom)},
          {"loop_top", m.sensor_z(top)}, {"units", "um"}};
}

}  // namespace

nlohmann::json model_info_json(const io::ModelFile& model) {
  using nlohmann::json;
  Conditioning<double> cond;
  cond.prepare(model.play_weights.size());
  analyse_conditioning<double>(model.play_weights, model.zero_tolerance, cond);
  json j;
  if (!model.name.empty()) j["name"] = model.name;
  j["plays"] = model.play_weights.size();
  j["dead_zones"] = model.dz_weights.size();
  j["input_range"] = {model.input_min, model.input_max};
  j["output_offset"] = model.output_offset;
  j["usable_output_range"] = usable_range_json(model);
  j["cumulative_sums"] = std::vector<double>(cond.cumulative.begin(), cond.cumulative.end());
  j["well_conditioned"] = cond.well_conditioned();
  j["sign_pattern"] = cond.pattern == SignPattern::well_conditioned    ? "well-conditioned"
                      : cond.pattern == SignPattern::nonpositive_prefix ? "non-positive prefix"
                                                                        : "unsupported";
  Compensator<double> comp;
  const Error e = comp.configure(model.params(), model.compensator_options(Method::singularity_free));
  if (e) {
    j["singularity_free"] = text::to_string(e);
  } else {
    const auto& pts = comp.table_one();
    const auto w2 = comp.inverted_weights();
    j["singularity_free"] = {{"w2", std::vector<double>(w2.begin(), w2.end())}, {"x", pts.x}, {"a", pts.a}, {"b", pts.b}};
  }
  return j;
}

}  // namespace pihyst::tools
