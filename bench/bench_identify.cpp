// Identification timing (issue 8): 12 plays + 3 dead zones fitted to 10^6 samples of the
// Section III-D plant, equation error and constrained. Target <= 1 s per fit on the
// project's 2-core machines. Reported, never asserted.
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>

#include <pihyst/identify/fit.hpp>
#include <pihyst/paper.hpp>

namespace {

namespace id = pihyst::identify;

const id::Record& million_samples() {
  static const id::Record rec = [] {
    id::Record r;
    std::mt19937 rng(1);
    std::uniform_real_distribution<double> u(0.0, 10.0);
    r.x.push_back(0.0);
    double at = 0.0;
    while (r.x.size() < 1000000) {
      const double e = u(rng);
      const auto n = static_cast<std::size_t>(std::fabs(e - at) / 1e-3) + 1;
      for (std::size_t i = 1; i <= n && r.x.size() < 1000000; ++i)
        r.x.push_back(at + (e - at) * static_cast<double>(i) / static_cast<double>(n));
      at = r.x.back();
    }
    pihyst::PiModel<double> g;
    (void)g.configure(pihyst::paper::sec3d_model());
    for (double x : r.x) r.z.push_back(g.step(x));
    return r;
  }();
  return rec;
}

void BM_Identify_Fit(benchmark::State& state, id::FitMethod method) {
  const std::vector<id::Record> recs{million_samples()};
  id::FitOptions o;
  o.play_thresholds = id::play_thresholds(id::Layout::one_sided, 12, 0.0, 10.0);
  o.dz_output_thresholds = id::dead_zone_output_thresholds(3, 15.0);
  double rms = 0;
  for (auto _ : state) {
    try {
      id::FittedModel m = id::fit(method, recs, o);
      benchmark::DoNotOptimize(m);
      rms = m.report.rms_error;
    } catch (const id::FitError& e) {
      state.SkipWithError(e.what());
      break;
    }
  }
  state.counters["samples"] = static_cast<double>(recs[0].x.size());
  state.counters["rms_um"] = rms;
}

}  // namespace

BENCHMARK_CAPTURE(BM_Identify_Fit, EquationError, id::FitMethod::equation_error)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3);
BENCHMARK_CAPTURE(BM_Identify_Fit, Constrained, id::FitMethod::constrained)->Unit(benchmark::kMillisecond)->Iterations(3);

BENCHMARK_MAIN();
