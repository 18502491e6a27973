#pragma once
// Command-line values of every pihyst program, checked the same way (CLI11 validators):
//   - an option whose value is missing gets its own message instead of taking the next
//     option as its value ("--model --trajectory t.csv" said "--trajectory is required");
//   - numbers are read with pihyst::text::parse_number / parse_integer (std::from_chars: locale-
//     independent, the whole text, range checked: "--seed -1" and "--seed 2^64" are
//     refused, not wrapped to 2^64-1);
//   - echoed values are truncated and their control bytes escaped (pihyst::text::echo_text).
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "pihyst/text/echo_text.hpp"
#include "pihyst/text/number_parse.hpp"
#include "pihyst/text/number_text.hpp"

namespace pihyst::app {

// "--x" or "-x": the next option, not a value (negative numbers are values).
inline bool looks_like_option(const std::string& v) {
  if (v.size() >= 2 && v[0] == '-' && v[1] == '-') return true;
  return v.size() == 2 && v[0] == '-' && std::isalpha(static_cast<unsigned char>(v[1]));
}

inline std::string missing_value_text(const std::string& v) {
  return "missing its value (the next argument '" + pihyst::text::echo_text(v) + "' is an option)";
}

// A number in [lo, hi] (unit for the message, e.g. "s"); refuses nan/inf.
inline CLI::Validator number_in(double lo, double hi, const std::string& unit = "") {
  const std::string u = unit.empty() ? "" : " " + unit;
  const std::string range = "[" + pihyst::text::number_text(lo) + ", " + pihyst::text::number_text(hi) + "]" + u;
  return CLI::Validator(
      [lo, hi, u, range](std::string& v) -> std::string {
        if (looks_like_option(v)) return missing_value_text(v);
        double d = 0;
        const pihyst::text::NumberParse p = pihyst::text::parse_number(v, d);
        if (p == pihyst::text::NumberParse::not_a_number) return "'" + pihyst::text::echo_text(v) + "' is not a number";
        if (p == pihyst::text::NumberParse::out_of_range || !(d >= lo && d <= hi))
          return pihyst::text::echo_text(v) + u + " is outside " + range;
        return "";
      },
      "NUMBER in " + range);
}

// Any finite number.
inline CLI::Validator finite_number() {
  return CLI::Validator(
      [](std::string& v) -> std::string {
        if (looks_like_option(v)) return missing_value_text(v);
        double d = 0;
        const pihyst::text::NumberParse p = pihyst::text::parse_number(v, d);
        if (p == pihyst::text::NumberParse::not_a_number) return "'" + pihyst::text::echo_text(v) + "' is not a number";
        if (p == pihyst::text::NumberParse::out_of_range || !std::isfinite(d)) return pihyst::text::echo_text(v) + " is not a finite number";
        return "";
      },
      "NUMBER");
}

// An integer in [lo, hi] of type Int (no wrap-around, no silent clamping).
template <class Int>
CLI::Validator integer_in(Int lo = std::numeric_limits<Int>::min(), Int hi = std::numeric_limits<Int>::max()) {
  const std::string range = "[" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  return CLI::Validator(
      [lo, hi, range](std::string& v) -> std::string {
        if (looks_like_option(v)) return missing_value_text(v);
        Int n{};
        const pihyst::text::NumberParse p = pihyst::text::parse_integer(v, n);
        if (p == pihyst::text::NumberParse::not_a_number) return "'" + pihyst::text::echo_text(v) + "' is not an integer";
        if (p == pihyst::text::NumberParse::out_of_range || n < lo || n > hi) return pihyst::text::echo_text(v) + " is outside " + range;
        return "";
      },
      "INTEGER in " + range);
}

// One of the listed words (CLI::IsMember, which would take a following option as the value).
inline CLI::Validator one_of(std::vector<std::string> words) {
  std::string list;
  for (const auto& w : words) list += (list.empty() ? "" : ",") + w;
  return CLI::Validator(
      [words, list](std::string& v) -> std::string {
        if (looks_like_option(v)) return missing_value_text(v);
        for (const auto& w : words)
          if (v == w) return "";
        return pihyst::text::echo_text(v) + " not in {" + list + "}";
      },
      "{" + list + "}");
}

// Every option of `app` and its subcommands that takes a value refuses an option as its
// value. Call once after declaring the options (the numeric validators above check too).
inline void refuse_options_as_values(CLI::App& app) {
  const CLI::Validator not_an_option(
      [](std::string& v) -> std::string { return looks_like_option(v) ? missing_value_text(v) : std::string(); }, "");
  for (CLI::Option* opt : app.get_options())
    if (opt->get_items_expected_min() > 0 && !opt->get_positional()) opt->check(not_an_option);
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) refuse_options_as_values(*sub);
}

// A comma-separated list option (CLI11 ->delimiter(',')) with an empty item ("0,,1", "0,",
// ",1"): CLI11 drops the empty item silently; the message that refuses it, or "". Looks
// at every value of the `options` in argv (as "--opt v" and "--opt=v").
inline std::string empty_list_item(int argc, char** argv, std::initializer_list<const char*> options) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    for (const char* o : options) {
      const std::string opt = o;
      std::string v;
      if (a == opt && i + 1 < argc) v = argv[i + 1];
      else if (a.rfind(opt + "=", 0) == 0) v = a.substr(opt.size() + 1);
      else continue;
      if (v.find(",,") != std::string::npos || (!v.empty() && (v.front() == ',' || v.back() == ',')))
        return opt + " " + pihyst::text::echo_text(v) + ": an empty item in the comma-separated list";
    }
  }
  return "";
}

}  // namespace pihyst::app
