#pragma once
// Threshold layouts for identification: where the N play thresholds r (input axis,
// volts) and the M inverse dead-zone thresholds d' (displacement axis) go.
#include <cmath>
#include <cstddef>
#include <string>
#include <vector>

#include "pihyst/identify/fit_error.hpp"
#include "pihyst/text/number_text.hpp"

namespace pihyst::identify {

enum class Layout {
  uniform,    // r_k = k (x_max - x_min) / (2N): equal steps over the half range, r_n below it
  one_sided,  // the paper (Ang et al. [21]): r_k = k r_n / (N - 1) with r_n = x_max / 2
};

inline const char* layout_name(Layout l) { return l == Layout::uniform ? "uniform" : "one-sided"; }

// N play thresholds, r_0 = 0 < r_1 < ... Throws FitError (options) on bad sizes/ranges.
inline std::vector<double> play_thresholds(Layout layout, std::size_t n, double input_min, double input_max) {
  if (n == 0) throw FitError(FitError::Kind::options, "the number of plays must be at least 1", "plays", no_index, 0.0);
  if (!(std::isfinite(input_min) && std::isfinite(input_max) && input_max > input_min))
    throw FitError(FitError::Kind::options, "input range needs finite min < max", "input_max", no_index, input_max);
  std::vector<double> r(n, 0.0);
  if (layout == Layout::uniform) {
    const double step = (input_max - input_min) / (2.0 * static_cast<double>(n));
    for (std::size_t k = 0; k < n; ++k) r[k] = static_cast<double>(k) * step;
  } else {
    if (!(input_max > 0))
      throw FitError(FitError::Kind::options, "one-sided layout needs input max > 0 (r_n = max / 2)", "input_max", no_index,
                     input_max);
    const double rn = input_max / 2.0;
    for (std::size_t k = 1; k < n; ++k) r[k] = rn * static_cast<double>(k) / static_cast<double>(n - 1);
  }
  return r;
}

// M thresholds of the inverse dead zone on the displacement axis: d'_j = j z_max / M
// (d'_0 = 0; the identity dead zone for M = 1). Throws FitError (options).
inline std::vector<double> dead_zone_output_thresholds(std::size_t m, double z_max) {
  if (m == 0)
    throw FitError(FitError::Kind::options, "the number of dead zones must be at least 1", "dead_zones", no_index, 0.0);
  if (m > 1 && !(std::isfinite(z_max) && z_max > 0))
    throw FitError(FitError::Kind::options,
                   "dead-zone layout needs a positive displacement range (z max = " + text::number_text(z_max) + ")", "z_max",
                   no_index, z_max);
  std::vector<double> d(m, 0.0);
  for (std::size_t j = 1; j < m; ++j) d[j] = z_max * static_cast<double>(j) / static_cast<double>(m);
  return d;
}

}  // namespace pihyst::identify
