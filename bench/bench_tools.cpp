// The tools' batch work on 10^6 samples, as `pihyst simulate` and `pihyst plan` do it
// without their file I/O (pihyst::tools::simulate_model, pihyst::tools::plan_trajectory): the C++ side of
// bench/python_speed.py, which times the Python module on the same work. Reported, never
// asserted.
#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include <pihyst/io/model_file.hpp>
#include <pihyst/tools/plan.hpp>
#include <pihyst/tools/simulate.hpp>

namespace {

constexpr std::size_t kSamples = 1000000;

const pihyst::io::ModelFile& model() {
  static const pihyst::io::ModelFile m = pihyst::io::load_model_file(PIHYST_SEC3D_MODEL);
  return m;
}

// bench/python_speed.py builds the same input: x_k = 5 + 4.5 sin(2 pi k / 20011) cos(2 pi k / 1000003).
const std::vector<double>& input() {
  static const std::vector<double> x = [] {
    std::vector<double> v(kSamples);
    const double two_pi = 6.283185307179586;
    for (std::size_t k = 0; k < kSamples; ++k) {
      const double kd = static_cast<double>(k);
      v[k] = 5.0 + 4.5 * std::sin(two_pi * kd / 20011.0) * std::cos(two_pi * kd / 1000003.0);
    }
    return v;
  }();
  return x;
}

const std::vector<double>& desired() {
  static const std::vector<double> z = pihyst::tools::simulate_model(model(), input().data(), kSamples, "x");
  return z;
}

void BM_Tools_SimulateModel(benchmark::State& state) {
  const auto& x = input();
  for (auto _ : state) {
    std::vector<double> z = pihyst::tools::simulate_model(model(), x.data(), x.size(), "x");
    benchmark::DoNotOptimize(z.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * kSamples));
}
BENCHMARK(BM_Tools_SimulateModel)->Unit(benchmark::kMillisecond);

void BM_Tools_PlanTrajectory(benchmark::State& state, pihyst::Method method) {
  const auto& z = desired();
  for (auto _ : state) {
    pihyst::tools::PlanResult r = pihyst::tools::plan_trajectory(model(), method, z, "z_desired");
    benchmark::DoNotOptimize(r.x.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * kSamples));
}
BENCHMARK_CAPTURE(BM_Tools_PlanTrajectory, singularity_free, pihyst::Method::singularity_free)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Tools_PlanTrajectory, preview, pihyst::Method::preview)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
