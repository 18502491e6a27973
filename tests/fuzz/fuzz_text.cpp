// libFuzzer target: the text paths every loader and option shares:
//   - pihyst::text::parse_number / parse_integer (std::from_chars): any text either parses or is
//     refused; a finite number printed with exact_number_text reads back to the same bits,
//     subnormals included; an integer prints back to its text's value;
//   - pihyst::text::echo_text: bounded (max + marker) and free of control bytes, whatever the input;
//   - io::read_input_file: the bytes written to a regular file come back whole within the
//     limit, and a larger file or UTF-16/UTF-32 text (io::wide_text_encoding) is refused with
//     InputError.
#include <unistd.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <string_view>

#include <pihyst/text/echo_text.hpp>
#include <pihyst/io/input_file.hpp>
#include <pihyst/text/number_parse.hpp>
#include <pihyst/text/number_text.hpp>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  namespace io = pihyst::io;

  double v = 0;
  if (pihyst::text::parse_number(text, v) == pihyst::text::NumberParse::ok && std::isfinite(v)) {
    double back = 0;
    if (pihyst::text::parse_number(pihyst::text::exact_number_text(v), back) != pihyst::text::NumberParse::ok) __builtin_trap();
    if (std::memcmp(&back, &v, sizeof v) != 0 && !(v == 0 && back == 0)) __builtin_trap();
  }
  std::uint64_t u = 0;
  if (pihyst::text::parse_integer(text, u) == pihyst::text::NumberParse::ok) {
    std::uint64_t again = 0;
    if (pihyst::text::parse_integer(std::to_string(u), again) != pihyst::text::NumberParse::ok || again != u) __builtin_trap();
  }
  long long s = 0;
  if (pihyst::text::parse_integer(text, s) == pihyst::text::NumberParse::ok) {
    long long again = 0;
    if (pihyst::text::parse_integer(std::to_string(s), again) != pihyst::text::NumberParse::ok || again != s) __builtin_trap();
  }

  const std::string e = pihyst::text::echo_text(text, 64);
  if (e.size() > 4 * 64 + 40) __builtin_trap();
  for (char c : e)
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) __builtin_trap();

  // the bounded reader on a regular file holding the input
  char path[] = "/tmp/pihyst-fuzz-text-XXXXXX";
  const int fd = ::mkstemp(path);
  if (fd < 0) return 0;
  const bool wrote = ::write(fd, data, size) == static_cast<ssize_t>(size);
  ::close(fd);
  if (wrote) {
    const io::InputKind small{"fuzz file", 256};
    try {
      const std::string got = io::read_input_file(path, small);
      if (size > small.max_bytes || got != text || io::wide_text_encoding(got)) __builtin_trap();
    } catch (const io::InputError&) {
      if (size <= small.max_bytes && !io::wide_text_encoding(std::string(text))) __builtin_trap();
    }
  }
  ::unlink(path);
  return 0;
}
