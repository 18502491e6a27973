#pragma once
// "A whole number of samples / cycles", the one test every such check uses. v is a product
// or quotient of a few configured values (a period times a rate, k / f_min times f), each
// correctly rounded; what rounding can cause is a few ulps of v relative to those operands,
// |v - round(v)| <= ops x eps x |v|, never a share of v itself large enough to hide a
// fraction of a sample (1e-6 of 100000 samples accepted 100000.08).
#include <cmath>
#include <limits>

namespace pihyst::text {

// ops: the number of rounded operations that produced v (default 8, generous for a
// handful of products and quotients of configured values).
inline bool is_whole_number(double v, int ops = 8) noexcept {
  if (!std::isfinite(v)) return false;
  return std::fabs(v - std::nearbyint(v)) <= ops * std::numeric_limits<double>::epsilon() * std::fabs(v);
}

}  // namespace pihyst::text
