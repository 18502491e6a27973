#pragma once
// Human-readable error text for tools (allocates; not for the real-time path).
#include <cstdio>
#include <string>

#include "pihyst/error.hpp"
#include "pihyst/method.hpp"

namespace pihyst::text {

// Why the value is refused: what the field accepts where the check says it, else the
// code's description.
inline std::string reason(const Error& e) {
  return e.expected ? std::string("must be ") + e.expected : std::string(describe(e.code));
}

inline std::string to_string(const Error& e) {
  // a multi-axis configuration's field names its axis: "axis[1].play.weights[2] = ..."
  std::string s = e.axis != no_index ? "axis[" + std::to_string(e.axis) + "]." + e.field : std::string(e.field);
  if (e.code == Errc::size_mismatch) {
    // index holds the expected count, value the count found
    s += " has " + std::to_string(static_cast<long long>(e.value)) + " elements, expected " +
         std::to_string(e.index) + ": " + describe(e.code);
    return s;
  }
  if (e.code == Errc::over_capacity) {
    // index holds the capacity, value the count found
    s += " has " + std::to_string(static_cast<long long>(e.value)) + " elements, more than the capacity " +
         std::to_string(e.index) + " this type was compiled for";
    return s;
  }
  if (e.index != no_index) s += "[" + std::to_string(e.index) + "]";
  if (e.code == Errc::unsupported_method) {
    // a method by its name, never its enum number
    if (is_method(e.value)) {
      s += std::string(" = \"") + method_name(static_cast<Method>(static_cast<int>(e.value))) + "\": " + describe(e.code);
    } else {
      char buf[64];
      std::snprintf(buf, sizeof buf, " = %.10g", e.value);
      s += std::string(buf) + ": no such method (classical, singularity-free or preview)";
    }
    return s;
  }
  if (e.code != Errc::empty) {
    char buf[64];
    std::snprintf(buf, sizeof buf, " = %.10g", e.value);
    s += buf;
  }
  s += ": ";
  s += reason(e);
  return s;
}

}  // namespace pihyst::text
