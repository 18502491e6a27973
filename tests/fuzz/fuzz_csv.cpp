// libFuzzer target: the CSV reader (BOM, linear header check, pihyst::text::parse_number, ignored
// text columns) and the time-column check. Any input either parses into finite numbers
// of consistent shape or is refused with io::InputError whose message is bounded.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include <pihyst/io/csv.hpp>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const auto t = pihyst::io::parse_csv(text, "fuzz.csv", {"t", "z"});
    if (t.names.size() != 2 || t.columns.size() != 2) __builtin_trap();
    for (const auto& col : t.columns) {
      if (col.size() != t.rows()) __builtin_trap();
      for (double v : col)
        if (!std::isfinite(v)) __builtin_trap();
    }
    pihyst::io::require_increasing_time(t, "fuzz.csv");
  } catch (const pihyst::io::InputError& e) {
    // echoed fields are truncated: a message never grows with the input
    if (std::string_view(e.what()).size() > 1024) __builtin_trap();
    for (const char* c = e.what(); *c; ++c)
      if (static_cast<unsigned char>(*c) < 0x20) __builtin_trap();  // control bytes escaped
  }
  return 0;
}
