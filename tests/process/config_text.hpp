#pragma once
// A shipped configuration (configs/NAME) made usable from a scratch directory.
#include <gtest/gtest.h>

#include <string>
#include <utility>
#include <vector>

#include "process_support.hpp"

namespace pihyst::test {

// configs/NAME with its model path made absolute (the copy lives elsewhere), then each
// (from, to) replacement applied once; a `from` the file lacks fails the test.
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
  replace("file = \"models/", "file = \"" + source + "/configs/models/");  // whichever model it names
  for (const auto& [from, to] : replacements) replace(from, to);
  return text;
}

}  // namespace pihyst::test
