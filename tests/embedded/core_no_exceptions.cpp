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
  return worst < 1e-3f ? 0 : 4;
}
