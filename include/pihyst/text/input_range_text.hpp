#pragma once
// The one wording of "this input sample lies outside the range": pihyst simulate (the
// model's range), pihyst identify (--input-min/--input-max) and the identification's own
// record check all refuse a sample with it. Header-only, no I/O.
#include <string>

#include "pihyst/text/number_text.hpp"

namespace pihyst::text {

// "<where>, column x: <x> V is outside <range> [<lo>, <hi>]", e.g.
// "d.csv line 3, column x: 12 V is outside the input range [0, 10]".
inline std::string outside_input_range_text(const std::string& where, double x, double lo, double hi,
                                            const std::string& range = "the input range") {
  // (as many digits as it takes to differ from the bounds: never "10 V is outside [0, 10]")
  return where + ", column x: " + number_text_apart(x, lo, hi) + " V is outside " + range + " [" + number_text(lo) + ", " +
         number_text(hi) + "]";
}

}  // namespace pihyst::text
