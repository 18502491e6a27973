#pragma once
// The inverse methods of the compensator and their names (the one home of both: messages
// print a method by name, never as its number).
#include <cstdint>

namespace pihyst {

enum class Method : std::uint8_t { classical, singularity_free, preview };

constexpr bool is_method(double v) noexcept { return v == 0.0 || v == 1.0 || v == 2.0; }

constexpr const char* method_name(Method m) noexcept {
  return m == Method::classical ? "classical" : m == Method::singularity_free ? "singularity-free" : "preview";
}

}  // namespace pihyst
