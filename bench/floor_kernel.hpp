#pragma once
// The floor the library is measured against: the constant-law singularity-free step of
// Compensator<T, N, 3> (inverse dead zone, Table I, eq (9) inverse plays, clamp to the
// input range, forward plays, dead zones) written in the simplest vectorised form, with
// GCC vector extensions of the target's native width: 32 bytes with AVX (4 doubles /
// 8 floats), 16 bytes otherwise (SSE2: GCC scalarises a 32-byte select there). Fixed N, no rejects, no window, no flags: what one
// sample must at least compute. bench_floor checks it gives the library's x to 1e-12.
#include <algorithm>
#include <cstddef>

#include <pihyst/compensator.hpp>

namespace pihyst::bench {

template <class T, std::size_t N>
class FloorKernel {
#ifdef __AVX__
  static constexpr std::size_t kBytes = 32;
#else
  static constexpr std::size_t kBytes = 16;
#endif
  static constexpr std::size_t W = kBytes / sizeof(T);
  static constexpr std::size_t B = (N + W - 1) / W;  // vectors per bank (padding: r = w = 0)
  typedef T V __attribute__((vector_size(kBytes)));

 public:
  // From a configured compensator (singularity-free, constant law) and its model.
  template <class Comp>
  FloorKernel(const Comp& c, Span<const T> forward_thresholds) {
    auto load = [](V* dst, Span<const T> src) {
      for (std::size_t b = 0; b < B; ++b)
        for (std::size_t l = 0; l < W; ++l) dst[b][l] = b * W + l < src.size() ? src[b * W + l] : T(0);
    };
    load(ri_, c.inverse_pi().bank().thresholds());
    load(wi_, c.inverse_pi().weights());
    load(qi_, c.inverse_pi().bank().state());
    load(r_, forward_thresholds);
    load(w_, c.weights());
    for (std::size_t b = 0; b < B; ++b) p_[b] = V{};
    for (std::size_t j = 0; j < 3; ++j) {
      dzi_d_[j] = c.dead_zone_inverse().thresholds()[j];
      dzi_w_[j] = c.dead_zone_inverse().weights()[j];
    }
    a_ = c.table_one().a;
    b_ = c.table_one().b;
    T scale = 0;
    for (T v : a_) scale = std::max(scale, v < 0 ? -v : v);
    tol_ = T(64) * std::numeric_limits<T>::epsilon() * scale;
    y_prev_ = a_[0];
    lo_ = c.input_min();
    hi_ = c.input_max();
  }

  // Returns x; z_model is the model's displacement for it.
  T step(T z, const T (&dz_d)[3], const T (&dz_w)[3], T& z_model) noexcept {
    const T y = dead_zones(z, dzi_d_, dzi_w_);
    const T x_req = bank(table(y), ri_, qi_, wi_);
    const T x = x_req < lo_ ? lo_ : (x_req > hi_ ? hi_ : x_req);
    const T y_model = bank(x, r_, p_, w_);
    z_model = dead_zones(y_model, dz_d, dz_w);
    return x;  // (a clamp would resynchronise the inverse; the stream stays in range)
  }

 private:
  static T dead_zones(T y, const T (&d)[3], const T (&w)[3]) noexcept {
    T z = 0;
    for (std::size_t j = 0; j < 3; ++j) z += w[j] * (d[j] > 0 ? std::max(y - d[j], T(0)) : y);
    return z;
  }
  static T bank(T x, const V* r, V* s, const V* w) noexcept {
    V acc{};
    for (std::size_t b = 0; b < B; ++b) {
      const V lo = x - r[b], hi = x + r[b];
      const V up = s[b] < hi ? s[b] : hi;  // min(x + r, p)
      s[b] = lo > up ? lo : up;            // max(x - r, ...)
      acc += w[b] * s[b];
    }
    T sum = 0;
    for (std::size_t l = 0; l < W; ++l) sum += acc[l];
    return sum;
  }
  // Table I's rows as (start, end, sigma, dir, overshoot, next), the paper's path.
  T table(T y) noexcept {
    static constexpr int start[6] = {0, 2, 3, 5, 6, 8}, end[6] = {1, 3, 4, 6, 7, 3}, next[6] = {1, 2, 3, 4, 5, 2};
    static constexpr T sigma[6] = {-1, 1, -1, 1, -1, 1}, dir[6] = {-1, 1, 1, -1, -1, 1};
    for (int guard = 0; guard < 6; ++guard) {
      const T ahead = dir[row_] * (y - a_[end[row_]]);
      const bool over = sigma[row_] < 0;
      if (!(over ? (ahead >= 0 || dir[row_] * (y - y_prev_) < -tol_) : ahead > 0)) break;
      row_ = next[row_];
      y_prev_ = a_[start[row_]];
    }
    y_prev_ = y;
    return b_[start[row_]] + sigma[row_] * (y - a_[start[row_]]);
  }

  V ri_[B], wi_[B], qi_[B], r_[B], w_[B], p_[B];
  T dzi_d_[3], dzi_w_[3];
  std::array<T, 9> a_{}, b_{};
  T tol_ = 0, y_prev_ = 0, lo_ = 0, hi_ = 0;
  int row_ = 0;
};

}  // namespace pihyst::bench
