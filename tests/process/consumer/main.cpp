// A downstream project: compensate the paper's Section III-D plant on its major loop.
#include <cmath>
#include <cstdio>
#include <pihyst/pihyst.hpp>

int main() {
  pihyst::Compensator<double, 12, 3> comp;
  pihyst::PiModel<double, 12, 3> plant;
  if (comp.configure(pihyst::paper::sec3d_model()) || plant.configure(pihyst::paper::sec3d_model())) return 1;
  pihyst::PiModel<double, 12, 3> reference = plant;
  const pihyst::paper::TrianglePath path{10.0, 1e-2, 4};
  double worst = 0;
  for (std::size_t i = 0; i < path.size(); ++i) {
    const double z = reference.step(path[i]);
    worst = std::fmax(worst, std::fabs(plant.step(comp.step(z).x) - z));
  }
  std::printf("max error %.3g\n", worst);
  return worst < 1e-9 ? 0 : 1;
}
