// The compensator against the floor kernel (floor_kernel.hpp) in one run: the ratio
// the docs table reports. Each iteration is one batch of kBatch samples of bench_core's
// ramp stream; time per sample = time per iteration / kBatch (also items_per_second).
// Run with --benchmark_repetitions and --benchmark_enable_random_interleaving so the
// kernel and the library alternate on the shared machine; compare medians.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <pihyst/compensator.hpp>

#include "bench_models.hpp"
#include "floor_kernel.hpp"

namespace {

using namespace pihyst;
constexpr std::size_t kBatch = 256;
constexpr std::size_t kStream = 1 << 14;

// One batch of the library or the kernel: what the benchmarks time and what
// `bench_floor --count=...` runs under callgrind (bench/instructions.sh).
template <class Comp, class T>
[[gnu::noinline]] void library_batch(Comp& comp, const std::vector<T>& z, std::size_t& i) {
  for (std::size_t k = 0; k < kBatch; ++k, i = (i + 1) % kStream) benchmark::DoNotOptimize(comp.step(z[i]));
}
template <class Kernel, class T>
[[gnu::noinline]] void floor_batch(Kernel& kern, const std::vector<T>& z, std::size_t& i, const T (&dz_d)[3],
                                   const T (&dz_w)[3]) {
  for (std::size_t k = 0; k < kBatch; ++k, i = (i + 1) % kStream) {
    T zm;
    benchmark::DoNotOptimize(kern.step(z[i], dz_d, dz_w, zm));
    benchmark::DoNotOptimize(zm);
  }
}

template <class T>
struct Fixture {
  explicit Fixture(std::size_t n) : m(n) {
    PiModel<T> model;
    (void)model.configure(m.params());
    sp = bench::make_set_points<T>(model, kStream);
  }
  bench::BenchModel<T> m;
  bench::SetPoints<T> sp;
};

// The library: Compensator<T, N, M> (N = 0: dynamic size with n plays), singularity-free.
template <class T, std::size_t N>
void BM_Library_Step(benchmark::State& st) {
  const std::size_t n = N == dynamic_size ? static_cast<std::size_t>(st.range(0)) : N;
  const Fixture<T> f(n);
  Compensator<T, N, N == dynamic_size ? dynamic_size : 3> comp;
  if (comp.configure(f.m.params())) st.SkipWithError("configure");
  std::size_t i = 0;
  for (auto _ : st) library_batch(comp, f.sp.z, i);
  st.SetItemsProcessed(static_cast<std::int64_t>(st.iterations() * kBatch));
}

// The floor kernel on the same model and stream; first checks it gives the library's x.
template <class T, std::size_t N>
void BM_Floor_Step(benchmark::State& st) {
  const Fixture<T> f(N);
  Compensator<T, N, 3> comp;
  if (comp.configure(f.m.params())) st.SkipWithError("configure");
  std::vector<T> fr(f.m.play_thresholds.begin(), f.m.play_thresholds.end());
  T dz_d[3], dz_w[3];
  for (std::size_t j = 0; j < 3; ++j) {
    dz_d[j] = f.m.dz_thresholds[j];
    dz_w[j] = f.m.dz_weights[j];
  }
  {
    bench::FloorKernel<T, N> check(comp, Span<const T>(fr));
    Compensator<T, N, 3> ref;
    (void)ref.configure(f.m.params());
    double worst = 0;
    for (std::size_t i = 0; i < kStream; ++i) {
      T zm;
      const T x = check.step(f.sp.z[i], dz_d, dz_w, zm);
      worst = std::fmax(worst, std::fabs(static_cast<double>(x - ref.step(f.sp.z[i]).x)));
    }
    // x spans 0-10 V: 1e-12 V for double; float's own round-off (eps 1.2e-7) for float.
    if (worst > (sizeof(T) == 8 ? 1e-12 : 1e-4)) st.SkipWithError("the kernel does not give the library's x");
    st.counters["max_dx"] = worst;
  }
  bench::FloorKernel<T, N> kern(comp, Span<const T>(fr));
  std::size_t i = 0;
  for (auto _ : st) floor_batch(kern, f.sp.z, i, dz_d, dz_w);
  st.SetItemsProcessed(static_cast<std::int64_t>(st.iterations() * kBatch));
}

// The rate-dependent path (affine law, w_0 falling with the rate), singularity-free.
template <class T, std::size_t N>
void BM_LibraryRate_Step(benchmark::State& st) {
  const Fixture<T> f(N);
  std::vector<T> slopes(N, T(0));
  slopes[0] = T(-2e-3);
  RateModelParams<T> rp;
  rp.model = f.m.params();
  rp.rate_slopes = slopes;
  rp.rate.time_constant = T(2e-3);
  RateCompensator<T, N, 3> comp;
  if (comp.configure(rp)) st.SkipWithError("configure");
  std::size_t i = 0;
  for (auto _ : st) library_batch(comp, f.sp.z, i);
  st.SetItemsProcessed(static_cast<std::int64_t>(st.iterations() * kBatch));
}

BENCHMARK_TEMPLATE(BM_Floor_Step, double, 12);
BENCHMARK_TEMPLATE(BM_Library_Step, double, 12);
BENCHMARK_TEMPLATE(BM_Library_Step, double, dynamic_size)->Arg(12);
BENCHMARK_TEMPLATE(BM_Floor_Step, float, 12);
BENCHMARK_TEMPLATE(BM_Library_Step, float, 12);
BENCHMARK_TEMPLATE(BM_Library_Step, float, dynamic_size)->Arg(12);
BENCHMARK_TEMPLATE(BM_Floor_Step, double, 128);
BENCHMARK_TEMPLATE(BM_Library_Step, double, 128);
BENCHMARK_TEMPLATE(BM_Library_Step, double, dynamic_size)->Arg(128);
BENCHMARK_TEMPLATE(BM_Floor_Step, float, 128);
BENCHMARK_TEMPLATE(BM_Library_Step, float, 128);
BENCHMARK_TEMPLATE(BM_LibraryRate_Step, double, 12);
BENCHMARK_TEMPLATE(BM_LibraryRate_Step, float, 12);
BENCHMARK_TEMPLATE(BM_LibraryRate_Step, double, 128);

// `--count=floor:N[:float] SAMPLES`: only the kernel's batches (instructions.sh).
template <class T, std::size_t N>
int count_floor(long samples) {
  const Fixture<T> f(N);
  Compensator<T, N, 3> comp;
  if (comp.configure(f.m.params())) return 2;
  std::vector<T> fr(f.m.play_thresholds.begin(), f.m.play_thresholds.end());
  T dz_d[3], dz_w[3];
  for (std::size_t j = 0; j < 3; ++j) {
    dz_d[j] = f.m.dz_thresholds[j];
    dz_w[j] = f.m.dz_weights[j];
  }
  bench::FloorKernel<T, N> kern(comp, Span<const T>(fr));
  std::size_t i = 0;
  for (long b = 0; b < samples / static_cast<long>(kBatch); ++b) floor_batch(kern, f.sp.z, i, dz_d, dz_w);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 2 && std::strncmp(argv[1], "--count=floor:", 14) == 0) {
    const std::string spec = argv[1] + 14;
    const long samples = argc > 2 ? std::atol(argv[2]) : 10240;
    const bool is_float = spec.find(":float") != std::string::npos;
    const int n = std::atoi(spec.c_str());
    if (n == 12) return is_float ? count_floor<float, 12>(samples) : count_floor<double, 12>(samples);
    if (n == 128) return is_float ? count_floor<float, 128>(samples) : count_floor<double, 128>(samples);
    return 2;
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
