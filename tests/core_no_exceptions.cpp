// Built with -fno-exceptions -fno-rtti -Werror: proves the core headers fit firmware.
// Runs the fixed-size float compensator on the paper's plant and checks it works.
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
  pihyst::InverseCompensator<float, 12, 3> comp;
  pihyst::PiModel<float, 12, 3> plant, reference;
  if (comp.configure(p) || plant.configure(p) || reference.configure(p)) return 1;
  float worst = 0;
  for (int i = 0; i <= 2000; ++i) {
    const float x = i <= 1000 ? 0.01f * static_cast<float>(i) : 0.01f * static_cast<float>(2000 - i);
    const float z = reference.step(x);
    worst = std::fmax(worst, std::fabs(plant.step(comp.step(z).x) - z));
  }
  return worst < 1e-3f ? 0 : 2;
}
