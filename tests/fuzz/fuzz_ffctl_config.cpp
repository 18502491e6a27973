// libFuzzer target: the ffctl configuration loader. Any input either loads (every field
// validated) or is refused with an exception whose text names the problem.
#include <cstddef>
#include <cstdint>
#include <exception>
#include <string_view>

#include <pihyst/ffctl/ffctl_config.hpp>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    (void)pihyst::ffctl::parse_ffctl_config(text, "fuzz.toml", PIHYST_SOURCE_DIR "/configs");
  } catch (const std::exception& e) {
    if (e.what()[0] == '\0') __builtin_trap();  // a refusal must say why
  }
  return 0;
}
