// Built with -fno-exceptions -fno-rtti -Werror: proves the core headers fit firmware.
// Runs the fixed-size float compensators (rate-independent and rate-dependent) on the
// paper's plant and checks they work.
#include <cmath>
#include <pihyst/pihyst.hpp>

int main() {
  static const float r[12] = {0, 0.05f, 0.1f, 0.2f, 0.4f, 0.8f, 1.2f, 1.6f, 2.4f, 3.2f, 4, 5};
  static const float w[12] = {-1.6030f, 2.1478f, 4.3923f, -3.2764f, 0.7664f, 0.1845f,
                              0.2283f,  0.3222f, 0.3515f, 0.2176f,  0.1358f, -0.3989f};
  static const float d[3] = {0, 8, 12};
  static const float ws[3] = {0.48538f, -0.02548f, -0.01384f};
  pihyst::ModelParams<float> p;
  p.play_thresholds = r;
  p.play_weights = w;
  p.dz_thresholds = d;
  p.dz_weights = ws;
  pihyst::Compensator<float, 12, 3> comp;
  pihyst::PiModel<float, 12, 3> plant, reference;
  if (comp.configure(p) || plant.configure(p) || reference.configure(p)) return 1;
  float worst = 0;
  for (int i = 0; i <= 2000; ++i) {
    const float x = i <= 1000 ? 0.01f * static_cast<float>(i) : 0.01f * static_cast<float>(2000 - i);
    const float z = reference.step(x);
    worst = std::fmax(worst, std::fabs(plant.step(comp.step(z).x) - z));
  }
  if (!(worst < 1e-3f)) return 2;
  // The rate-dependent compensator too (float, fixed size), at a constant 4 V/s.
  static const float slopes[12] = {-0.05f, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
  pihyst::RateModelParams<float> rp;
  rp.model = p;
  rp.rate_slopes = slopes;
  rp.rate.source = pihyst::RateSource::external;
  rp.rate.initial_rate = 4.0f;
  pihyst::RateCompensator<float, 12, 3> rcomp;
  pihyst::RateDependentPiModel<float, 12, 3> rplant, rref;
  if (rcomp.configure(rp) || rplant.configure(rp) || rref.configure(rp)) return 3;
  worst = 0;
  for (int i = 0; i <= 2000; ++i) {
    const float x = i <= 1000 ? 0.01f * static_cast<float>(i) : 0.01f * static_cast<float>(2000 - i);
    const float z = rref.step(x, 4.0f);
    pihyst::StepInput<float> in;
    in.z = z;
    in.rate = 4.0f;
    worst = std::fmax(worst, std::fabs(rplant.step(rcomp.step(in).x, 4.0f) - z));
  }
  if (!(worst < 1e-3f)) return 4;
  // Two coupled axes (math.md §9), 3 % and 2 % off the diagonal: set-points z = K Γ(x) of
  // two triangles in opposite phase, decoupled, then K Γ(x') again.
  static const float k[4] = {1.0f, 0.03f, -0.02f, 1.0f};
  pihyst::AxisConfig<float> axes[2];
  axes[0].model.model = p;
  axes[1].model.model = p;
  const pihyst::ModelParams<float> models[2] = {p, p};
  pihyst::CoupledCompensator<pihyst::Compensator<float, 12, 3>, 2> xy;
  pihyst::CoupledModel<pihyst::PiModel<float, 12, 3>, 2> stage, xy_reference;
  if (xy.configure(axes, k) || stage.configure(pihyst::Span<const pihyst::ModelParams<float>>(models), k) ||
      xy_reference.configure(pihyst::Span<const pihyst::ModelParams<float>>(models), k))
    return 5;
  worst = 0;
  for (int i = 0; i <= 4000; ++i) {
    const int j = i % 2000;
    const float up = j <= 1000 ? 0.01f * static_cast<float>(j) : 0.01f * static_cast<float>(2000 - j);
    const float x[2] = {up, i < 1000 ? 0.0f : 10.0f - up};  // axis 1 starts after axis 0 reached 10 V
    float z[2], zr[2];
    (void)xy_reference.step(x, z);
    pihyst::StepResult<float> out[2];
    (void)xy.step(z, out);
    const float xd[2] = {out[0].x, out[1].x};
    (void)stage.step(xd, zr);
    worst = std::fmax(worst, std::fmax(std::fabs(zr[0] - z[0]), std::fabs(zr[1] - z[1])));
  }
  return worst < 2e-3f ? 0 : 6;
}
