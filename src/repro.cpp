#include "pihyst/runtime/repro.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "pihyst/classical_inverse.hpp"
#include "pihyst/compensator.hpp"
#include "pihyst/conditioning.hpp"
#include "pihyst/error_text.hpp"
#include "pihyst/paper.hpp"

namespace pihyst::repro {
namespace {
void check(const Error& e) {
  if (e) throw std::logic_error("reference model refused: " + to_string(e));
}
}  // namespace

Eq9Result eq9(double step) {
  Eq9Result out;
  const auto& w = paper::sec2_weights;
  Conditioning<double, 6> cond;
  analyse_conditioning<double, 6>(w, default_zero_tolerance<double>(), cond);
  out.cumulative_sums.assign(cond.cumulative.begin(), cond.cumulative.end());
  out.w_inverse.resize(6);
  out.r_inverse.resize(6);
  inverse_weights<double>(w, paper::sec2_thresholds, Span<double>(out.w_inverse), Span<double>(out.r_inverse));

  PiModel<double, 6, 1> model;
  ClassicalInverse<double, 6, 1> inv;
  check(model.configure(paper::sec2_model()));
  check(inv.configure_unchecked(paper::sec2_model()));
  const paper::TrianglePath path{10.0, step, 4};
  for (std::size_t i = 0; i < path.size(); ++i) {
    const double y = model.step(path[i]);
    const double xr = inv.step(y);
    out.x.push_back(path[i]);
    out.y.push_back(y);
    out.x_recovered.push_back(xr);
    out.max_roundtrip_error = std::max(out.max_roundtrip_error, std::fabs(xr - path[i]));
  }
  return out;
}

Fig11Result fig11(double step) {
  Fig11Result out;
  const ModelParams<double> p = paper::sec3d_model();
  PiModel<double, 12, 3> reference, plant_with, plant_without;
  InverseCompensator<double, 12, 3> with;
  ClassicalInverse<double, 12, 3> without;  // eq (9) as is, unclamped, as in the paper
  check(reference.configure(p));
  check(plant_with.configure(p));
  check(plant_without.configure(p));
  check(with.configure(p));
  check(without.configure_unchecked(p));
  const paper::TrianglePath path{10.0, step, 6};
  double sq_with = 0, sq_without = 0;
  out.x_min_without_mapping = INFINITY;
  out.x_max_without_mapping = -INFINITY;
  for (std::size_t i = 0; i < path.size(); ++i) {
    const double z = reference.step(path[i]);
    const double xw = with.step(z).x;
    const double xo = without.step(z);
    const double zw = plant_with.step(xw), zo = plant_without.step(xo);
    out.t.push_back(static_cast<double>(i));
    out.x_path.push_back(path[i]);
    out.z_desired.push_back(z);
    out.x_with.push_back(xw);
    out.z_with.push_back(zw);
    out.x_without.push_back(xo);
    out.z_without.push_back(zo);
    sq_with += (zw - z) * (zw - z);
    sq_without += (zo - z) * (zo - z);
    out.max_with_mapping = std::max(out.max_with_mapping, std::fabs(zw - z));
    out.max_without_mapping = std::max(out.max_without_mapping, std::fabs(zo - z));
    out.x_min_without_mapping = std::min(out.x_min_without_mapping, xo);
    out.x_max_without_mapping = std::max(out.x_max_without_mapping, xo);
  }
  const double n = static_cast<double>(path.size());
  out.rms_with_mapping = std::sqrt(sq_with / n);
  out.rms_without_mapping = std::sqrt(sq_without / n);
  return out;
}

}  // namespace pihyst::repro
