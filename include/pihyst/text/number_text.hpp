#pragma once
// The text of a number in every message and output file, independent of the process
// locale (a host may set LC_NUMERIC to one with a decimal comma): std::to_chars, as
// printf's "%.Ng" in the C locale. Messages use 10 significant digits, so a refused value
// reads as it was written (0.1, 1e+06, nan) without float noise; files use 17, which
// reads back to the same double (subnormals included).
#include <charconv>
#include <cmath>
#include <limits>
#include <string>

namespace pihyst::text {

inline std::string number_text(double v, int significant_digits = 10) {
  char b[40];
  const auto r = std::to_chars(b, b + sizeof b, v, std::chars_format::general, significant_digits);
  return std::string(b, r.ptr);
}

// Round-trip text of a double (17 significant digits), for files read back.
inline std::string exact_number_text(double v) { return number_text(v, 17); }

// The text of v with as many digits (10 to 17) as it takes to differ from the texts of
// the values it is compared with in the same message, so "10.0000000001 V is outside
// [0, 10]" never reads "10 V is outside [0, 10]".
inline std::string number_text_apart(double v, double other1, double other2 = std::numeric_limits<double>::quiet_NaN()) {
  for (int digits = 10; digits < 17; ++digits) {
    const std::string s = number_text(v, digits);
    const bool clash1 = v != other1 && s == number_text(other1, digits);
    const bool clash2 = v != other2 && !std::isnan(other2) && s == number_text(other2, digits);
    if (!clash1 && !clash2) return s;
  }
  return number_text(v, 17);
}

}  // namespace pihyst::text
