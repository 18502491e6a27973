#pragma once
// The compensator method as configurations and command lines spell it. method_name()
// (compensator.hpp) writes it; parse_method() is the one reader, for ffctl's
// compensator.method and `pihyst plan --method`. Both spellings of singularity-free are
// accepted everywhere.
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "pihyst/compensator.hpp"

namespace pihyst::text {

struct MethodSpelling {
  std::string_view text;
  Method method;
};

// The first spelling of each method is method_name()'s.
inline constexpr MethodSpelling method_spellings[] = {
    {"singularity-free", Method::singularity_free},
    {"singularity_free", Method::singularity_free},
    {"preview", Method::preview},
    {"classical", Method::classical},
};

inline std::optional<Method> parse_method(std::string_view text) noexcept {
  for (const MethodSpelling& s : method_spellings)
    if (s.text == text) return s.method;
  return std::nullopt;
}

// Every accepted spelling (for a command line's list of choices).
inline std::vector<std::string> method_texts() {
  std::vector<std::string> v;
  for (const MethodSpelling& s : method_spellings) v.emplace_back(s.text);
  return v;
}

// The methods by their names, for messages: "singularity-free", "preview" or "classical".
inline std::string method_choices_text() {
  std::vector<std::string_view> names;
  for (const MethodSpelling& s : method_spellings)
    if (s.text == method_name(s.method)) names.push_back(s.text);
  std::string out;
  for (std::size_t i = 0; i < names.size(); ++i)
    out += (i == 0 ? "" : i + 1 == names.size() ? " or " : ", ") + ("\"" + std::string(names[i]) + "\"");
  return out;
}

}  // namespace pihyst::text
