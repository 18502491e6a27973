// libFuzzer target: the CSV reader and the time-column check. Any input either parses
// into finite numbers of consistent shape or is refused with io::InputError.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include <pihyst/io/csv.hpp>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const auto t = pihyst::io::parse_csv(text, "fuzz.csv", {"t", "z"});
    for (const auto& col : t.columns) {
      if (col.size() != t.rows()) __builtin_trap();
      for (double v : col)
        if (!std::isfinite(v)) __builtin_trap();
    }
    pihyst::io::require_increasing_time(t, "fuzz.csv");
  } catch (const pihyst::io::InputError&) {
  }
  return 0;
}
