#pragma once
// The coupled model file (docs/model-file.md "Many axes"): a stage of A axes, z = K Γ(x)
// (math.md §9.1), as `pihyst identify` writes it from multi-axis records. It spells its keys
// as ffctl's configuration does (docs/ffctl.md "Many axes"): one `[[axis]]` table per axis,
// with `name` and `[axis.model] file` (a one-axis model file, relative to this file's
// directory), and `[coupling] matrix` (A rows of A numbers, row i axis i's sensor, column j
// axis j's actuator; `pihyst identify` writes it with diag(K) = 1, math.md §9.6).
#include <string>
#include <string_view>
#include <vector>

#include "pihyst/io/model_file.hpp"

namespace pihyst::io {

struct CoupledModelFile {
  std::string description;               // optional, informational
  std::vector<std::string> names;        // each axis's name (unique)
  std::vector<std::string> model_files;  // each axis's [axis.model] file as written (relative to the file)
  std::vector<ModelFile> models;         // each loaded (load_coupled_model_file)
  std::vector<double> coupling;          // K, A x A row-major
  std::size_t axes() const { return names.size(); }
};

// Parses and validates (unknown keys, 1 to 4 axes, unique names, K A x A, finite, not
// singular, condition number at most 1e6); `directory` resolves the relative model files,
// which are loaded and validated as model files. InputError naming the field
// ("axis[1].name", "coupling.matrix[0][1]", ...).
CoupledModelFile parse_coupled_model(std::string_view toml_text, const std::string& source, const std::string& directory);
CoupledModelFile load_coupled_model_file(const std::string& path);
// TOML text that parse_coupled_model reads back (numbers to 17 significant digits); the
// models themselves are written apart (to_toml of each, at model_files).
std::string to_toml(const CoupledModelFile& m);

}  // namespace pihyst::io
