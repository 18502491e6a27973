#pragma once
// The lanes of the per-sample sums (eq 3) and play updates (eq 1): a native vector of
// float or double where the compiler has one (GCC/Clang vector extensions on SSE2,
// AVX or NEON), and the same lane structure in plain scalar code elsewhere (Cortex-M,
// MSVC, long double). A weighted sum keeps two vectors of partial sums (the order is
// spelled out in play_operator.hpp's detail::dot); weighted_sum and the fused play update
// add in the same order, so every sum of eq (3) over the same weights and states gives
// the identical result within one build. Independent partials also keep FMA contraction
// (4 cycles against an add's 2 on x86) off a serial chain of n steps.
#include <cstddef>
#include <cstring>
#include <type_traits>

namespace pihyst {

#if defined(__GNUC__) && defined(__AVX__)
inline constexpr std::size_t simd_bytes = 32;
#elif defined(__GNUC__) && (defined(__SSE2__) || defined(__ARM_NEON))
inline constexpr std::size_t simd_bytes = 16;
#else
inline constexpr std::size_t simd_bytes = 0;  // no native vectors: scalar lanes
#endif

// Whether T's sums run on native vectors in this build.
template <class T>
inline constexpr bool simd_lanes = simd_bytes != 0 && (std::is_same_v<T, float> || std::is_same_v<T, double>);

// Values of T in one native vector (2 for the scalar build: the same ILP as SSE2 double).
template <class T>
inline constexpr std::size_t vector_lanes = simd_lanes<T> ? simd_bytes / sizeof(T) : 2;

#if defined(__GNUC__)
namespace simd {
template <class T>
struct Vec {
  typedef T type __attribute__((vector_size(simd_bytes != 0 ? simd_bytes : sizeof(T))));
};
template <class T>
using V = typename Vec<T>::type;
// Half a vector (e.g. 4 floats with AVX): the tail of a sum.
template <class T>
struct HalfVec {
  typedef T type __attribute__((vector_size(simd_bytes >= 2 * sizeof(T) ? simd_bytes / 2 : sizeof(T))));
};
template <class T>
using Half = typename HalfVec<T>::type;
template <class T>
inline Half<T> load_half(const T* p) noexcept {
  Half<T> v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

template <class T>
inline V<T> load(const T* p) noexcept {
  V<T> v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
template <class T>
inline void store(T* p, V<T> v) noexcept {
  std::memcpy(p, &v, sizeof v);
}
// Lane-wise min/max with std::min/std::max's semantics (the first operand on ties/NaN).
template <class T, class Vx>
inline Vx min(Vx a, Vx b) noexcept {
  return b < a ? b : a;
}
template <class T, class Vx>
inline Vx max(Vx a, Vx b) noexcept {
  return a < b ? b : a;
}
}  // namespace simd
#endif

}  // namespace pihyst
