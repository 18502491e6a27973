#pragma once
// The lanes of the per-sample sums (eq 3) and play updates (eq 1): a native vector of
// float or double where the compiler has one (GCC/Clang vector extensions on SSE2,
// AVX or NEON), and the same lane structure in plain scalar code elsewhere (Cortex-M,
// MSVC, long double). A weighted sum keeps two vectors of partial sums (the order is
// spelled out in play_operator.hpp's detail::dot); weighted_sum and the fused play update
// add in the same order, so every sum of eq (3) over the same weights and states gives
// the identical result within one build. Independent partials also keep a fused
// multiply-add's latency off a serial chain of n steps.
//
// Every product of these sums goes through mul_add / product below, never through a
// plain a * b + c: where the target has a fused multiply-add, GCC and Clang contract
// a * b + c (-ffp-contract=fast, GCC's default) by the code they see after unrolling and
// constant folding, so a bank filled to its capacity (a loop of compile-time length)
// would round differently from the same bank in a larger capacity. Written out, the
// rounding is the same for every capacity, inlined into any code and under any flags.
#include <cmath>
#include <cstddef>
#include <cstring>
#include <type_traits>

#if defined(__GNUC__) && defined(__FMA__)
#include <immintrin.h>
#elif defined(__GNUC__) && defined(__aarch64__) && defined(__ARM_NEON)
#include <arm_neon.h>
#endif

namespace pihyst {

#if defined(__GNUC__) && defined(__AVX__)
inline constexpr std::size_t simd_bytes = 32;
#elif defined(__GNUC__) && (defined(__SSE2__) || defined(__ARM_NEON))
inline constexpr std::size_t simd_bytes = 16;
#else
inline constexpr std::size_t simd_bytes = 0;  // no native vectors: scalar lanes
#endif

// Whether this build has a fused multiply-add instruction for T (aarch64, x86 with FMA,
// Cortex-M4F for float); the compiler may then contract a * b + c into one. GCC says so
// in __FP_FAST_FMA(F); Clang 14 does not, hence the target macros.
template <class T>
inline constexpr bool fused_mul_add =
#if defined(__FP_FAST_FMA) || defined(__FMA__) || defined(__aarch64__) || \
    (defined(__ARM_FEATURE_FMA) && defined(__ARM_FP) && (__ARM_FP & 8))
    std::is_same_v<T, double> ||
#endif
#if defined(__FP_FAST_FMAF) || defined(__FMA__) || defined(__aarch64__) || defined(__ARM_FEATURE_FMA)
    std::is_same_v<T, float> ||
#endif
    false;

// c + a * b for the sums of eq (1)-(5): one rounding (std::fma) where the target fuses,
// two (a * b + c, which the compiler then cannot contract) elsewhere.
template <class T>
inline T mul_add(T a, T b, T c) noexcept {
  if constexpr (fused_mul_add<T>)
    return std::fma(a, b, c);
  else
    return a * b + c;
}

// a * b, to be added to other products later: where the target fuses, fma(a, b, 0)
// (the same rounded product) so that the compiler cannot fuse it into that addition.
template <class T>
inline T product(T a, T b) noexcept {
  if constexpr (fused_mul_add<T>)
    return std::fma(a, b, T(0));
  else
    return a * b;
}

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
// Lane-wise c + a * b and a * b (T is the lane type), as mul_add and product above.
template <class T, class Vx>
inline Vx mul_add(Vx a, Vx b, Vx c) noexcept {
  if constexpr (!fused_mul_add<T>) {
    return a * b + c;
#if defined(__FMA__)
  } else if constexpr (std::is_same_v<T, double> && sizeof(Vx) == 32) {
    return (Vx)_mm256_fmadd_pd((__m256d)a, (__m256d)b, (__m256d)c);
  } else if constexpr (std::is_same_v<T, double> && sizeof(Vx) == 16) {
    return (Vx)_mm_fmadd_pd((__m128d)a, (__m128d)b, (__m128d)c);
  } else if constexpr (std::is_same_v<T, float> && sizeof(Vx) == 32) {
    return (Vx)_mm256_fmadd_ps((__m256)a, (__m256)b, (__m256)c);
  } else if constexpr (std::is_same_v<T, float> && sizeof(Vx) == 16) {
    return (Vx)_mm_fmadd_ps((__m128)a, (__m128)b, (__m128)c);
#elif defined(__aarch64__) && defined(__ARM_NEON)
  } else if constexpr (std::is_same_v<T, double> && sizeof(Vx) == 16) {
    return (Vx)vfmaq_f64((float64x2_t)c, (float64x2_t)a, (float64x2_t)b);
  } else if constexpr (std::is_same_v<T, float> && sizeof(Vx) == 16) {
    return (Vx)vfmaq_f32((float32x4_t)c, (float32x4_t)a, (float32x4_t)b);
  } else if constexpr (std::is_same_v<T, float> && sizeof(Vx) == 8) {
    return (Vx)vfma_f32((float32x2_t)c, (float32x2_t)a, (float32x2_t)b);
#endif
  } else {
    for (std::size_t l = 0; l < sizeof(Vx) / sizeof(T); ++l) c[l] = std::fma(a[l], b[l], c[l]);
    return c;
  }
}
template <class T, class Vx>
inline Vx product(Vx a, Vx b) noexcept {
  if constexpr (!fused_mul_add<T>)
    return a * b;
  else
    return mul_add<T>(a, b, Vx{});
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
