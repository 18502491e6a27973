// Identification timing: 12 plays + 3 dead zones fitted to 10^6 samples of the
// Section III-D plant, equation error and constrained. Target <= 1 s per fit on the
// project's 2-core machines. Reported, never asserted.
// identify --auto on 10^5 samples against one plain fit of the same record, in
// the same run: the counters plain_s, auto_s and their ratio (target: auto <= 60 s).
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <random>

#include <pihyst/identify/fit.hpp>
#ifdef PIHYST_BENCH_AUTO
#include <pihyst/identify_tool/identify_model.hpp>
#endif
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

#ifdef PIHYST_BENCH_AUTO
// 10^5 samples at 10 kHz (t, x, z): random ramps over 0..10 V with a 0.5 s hold after every
// fourth, through the Section III-D plant, a first-order creep (3 % of the static output,
// tau 0.1 s) and 0.02 um of Gaussian sensor noise.
const id::Record& creep_record() {
  static const id::Record rec = [] {
    id::Record r;
    std::mt19937 rng(2);
    std::uniform_real_distribution<double> u(0.0, 10.0);
    std::normal_distribution<double> noise(0.0, 0.02);
    const std::size_t n = 100000;
    double at = 0.0;
    r.x.push_back(0.0);
    for (int leg = 0; r.x.size() < n; ++leg) {
      const double e = u(rng);
      const auto k = static_cast<std::size_t>(std::fabs(e - at) / 2e-3) + 1;
      for (std::size_t i = 1; i <= k && r.x.size() < n; ++i)
        r.x.push_back(at + (e - at) * static_cast<double>(i) / static_cast<double>(k));
      at = r.x.back();
      if (leg % 4 == 3)
        for (int i = 0; i < 5000 && r.x.size() < n; ++i) r.x.push_back(at);
    }
    pihyst::PiModel<double> g;
    (void)g.configure(pihyst::paper::sec3d_model());
    const double a = 1.0 - std::exp(-1e-4 / 0.1);
    double c = 0;
    for (std::size_t i = 0; i < r.x.size(); ++i) {
      const double zs = g.step(r.x[i]);
      c += a * (zs - c);
      r.t.push_back(static_cast<double>(i) * 1e-4);
      r.z.push_back(zs + 0.03 * c + noise(rng));
    }
    return r;
  }();
  return rec;
}

void BM_Identify_AutoAgainstPlain(benchmark::State& state) {
  const std::vector<id::Record> recs{creep_record()};
  pihyst::identify_tool::IdentifySettings plain;
  plain.input_min = 0.0;
  plain.input_max = 10.0;
  pihyst::identify_tool::IdentifySettings automatic = plain;
  automatic.auto_structure = true;
  using clock = std::chrono::steady_clock;
  double plain_s = 0, auto_s = 0;
  std::size_t chosen_plays = 0, chosen_creep = 0, candidates = 0;
  for (auto _ : state) {
    const auto t0 = clock::now();
    const auto p = pihyst::identify_tool::identify_model(recs, plain, "bench");
    const auto t1 = clock::now();
    const auto m = pihyst::identify_tool::identify_model(recs, automatic, "bench");
    const auto t2 = clock::now();
    benchmark::DoNotOptimize(p);
    plain_s += std::chrono::duration<double>(t1 - t0).count();
    auto_s += std::chrono::duration<double>(t2 - t1).count();
    const auto& ch = m.search->candidates[m.search->chosen];
    chosen_plays = ch.plays;
    chosen_creep = ch.creep;
    candidates = m.search->candidates.size();
  }
  const auto iters = static_cast<double>(state.iterations());
  state.counters["samples"] = static_cast<double>(recs[0].x.size());
  state.counters["plain_s"] = plain_s / iters;
  state.counters["auto_s"] = auto_s / iters;
  state.counters["ratio"] = auto_s / plain_s;
  state.counters["candidates"] = static_cast<double>(candidates);
  state.counters["chosen_plays"] = static_cast<double>(chosen_plays);
  state.counters["chosen_creep"] = static_cast<double>(chosen_creep);
}
#endif

}  // namespace

#ifdef PIHYST_BENCH_AUTO
BENCHMARK(BM_Identify_AutoAgainstPlain)->Unit(benchmark::kSecond)->Iterations(1);
#endif
BENCHMARK_CAPTURE(BM_Identify_Fit, EquationError, id::FitMethod::equation_error)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3);
BENCHMARK_CAPTURE(BM_Identify_Fit, Constrained, id::FitMethod::constrained)->Unit(benchmark::kMillisecond)->Iterations(3);

BENCHMARK_MAIN();
