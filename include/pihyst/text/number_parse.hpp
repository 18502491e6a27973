#pragma once
// The one number parser of every loader and command-line option that reads text:
// std::from_chars, so it does not depend on the process locale (strtod reads "1,5"
// under a decimal-comma LC_NUMERIC and stops at "1.5"). The whole text must be the
// number; one leading '+' is allowed. Subnormals (5e-324) are numbers; "nan" and "inf"
// parse (the caller refuses them where it needs finite values).
#include <charconv>
#include <cstdint>
#include <string_view>
#include <system_error>
#include <type_traits>

namespace pihyst::text {

enum class NumberParse : std::uint8_t {
  ok,
  not_a_number,  // empty, trailing characters, not a decimal number
  out_of_range,  // a decimal number beyond the type (1e400, 1e-400 for double; -1 or 2^64 for unsigned)
};

inline NumberParse parse_number(std::string_view s, double& out) noexcept {
  if (s.size() > 1 && s[0] == '+' && s[1] != '-' && s[1] != '+') s.remove_prefix(1);
  if (s.empty()) return NumberParse::not_a_number;
  double v = 0.0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v, std::chars_format::general);
  if (r.ptr != s.data() + s.size() || (r.ec != std::errc() && r.ec != std::errc::result_out_of_range))
    return NumberParse::not_a_number;
  if (r.ec == std::errc::result_out_of_range) return NumberParse::out_of_range;
  out = v;
  return NumberParse::ok;
}

// Decimal integers; a '-' before an unsigned is out of range, not a wrap-around.
template <class Int>
NumberParse parse_integer(std::string_view s, Int& out) noexcept {
  if (s.size() > 1 && s[0] == '+' && s[1] != '-' && s[1] != '+') s.remove_prefix(1);
  if (s.empty()) return NumberParse::not_a_number;
  bool negative_unsigned = false;
  if constexpr (!std::is_signed_v<Int>) {
    if (s[0] == '-') {
      negative_unsigned = true;
      s.remove_prefix(1);
      if (s.empty()) return NumberParse::not_a_number;
    }
  }
  Int v{};
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v, 10);
  if (r.ptr != s.data() + s.size() || (r.ec != std::errc() && r.ec != std::errc::result_out_of_range))
    return NumberParse::not_a_number;
  if (r.ec == std::errc::result_out_of_range) return NumberParse::out_of_range;
  if (negative_unsigned && v != 0) return NumberParse::out_of_range;
  out = v;
  return NumberParse::ok;
}

}  // namespace pihyst::text
