// libFuzzer target: the TOML model-file loader. Any input either loads or is refused
// with io::InputError; a model that loads configures every compensator method (or is
// refused with an Error), and the compensator never drives outside the input range.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include <pihyst/compensator.hpp>
#include <pihyst/io/model_file.hpp>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  pihyst::io::ModelFile m;
  try {
    m = pihyst::io::parse_model(text, "fuzz.toml");
  } catch (const pihyst::io::InputError&) {
    return 0;
  }
  if (m.play_weights.size() > 256) return 0;  // keep each run short
  for (auto method : {pihyst::Method::classical, pihyst::Method::singularity_free, pihyst::Method::preview}) {
    pihyst::Compensator<double> comp;
    if (comp.configure(m.params(), m.compensator_options(method))) continue;
    for (int i = 0; i < 64; ++i) {
      const double z = 20.0 * std::sin(0.3 * i);
      const auto r = comp.step({z, 20.0 * std::sin(0.3 * (i + 3)), true});
      if (!(r.x >= m.input_min && r.x <= m.input_max)) __builtin_trap();
    }
  }
  return 0;
}
