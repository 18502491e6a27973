#pragma once
// A shipped configuration (configs/NAME) made usable from a scratch directory.
#include <gtest/gtest.h>

#include <string>
#include <utility>
#include <vector>

#include "process_support.hpp"

namespace pihyst::test {

// configs/NAME with its model paths made absolute (the copy lives elsewhere; a file of many
// axes names one per axis), then each (from, to) replacement applied once; a `from` the file
// lacks fails the test.
inline std::string config_text(const std::string& name,
                               const std::vector<std::pair<std::string, std::string>>& replacements = {}) {
  const std::string source = PIHYST_SOURCE_DIR;
  std::string text = slurp(source + "/configs/" + name);
  auto replace = [&](const std::string& from, const std::string& to) {
    const auto p = text.find(from);
    if (p == std::string::npos) {
      ADD_FAILURE() << "configs/" << name << " has no '" << from << "'";
      return;
    }
    text.replace(p, from.size(), to);
  };
  const std::string rel = "file = \"models/", abs = "file = \"" + source + "/configs/models/";
  if (text.find(rel) == std::string::npos) ADD_FAILURE() << "configs/" << name << " names no model";
  for (std::size_t p = 0; (p = text.find(rel, p)) != std::string::npos; p += abs.size()) text.replace(p, rel.size(), abs);
  for (const auto& [from, to] : replacements) replace(from, to);
  return text;
}

}  // namespace pihyst::test
