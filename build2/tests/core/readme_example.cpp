#include <cmath>
#include <cstdio>

#include <pihyst/error_text.hpp>
#include <pihyst/pihyst.hpp>

int main() {
  const pihyst::ModelParams<double> plant = pihyst::paper::sec3d_model();  // S_0 < 0
  pihyst::Compensator<double, 16, 4> comp;  // capacity: up to 16 plays, 4 dead zones
  if (pihyst::Error e = comp.configure(plant, {pihyst::Method::singularity_free})) {
    std::puts(pihyst::to_string(e).c_str());  // names the field, the index and the value
    return 1;
  }
  pihyst::PiModel<double, 16, 4> actuator, reference;
  if (actuator.configure(plant) || reference.configure(plant)) return 1;
  const pihyst::paper::TrianglePath path{10.0, 1e-3, 3};  // 0 -> 10 -> 0 -> 10 V
  double worst = 0;
  for (std::size_t i = 0; i < path.size(); ++i) {
    const double z = reference.step(path[i]);           // a desired displacement (um)
    const pihyst::StepResult<double> r = comp.step(z);  // noexcept, no allocation, O(n + m)
    worst = std::fmax(worst, std::fabs(actuator.step(r.x) - z));  // r.x within [input.min, input.max]
  }
  std::printf("max tracking error %.1e um\n", worst);
  return worst <= 1e-9 ? 0 : 1;
}
