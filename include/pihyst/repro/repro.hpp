#pragma once
// The paper's simulations, reproduced from the library (pihyst repro).
#include <cstdint>
#include <vector>

#include "pihyst/preview.hpp"

namespace pihyst::repro {

// Section II example, eq (9): inverse parameters of the ill-conditioned weights and the
// failure of G^-1 o G over 0->10->0->10->0 (Fig. 4-5).
struct Eq9Result {
  std::vector<double> cumulative_sums;  // S
  std::vector<double> w_inverse, r_inverse;
  double max_roundtrip_error = 0.0;
  std::vector<double> x, y, x_recovered;  // the path, G(x), G^-1(G(x))
};
Eq9Result eq9(double step = 1e-3);

// Section III-D feed-forward linearisation with and without the mapping (Fig. 11-12).
struct Fig11Result {
  double rms_with_mapping = 0, max_with_mapping = 0;
  double rms_without_mapping = 0, max_without_mapping = 0;
  double x_min_without_mapping = 0, x_max_without_mapping = 0;  // eq (9) leaves 0-10 V
  std::vector<double> t, x_path, z_desired, x_with, z_with, x_without, z_without;
};
Fig11Result fig11(double step = 1e-3);

// Beyond the paper: non-periodic ramps between random extrema on the Section III-D
// plant, compensated by eq (9) as is (classical), Table I with the loop taken from the
// trajectory's own range (singularity-free), and the preview inverse.
struct MethodError {
  double rms = 0, max = 0;
};
struct NonperiodicResult {
  MethodError classical, singularity_free, preview;
  double loop_bottom = 0, loop_top = 0;  // Table I loop [x6, x3] fitted to the range
  PreviewStatus preview_status;  // of the preview inverse
  std::vector<double> sample, z_desired, z_classical, z_singularity_free, z_preview, x_preview;
};
NonperiodicResult nonperiodic(std::uint64_t seed);

}  // namespace pihyst::repro
