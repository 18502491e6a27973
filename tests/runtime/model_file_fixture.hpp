#pragma once
// Shared by the model-file tests: a valid model text with one part replaced, and the
// error parse_model gives for a text.
#include <gtest/gtest.h>

#include <string>

#include <pihyst/io/model_file.hpp>

namespace pihyst::test {

// `text` with the first occurrence of `from` replaced by `to` (a missing `from` fails the test).
inline std::string replaced_in(std::string text, const std::string& from, const std::string& to) {
  const auto pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  return pos == std::string::npos ? text : text.replace(pos, from.size(), to);
}

// parse_model's error for `text` (as "m.toml"), or "(no error)".
inline std::string model_error(const std::string& text) {
  try {
    (void)pihyst::io::parse_model(text, "m.toml");
  } catch (const pihyst::io::InputError& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace pihyst::test
