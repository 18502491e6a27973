#pragma once
// The text of a number in every error message: 10 significant digits ("%.10g"), so a
// refused value reads as it was written (0.1, 1e+06, nan) without float noise.
#include <cstdio>
#include <string>

namespace pihyst {

inline std::string number_text(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
}

}  // namespace pihyst
