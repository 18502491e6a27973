#include "pihyst/tools/model_info.hpp"

#include <vector>

#include "pihyst/compensator.hpp"
#include "pihyst/conditioning.hpp"
#include "pihyst/text/error_text.hpp"

namespace pihyst::tools {

nlohmann::json model_info_json(const io::ModelFile& model) {
  using nlohmann::json;
  Conditioning<double> cond;
  cond.prepare(model.play_weights.size());
  analyse_conditioning<double>(model.play_weights, model.zero_tolerance, cond);
  json j;
  if (!model.name.empty()) j["name"] = model.name;
  j["plays"] = model.play_weights.size();
  j["dead_zones"] = model.dz_weights.size();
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
