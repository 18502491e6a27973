#pragma once
// What `pihyst info` prints about a model, as JSON (the tool and the Python module's
// Model.conditioning()): S, the sign pattern, and the singularity-free transformed
// weights w2 and Table I points x_i, a_i, b_i (or the reason they do not exist).
#include <nlohmann/json.hpp>

#include "pihyst/io/model_file.hpp"

namespace pihyst::tools {

nlohmann::json model_info_json(const io::ModelFile& model);

}  // namespace pihyst::tools
