// 01: a model from your own arrays, its inverse, and the round trip.
// A PI model (play thresholds r in V, weights w) and a dead zone (the identity here); the
// classical compensator (eq 9: this model is well-conditioned, every S_k > 0) turns each
// desired displacement into an input, and the model run on that input gives the
// displacement back. (An ill-conditioned model, S_0 < 0, takes the singularity-free
// method: 03_own_loop.)
#include <cmath>
#include <cstdio>

#include <pihyst/pihyst.hpp>
#include <pihyst/text/error_text.hpp>

int main() {
  const double r[] = {0.0, 0.5, 1.0, 2.0, 3.0, 4.0}, w[] = {1.1, 0.25, 0.2, 0.15, 0.1, 0.05};
  const double d[] = {0.0}, ws[] = {1.0};
  pihyst::ModelParams<double> p;
  p.play_thresholds = {r, 6};
  p.play_weights = {w, 6};
  p.dz_thresholds = {d, 1};
  p.dz_weights = {ws, 1};
  p.input_min = 0.0;
  p.input_max = 10.0;

  pihyst::Compensator<double, 8, 2> comp;  // capacity: up to 8 plays and 2 dead zones, no heap
  pihyst::PiModel<double, 8, 2> actuator;  // the model stands in for the actuator
  if (pihyst::Error e = comp.configure(p, {pihyst::Method::classical})) {  // every S_k > 0: eq (9) as is
    std::printf("refused: %s\n", pihyst::text::to_string(e).c_str());
    return 1;
  }
  if (actuator.configure(p)) return 1;

  // A triangle between 2 and 12 um, 2000 samples a leg (unloading to x = 0 leaves this
  // model at about 1.1 um: below that, on the way down, it cannot go).
  double worst = 0;
  for (int i = 0; i < 8000; ++i) {
    const double u = (i % 4000) < 2000 ? (i % 4000) / 2000.0 : 2.0 - (i % 4000) / 2000.0;
    const double z_desired = 2.0 + 10.0 * u;
    const pihyst::StepResult<double> s = comp.step(z_desired);  // noexcept, no allocation
    worst = std::fmax(worst, std::fabs(actuator.step(s.x) - z_desired));
  }
  std::printf("01_model_and_inverse: max round-trip error %.2e um\n", worst);
  return worst < 1e-9 ? 0 : 1;
}
