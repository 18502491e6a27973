#pragma once
// Deterministic models and set-point streams for the benchmarks.
#include <cstddef>
#include <vector>

#include <pihyst/model.hpp>
#include <pihyst/owned_model.hpp>
#include <pihyst/paper.hpp>

namespace pihyst::bench {

// N plays over 0-10 V with the Section III-D shape: S_0 < 0 (ill-conditioned, so the
// singularity-free and preview mappings do real work), all later S_k > 0.
template <class T>
struct BenchModel : OwnedModel<T> {
  explicit BenchModel(std::size_t n) {
    for (std::size_t k = 0; k < n; ++k) {
      this->play_thresholds.push_back(
          static_cast<T>(k == 0 ? 0.0 : 0.05 + 4.95 * static_cast<double>(k - 1) / static_cast<double>(n - 2)));
      this->play_weights.push_back(static_cast<T>(k == 0 ? -1.6 : (k == 1 ? 2.2 : 3.0 / static_cast<double>(n))));
    }
    for (std::size_t j = 0; j < 3; ++j) {
      this->dz_thresholds.push_back(static_cast<T>(paper::sec3d_dz_thresholds[j]));
      this->dz_weights.push_back(static_cast<T>(paper::sec3d_dz_weights[j]));
    }
  }
};

// A realistic set-point stream: the model's own output on ramps between varying
// turning points in 0.5-9.5 V (so every branch type occurs), with the next turning
// point of each sample for the preview method.
template <class T>
struct SetPoints {
  std::vector<T> z, target;
  std::vector<unsigned char> known;
};

template <class T, class Model>
SetPoints<T> make_set_points(Model& model, std::size_t samples) {
  SetPoints<T> s;
  const double turns[] = {9.5, 2.0, 7.0, 4.0, 8.5, 0.5, 6.0, 3.0};
  std::vector<std::size_t> turn_index;
  double x = 0;
  std::size_t t = 0;
  while (s.z.size() < samples) {
    const double to = turns[t++ % 8];
    const std::size_t n = 150 + 37 * (t % 5);
    for (std::size_t k = 1; k <= n && s.z.size() < samples; ++k)
      s.z.push_back(model.step(static_cast<T>(x + (to - x) * static_cast<double>(k) / static_cast<double>(n))));
    turn_index.push_back(s.z.size() - 1);
    x = to;
  }
  s.target.resize(s.z.size());
  s.known.assign(s.z.size(), 1);
  std::size_t j = 0;
  for (std::size_t i = 0; i < s.z.size(); ++i) {
    while (turn_index[j] < i) ++j;
    s.target[i] = s.z[turn_index[j]];
  }
  return s;
}

}  // namespace pihyst::bench
