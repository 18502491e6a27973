#pragma once
// Human-readable error text for tools (allocates; not for the real-time path).
#include <cstdio>
#include <string>

#include "pihyst/error.hpp"

namespace pihyst::text {

inline std::string to_string(const Error& e) {
  std::string s = e.field;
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
  if (e.code != Errc::empty) {
    char buf[64];
    std::snprintf(buf, sizeof buf, " = %.10g", e.value);
    s += buf;
  }
  s += ": ";
  s += describe(e.code);
  return s;
}

}  // namespace pihyst::text
