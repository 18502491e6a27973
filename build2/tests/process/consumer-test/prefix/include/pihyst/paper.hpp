#pragma once
// Reference parameter sets of Tan et al. (with the OCR errata of math.md) and the
// triangle input path their simulations use.
#include <array>
#include <cstddef>

#include "pihyst/model.hpp"

namespace pihyst::paper {

// Section II example (Fig. 4-5): two negative slopes, S = [-0.2, -0.1, 0.1, ...].
inline constexpr std::array<double, 6> sec2_thresholds{0, 1, 2, 3, 4, 5};
inline constexpr std::array<double, 6> sec2_weights{-0.2, 0.1, 0.2, 0.2, 0.2, 0.2};
inline constexpr std::array<double, 1> identity_dz_thresholds{0};
inline constexpr std::array<double, 1> identity_dz_weights{1};

// Section III-D ill-conditioned plant (12 plays, 3 dead zones).
inline constexpr std::array<double, 12> sec3d_thresholds{0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.2, 1.6, 2.4, 3.2, 4, 5};
inline constexpr std::array<double, 12> sec3d_weights{-1.6030, 2.1478, 4.3923, -3.2764, 0.7664, 0.1845,
                                                      0.2283,  0.3222, 0.3515, 0.2176,  0.1358, -0.3989};
inline constexpr std::array<double, 3> sec3d_dz_thresholds{0, 8, 12};
inline constexpr std::array<double, 3> sec3d_dz_weights{0.48538, -0.02548, -0.01384};

// Section II model: the PI part alone (identity dead zone), input 0-10 V.
inline ModelParams<double> sec2_model() noexcept {
  ModelParams<double> p;
  p.play_thresholds = {sec2_thresholds.data(), sec2_thresholds.size()};
  p.play_weights = {sec2_weights.data(), sec2_weights.size()};
  p.dz_thresholds = {identity_dz_thresholds.data(), 1};
  p.dz_weights = {identity_dz_weights.data(), 1};
  return p;
}

inline ModelParams<double> sec3d_model() noexcept {
  ModelParams<double> p;
  p.play_thresholds = {sec3d_thresholds.data(), sec3d_thresholds.size()};
  p.play_weights = {sec3d_weights.data(), sec3d_weights.size()};
  p.dz_thresholds = {sec3d_dz_thresholds.data(), sec3d_dz_thresholds.size()};
  p.dz_weights = {sec3d_dz_weights.data(), sec3d_dz_weights.size()};
  return p;
}

// 0 -> top -> 0 -> top ... with `legs` monotone legs in steps of `step`:
// sample 0 is 0, then each leg has per_leg samples k*step (rising) or top - k*step.
struct TrianglePath {
  double top = 10.0;
  double step = 1e-3;
  std::size_t legs = 2;

  std::size_t per_leg() const noexcept { return static_cast<std::size_t>(top / step + 0.5); }
  std::size_t size() const noexcept { return legs * per_leg() + 1; }
  double operator[](std::size_t i) const noexcept {
    if (i == 0) return 0.0;
    const std::size_t n = per_leg();
    const std::size_t leg = (i - 1) / n;
    const double k = static_cast<double>((i - 1) % n + 1);
    return leg % 2 == 0 ? k * step : top - k * step;
  }
};

}  // namespace pihyst::paper
