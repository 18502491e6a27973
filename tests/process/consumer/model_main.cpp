// A downstream project reads a model file (as `pihyst identify` writes them) with the
// installed package's loader, and compensates that model on its major loop.
#include <cmath>
#include <cstdio>
#include <exception>

#include <pihyst/io/model_file.hpp>
#include <pihyst/pihyst.hpp>

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  try {
    const pihyst::io::ModelFile model = pihyst::io::load_model_file(argv[1]);
    pihyst::Compensator<double, 16, 4> comp;
    pihyst::PiModel<double, 16, 4> plant, reference;
    if (comp.configure(model.params(), model.compensator_options(pihyst::Method::singularity_free)) ||
        plant.configure(model.params()) || reference.configure(model.params()))
      return 1;
    const pihyst::paper::TrianglePath path{model.input_max, 1e-2, 4};
    double worst = 0;
    for (std::size_t i = 0; i < path.size(); ++i) {
      const double z = reference.step(path[i]);
      worst = std::fmax(worst, std::fabs(plant.step(comp.step(z).x) - z));
    }
    std::printf("%s: max error %.3g\n", argv[1], worst);
    return worst < 1e-9 ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
}
