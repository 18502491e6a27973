#pragma once
// What the TOML loaders (model files, ffctl configurations) say about a node in their
// messages: where it is (file:line), its value as the file spells it, and the refusal
// of keys a section does not have. Private to the library's sources.
#include <initializer_list>
#include <locale>
#include <sstream>
#include <string>
#include <string_view>
#include <type_traits>

#include <toml++/toml.h>

#include "pihyst/text/number_text.hpp"
#include "pihyst/text/echo_text.hpp"
#include "pihyst/io/input_error.hpp"

namespace pihyst::io::toml_text {

inline std::string where(const std::string& source, const toml::node& node) {
  const auto line = node.source().begin.line;
  return line > 0 ? source + ":" + std::to_string(line) : source;
}

// The value as the file spells it: "x" for strings, the number, true/false; arrays and
// tables (which a message cannot show whole) as the caller names them.
inline std::string show(const toml::node& n, const char* array_text, const char* table_text) {
  std::ostringstream os;
  os.imbue(std::locale::classic());  // integers, dates: not in a host's locale
  n.visit([&](auto&& v) {
    using V = std::decay_t<decltype(v)>;
    if constexpr (std::is_same_v<V, toml::array>) os << array_text;
    else if constexpr (std::is_same_v<V, toml::table>) os << table_text;
    else if constexpr (std::is_same_v<V, toml::value<std::string>>) os << '"' << text::echo_text(v.get()) << '"';
    else if constexpr (std::is_same_v<V, toml::value<double>>) os << text::number_text(v.get());
    else os << v;
  });
  return os.str();
}

// What a node holds, for "expected ..., got <kind>". A loader whose numbers all sit in
// arrays names a lone number `number_text` instead (the model file: "a single number").
inline const char* type_name(const toml::node& n, const char* number_text = nullptr) {
  switch (n.type()) {
    case toml::node_type::string: return "a string";
    case toml::node_type::boolean: return "a boolean";
    case toml::node_type::array: return "an array";
    case toml::node_type::table: return "a table";
    case toml::node_type::date:
    case toml::node_type::time:
    case toml::node_type::date_time: return "a date/time";
    case toml::node_type::integer: return number_text ? number_text : "an integer";
    case toml::node_type::floating_point: return number_text ? number_text : "a number";
    default: return "a value";
  }
}

// Refuses the first key of `t` not in `allowed`, naming it (prefix + key) and the keys allowed.
inline void refuse_unknown_keys(const toml::table& t, const std::string& source, const std::string& prefix,
                                std::initializer_list<std::string_view> allowed) {
  for (auto&& [key, node] : t) {
    bool known = false;
    for (auto a : allowed) known = known || key.str() == a;
    if (!known) {
      std::string list;
      for (auto a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
      throw InputError(where(source, node) + ": unknown key '" + text::echo_text(prefix + std::string(key.str())) +
                       "' (allowed: " + list + ")");
    }
  }
}

}  // namespace pihyst::io::toml_text
