#include "pihyst/repro/repro.hpp"

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <stdexcept>

#include "pihyst/classical_inverse.hpp"
#include "pihyst/compensator.hpp"
#include "pihyst/conditioning.hpp"
#include "pihyst/text/error_text.hpp"
#include "pihyst/paper.hpp"
#include "pihyst/offline/trajectory_tools.hpp"

namespace pihyst::repro {
namespace {
void check(const Error& e) {
  if (e) throw std::logic_error("reference model refused: " + text::to_string(e));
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
  Compensator<double, 12, 3> with;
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

namespace {

// Largest x in [lo, hi] with f(x) <= target, f increasing (bisection to 1e-12 V).
template <class F>
double solve_increasing(F f, double target, double lo, double hi) {
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    (f(mid) <= target ? lo : hi) = mid;
  }
  return lo;
}

MethodError drive(Compensator<double, 12, 3>& comp, const std::vector<double>& z,
                  const offline::ExtremumTargets* targets, std::vector<double>& z_out, std::vector<double>* x_out) {
  PiModel<double, 12, 3> plant;
  check(plant.configure(paper::sec3d_model()));
  MethodError e;
  double sq = 0;
  for (std::size_t i = 0; i < z.size(); ++i) {
    StepInput<double> in;
    in.z = z[i];
    if (targets) {
      in.target = targets->value[i];
      in.target_known = targets->known[i] != 0;
    }
    const auto r = comp.step(in);
    const double zo = plant.step(r.x);
    z_out.push_back(zo);
    if (x_out) x_out->push_back(r.x);
    sq += (zo - z[i]) * (zo - z[i]);
    e.max = std::max(e.max, std::fabs(zo - z[i]));
  }
  e.rms = std::sqrt(sq / static_cast<double>(z.size()));
  return e;
}

}  // namespace

NonperiodicResult nonperiodic(std::uint64_t seed) {
  NonperiodicResult out;
  const ModelParams<double> p = paper::sec3d_model();
  // 12 turning points between 1.5 and 14 um, 400 samples a ramp, ending mid-range.
  std::vector<double> z = offline::random_ramps(seed, 12, 1.5, 14.0, 0.0, 400, 1.0);
  const double last = z.back();
  for (int k = 1; k <= 400; ++k) z.push_back(last + (7.5 - last) * k / 400.0);
  for (std::size_t i = 0; i < z.size(); ++i) out.sample.push_back(static_cast<double>(i));
  out.z_desired = z;

  Compensator<double, 12, 3> classical, table, preview;
  CompensatorOptions<double> opt;
  opt.method = Method::classical;
  opt.allow_ill_conditioned = true;
  check(classical.configure(p, opt));
  out.classical = drive(classical, z, nullptr, out.z_classical, nullptr);

  // Table I loop from the trajectory's range: x3 where the top overshoot a4 = a3 + U
  // reaches max z, x6 where the bottom undershoot a7 = a6 - U reaches min z.
  const auto [zmin, zmax] = std::minmax_element(z.begin(), z.end());
  const double u = std::fabs(paper::sec3d_weights[0]) * 2 * paper::sec3d_thresholds[1];
  auto z_at = [&](std::initializer_list<double> xs) {
    PiModel<double, 12, 3> m;
    check(m.configure(p));
    double y = 0;
    for (double x : xs) {
      m.step(x);
      y = m.pi_output();
    }
    return y;
  };
  DeadZoneSet<double, 3> dz;
  check(dz.configure(p.dz_thresholds, p.dz_weights));
  const double top = solve_increasing([&](double x3) { return dz.apply(z_at({x3}) + u); }, *zmax, 0.2, 10.0);
  const double bottom = solve_increasing([&](double x6) { return dz.apply(z_at({top, x6}) - u); }, *zmin, 0.0, top - 0.2);
  out.loop_bottom = bottom;
  out.loop_top = top;
  opt = {};
  opt.loop = {bottom, top};
  check(table.configure(p, opt));
  out.singularity_free = drive(table, z, nullptr, out.z_singularity_free, nullptr);

  opt = {};
  opt.method = Method::preview;
  check(preview.configure(p, opt));
  const offline::ExtremumTargets targets = offline::next_extremum_targets(z);
  out.preview = drive(preview, z, &targets, out.z_preview, &out.x_preview);
  out.preview_status = preview.preview_status();
  return out;
}

}  // namespace pihyst::repro
