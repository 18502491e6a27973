#pragma once
// A piece of user input as a message shows it: control bytes escaped (\n, \t, \r, \0,
// \xNN), so a NUL or an escape sequence cannot cut or garble the message, and at most
// max_bytes of it, with a marker that says how much was left out, so a 100 MB field does
// not put 100 MB on stderr.
#include <cstddef>
#include <string>
#include <string_view>

namespace pihyst::text {

inline constexpr std::size_t echo_max_bytes = 80;

inline std::string echo_text(std::string_view s, std::size_t max_bytes = echo_max_bytes) {
  std::size_t keep = s.size();
  if (keep > max_bytes) {
    keep = max_bytes;
    // never cut a UTF-8 sequence in two
    while (keep > 0 && (static_cast<unsigned char>(s[keep]) & 0xC0) == 0x80) --keep;
  }
  std::string out;
  out.reserve(keep + 32);
  static const char hex[] = "0123456789abcdef";
  for (std::size_t i = 0; i < keep; ++i) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c == '\n') out += "\\n";
    else if (c == '\t') out += "\\t";
    else if (c == '\r') out += "\\r";
    else if (c == 0) out += "\\0";
    else if (c < 0x20 || c == 0x7f) {
      out += "\\x";
      out += hex[c >> 4];
      out += hex[c & 15];
    } else {
      out += static_cast<char>(c);
    }
  }
  if (keep < s.size()) out += "...[" + std::to_string(s.size() - keep) + " more bytes]";
  return out;
}

}  // namespace pihyst::text
