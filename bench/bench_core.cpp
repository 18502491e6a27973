// Per-sample cost of the core operators and the compensator in each method.
// Each benchmark iteration processes one batch of kBatch samples of a realistic
// set-point stream; besides Google Benchmark's time per iteration, the counters
// p50_ns / p99_ns / max_ns give the distribution of the per-sample cost over batches.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

#include <pihyst/compensator.hpp>
#include <pihyst/compensator_bank.hpp>
#include <pihyst/coupled_compensator.hpp>

#include "bench_models.hpp"

namespace {

using namespace pihyst;
constexpr std::size_t kBatch = 256;
constexpr std::size_t kStream = 1 << 14;
long count_samples = 0;

// Times each batch; reports per-sample percentiles over the batches.
class BatchTimer {
 public:
  explicit BatchTimer(benchmark::State& st) : st_(st) { ns_.reserve(1 << 16); }
  template <class F>
  void run(F&& batch) {
    for (auto _ : st_) {
      const auto t0 = std::chrono::steady_clock::now();
      batch();
      const auto t1 = std::chrono::steady_clock::now();
      if (ns_.size() < ns_.capacity())
        ns_.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / kBatch);
    }
    st_.SetItemsProcessed(static_cast<std::int64_t>(st_.iterations() * kBatch));
    if (ns_.empty()) return;
    std::sort(ns_.begin(), ns_.end());
    auto pct = [&](double p) { return ns_[std::min(ns_.size() - 1, static_cast<std::size_t>(p * static_cast<double>(ns_.size())))]; };
    st_.counters["p50_ns"] = pct(0.50);
    st_.counters["p99_ns"] = pct(0.99);
    st_.counters["max_ns"] = ns_.back();
  }

 private:
  benchmark::State& st_;
  std::vector<double> ns_;
};

template <class T, std::size_t N>
void BM_PlayBank_Update(benchmark::State& st) {
  const bench::BenchModel<T> m(N);
  PlayBank<T, N> bank;
  if (bank.configure(m.play_thresholds)) st.SkipWithError("configure");
  std::vector<T> x(kStream);
  for (std::size_t i = 0; i < kStream; ++i) x[i] = static_cast<T>(5.0 + 4.5 * std::sin(0.01 * static_cast<double>(i)));
  std::size_t i = 0;
  BatchTimer(st).run([&] {
    for (std::size_t k = 0; k < kBatch; ++k, i = (i + 1) % kStream) {
      bank.update(x[i]);
      benchmark::DoNotOptimize(bank.state().data());
    }
  });
}

template <class T, std::size_t N>
void BM_PiModel_Step(benchmark::State& st) {
  const bench::BenchModel<T> m(N);
  PiModel<T, N, 3> model;
  if (model.configure(m.params())) st.SkipWithError("configure");
  std::vector<T> x(kStream);
  for (std::size_t i = 0; i < kStream; ++i) x[i] = static_cast<T>(5.0 + 4.5 * std::sin(0.01 * static_cast<double>(i)));
  std::size_t i = 0;
  BatchTimer(st).run([&] {
    for (std::size_t k = 0; k < kBatch; ++k, i = (i + 1) % kStream) benchmark::DoNotOptimize(model.step(x[i]));
  });
}

template <class T>
void BM_DeadZoneSet_Apply(benchmark::State& st) {
  const bench::BenchModel<T> m(4);
  DeadZoneSet<T, 3> dz;
  if (dz.configure(m.dz_thresholds, m.dz_weights)) st.SkipWithError("configure");
  std::size_t i = 0;
  BatchTimer(st).run([&] {
    for (std::size_t k = 0; k < kBatch; ++k, ++i) benchmark::DoNotOptimize(dz.apply(static_cast<T>(i % 4000) * T(0.01)));
  });
}

// Eq (9) inverse operator alone (classical, on a well-conditioned model).
template <class T, std::size_t N>
void BM_ClassicalInverse_Step(benchmark::State& st) {
  bench::BenchModel<T> m(N);
  m.play_weights[0] = T(0.5);  // well-conditioned
  ClassicalInverse<T, N, 3> inv;
  PiModel<T, N, 3> model;
  if (inv.configure(m.params()) || model.configure(m.params())) st.SkipWithError("configure");
  const auto sp = bench::make_set_points<T>(model, kStream);
  std::size_t i = 0;
  BatchTimer(st).run([&] {
    for (std::size_t k = 0; k < kBatch; ++k, i = (i + 1) % kStream) benchmark::DoNotOptimize(inv.step(sp.z[i]));
  });
}

// The compensator, per method; N = dynamic_size runs the std::vector variant with n plays.
// batch() is what BM_Compensator_Step times and what `bench_core --count=...` runs under
// callgrind (bench/instructions.sh): one function, so the counts are of the timed code.
template <class T, std::size_t N, Method kMethod>
struct CompensatorCase {
  explicit CompensatorCase(std::size_t n) : m(n) {
    if (kMethod == Method::classical) m.play_weights[0] = T(0.5);  // classical needs S_k > 0
    CompensatorOptions<T> opt;
    opt.method = kMethod;
    PiModel<T, N, N == dynamic_size ? dynamic_size : 3> model;
    ok = !comp.configure(m.params(), opt) && !model.configure(m.params());
    sp = bench::make_set_points<T>(model, kStream);
  }
  [[gnu::noinline]] void batch() {
    for (std::size_t k = 0; k < kBatch; ++k, i = (i + 1) % kStream) {
      const auto r = kMethod == Method::preview ? comp.step({sp.z[i], sp.target[i], true}) : comp.step(sp.z[i]);
      benchmark::DoNotOptimize(r);
    }
  }
  bench::BenchModel<T> m;
  Compensator<T, N, N == dynamic_size ? dynamic_size : 3> comp;
  bench::SetPoints<T> sp;
  std::size_t i = 0;
  bool ok = false;
};

template <class T, std::size_t N, Method kMethod>
void BM_Compensator_Step(benchmark::State& st) {
  CompensatorCase<T, N, kMethod> c(N == dynamic_size ? static_cast<std::size_t>(st.range(0)) : N);
  if (!c.ok) st.SkipWithError("configure");
  BatchTimer(st).run([&] { c.batch(); });
  st.SetLabel(method_name(kMethod));
}

// Rate-dependent singularity-free compensator: every sample the weights from the rate
// (affine law), then conditioning, eq (13), eq (9) and the Table I points.
template <class T, std::size_t N>
struct RateCase {
  RateCase() : m(N) {
    std::vector<T> slopes(N, T(0));
    slopes[0] = T(-2e-3);  // w_0 falls with the rate, as in the paper's experiments
    RateModelParams<T> rp;
    rp.model = m.params();
    rp.rate_slopes = slopes;
    rp.rate.time_constant = T(2e-3);
    PiModel<T, N, 3> model;
    ok = !comp.configure(rp) && !model.configure(m.params());
    sp = bench::make_set_points<T>(model, kStream);
  }
  [[gnu::noinline]] void batch() {
    for (std::size_t k = 0; k < kBatch; ++k, i = (i + 1) % kStream) benchmark::DoNotOptimize(comp.step(sp.z[i]));
  }
  bench::BenchModel<T> m;
  RateCompensator<T, N, 3> comp;
  bench::SetPoints<T> sp;
  std::size_t i = 0;
  bool ok = false;
};

template <class T, std::size_t N>
void BM_RateCompensator_Step(benchmark::State& st) {
  RateCase<T, N> c;
  if (!c.ok) st.SkipWithError("configure");
  BatchTimer(st).run([&] { c.batch(); });
  st.SetLabel("rate-dependent singularity-free");
}

// The cost of a capacity above the model's size (N, M are capacities): an n-play,
// 3-dead-zone model singularity-free in the loop's Compensator<double, 32, 8> and
// <double, 128, 8>, constant and affine laws (slopes 0 beyond w_0), beside the exact
// <double, 12, 3> of BM_Compensator_Step and BM_RateCompensator_Step.
template <std::size_t Cap, bool kRate>
void BM_Compensator_Capacity(benchmark::State& st) {
  const std::size_t n = static_cast<std::size_t>(st.range(0));
  const bench::BenchModel<double> m(n);
  std::vector<double> slopes(n, 0.0);
  slopes[0] = -2e-3;
  RateModelParams<double> rp;
  rp.model = m.params();
  if (kRate) rp.rate_slopes = slopes;
  rp.rate.time_constant = 2e-3;
  std::conditional_t<kRate, RateCompensator<double, Cap, 8>, Compensator<double, Cap, 8>> comp;
  PiModel<double> model;
  if (comp.configure(rp) || model.configure(m.params())) st.SkipWithError("configure");
  const auto sp = bench::make_set_points<double>(model, kStream);
  std::size_t i = 0;
  BatchTimer(st).run([&] {
    for (std::size_t k = 0; k < kBatch; ++k, i = (i + 1) % kStream) benchmark::DoNotOptimize(comp.step(sp.z[i]));
  });
  st.SetLabel(kRate ? "rate-dependent singularity-free" : "singularity-free");
}
BENCHMARK_TEMPLATE(BM_Compensator_Capacity, 32, false)->Arg(12)->Arg(32);
BENCHMARK_TEMPLATE(BM_Compensator_Capacity, 128, false)->Arg(12)->Arg(128);
BENCHMARK_TEMPLATE(BM_Compensator_Capacity, 32, true)->Arg(12)->Arg(32);
BENCHMARK_TEMPLATE(BM_Compensator_Capacity, 128, true)->Arg(12)->Arg(128);

#define PIHYST_BENCH_N(F, ...)                                                                             \
  BENCHMARK_TEMPLATE(F, __VA_ARGS__, 4);                                                                  \
  BENCHMARK_TEMPLATE(F, __VA_ARGS__, 8);                                                                  \
  BENCHMARK_TEMPLATE(F, __VA_ARGS__, 12);                                                                 \
  BENCHMARK_TEMPLATE(F, __VA_ARGS__, 16);                                                                 \
  BENCHMARK_TEMPLATE(F, __VA_ARGS__, 32);                                                                 \
  BENCHMARK_TEMPLATE(F, __VA_ARGS__, 64);                                                                 \
  BENCHMARK_TEMPLATE(F, __VA_ARGS__, 128)

PIHYST_BENCH_N(BM_PlayBank_Update, double);
PIHYST_BENCH_N(BM_PlayBank_Update, float);
PIHYST_BENCH_N(BM_PiModel_Step, double);
PIHYST_BENCH_N(BM_ClassicalInverse_Step, double);
PIHYST_BENCH_N(BM_RateCompensator_Step, double);
BENCHMARK_TEMPLATE(BM_DeadZoneSet_Apply, double);
BENCHMARK_TEMPLATE(BM_DeadZoneSet_Apply, float);

#define PIHYST_BENCH_COMP(T, M)                          \
  BENCHMARK_TEMPLATE(BM_Compensator_Step, T, 4, M);      \
  BENCHMARK_TEMPLATE(BM_Compensator_Step, T, 8, M);      \
  BENCHMARK_TEMPLATE(BM_Compensator_Step, T, 12, M);     \
  BENCHMARK_TEMPLATE(BM_Compensator_Step, T, 16, M);     \
  BENCHMARK_TEMPLATE(BM_Compensator_Step, T, 32, M);     \
  BENCHMARK_TEMPLATE(BM_Compensator_Step, T, 64, M);     \
  BENCHMARK_TEMPLATE(BM_Compensator_Step, T, 128, M);    \
  BENCHMARK_TEMPLATE(BM_Compensator_Step, T, dynamic_size, M)->Arg(12)->Arg(128)

PIHYST_BENCH_COMP(double, Method::classical);
PIHYST_BENCH_COMP(double, Method::singularity_free);
PIHYST_BENCH_COMP(double, Method::preview);
PIHYST_BENCH_COMP(float, Method::singularity_free);

// The preview with creep on every play threshold, 4 time constants (10 ms ... 10 s, 1 %
// per decade of each play's weight, 4 N creep states) on the stream of
// BM_Compensator_Step<double, N, preview>: near each extremum (64 samples or fewer) the
// reversal is placed for the creep at the extremum, forecast sample by sample over the
// overshoot (math.md §8.4). Compare with that benchmark in the same run.
template <std::size_t N>
struct PreviewCreepCase {
  PreviewCreepCase() : m(N) {
    for (std::size_t j = 0; j < N; ++j)
      for (std::size_t t = 0; t < 4; ++t) u.push_back(0.01 * static_cast<double>(m.play_weights[j]));
    RateModelParams<double> rp;
    rp.model = m.params();
    rp.rate.sample_period = 1e-3;
    rp.creep = {rp.model.play_thresholds, {tau, 4}, {u.data(), u.size()}, 1e-3};
    CompensatorOptions<double> opt;
    opt.method = Method::preview;
    PiModel<double, N, 3> model;
    ok = !comp.configure(rp, opt) && !model.configure(m.params());
    sp = bench::make_set_points<double>(model, kStream);
  }
  [[gnu::noinline]] void batch() {
    for (std::size_t k = 0; k < kBatch; ++k, i = (i + 1) % kStream)
      benchmark::DoNotOptimize(comp.step({sp.z[i], sp.target[i], true}));
  }
  static constexpr double tau[4] = {1e-2, 1e-1, 1, 10};
  bench::BenchModel<double> m;
  std::vector<double> u;
  Compensator<double, N, 3> comp;
  bench::SetPoints<double> sp;
  std::size_t i = 0;
  bool ok = false;
};

template <std::size_t N>
void BM_Compensator_PreviewCreep(benchmark::State& st) {
  PreviewCreepCase<N> c;
  if (!c.ok) st.SkipWithError("configure");
  BatchTimer(st).run([&] { c.batch(); });
  st.SetLabel("preview + creep");
}
BENCHMARK_TEMPLATE(BM_Compensator_PreviewCreep, 12);
BENCHMARK_TEMPLATE(BM_Compensator_PreviewCreep, 128);

// A axes with a static coupling (math.md §9), each the 12-play singularity-free
// compensator of BM_Compensator_Step<double, 12, singularity_free> on its own phase of the
// same set-point stream; A = 1 without K (the single-axis case: compare it with that
// benchmark in the same run), A = 2, 3 with K = I + 3 % off the diagonal. One sample is
// every axis's step plus K^-1 z and K Γ(x).
template <std::size_t A>
struct CoupledCase {
  CoupledCase() : m(12) {
    PiModel<double, 12, 3> model;
    ok = !model.configure(m.params());
    const auto sp = bench::make_set_points<double>(model, kStream);
    std::vector<double> k(A * A);
    for (std::size_t r = 0; r < A; ++r)
      for (std::size_t c = 0; c < A; ++c) k[r * A + c] = r == c ? 1.0 : ((r + c) % 2 ? 0.03 : -0.03);
    z.resize(kStream * A);
    for (std::size_t s = 0; s < kStream; ++s)
      for (std::size_t r = 0; r < A; ++r) {
        double v = 0;
        for (std::size_t c = 0; c < A; ++c) v += k[r * A + c] * sp.z[(s + c * kStream / 3) % kStream];
        z[s * A + r] = v;
      }
    std::vector<AxisConfig<double>> axes(A);
    for (auto& a : axes) a.model.model = m.params();
    ok = ok && !comp.configure(axes, A == 1 ? Span<const double>() : Span<const double>(k));
  }
  [[gnu::noinline]] void batch() {
    for (std::size_t k = 0; k < kBatch; ++k, i = (i + 1) % kStream) {
      benchmark::DoNotOptimize(comp.step(Span<const double>(&z[i * A], A), out));
      benchmark::DoNotOptimize(out);
    }
  }
  bench::BenchModel<double> m;
  CoupledCompensator<Compensator<double, 12, 3>, A> comp;
  std::vector<double> z;  // sample-major: z[s * A + axis]
  StepResult<double> out[A];
  std::size_t i = 0;
  bool ok = false;
};

template <std::size_t A>
void BM_CoupledCompensator_Step(benchmark::State& st) {
  CoupledCase<A> c;
  if (!c.ok) st.SkipWithError("configure");
  BatchTimer(st).run([&] { c.batch(); });
  st.SetLabel(A == 1 ? "1 axis, no K" : "coupled, singularity-free");
}
BENCHMARK_TEMPLATE(BM_CoupledCompensator_Step, 1);
BENCHMARK_TEMPLATE(BM_CoupledCompensator_Step, 2);
BENCHMARK_TEMPLATE(BM_CoupledCompensator_Step, 3);


// A bank of C channels (deformable mirrors, compensator_bank.hpp), one frame per iteration:
// per-channel models (BenchModel's 12 plays, the Section III-D shape, with +-10 % spread
// per channel) or one shared model. Each channel follows a random, smooth, bounded stroke
// within 30-90 % of its reachable z (below ~25 % the ill-conditioned model's dip is
// reachable only from the virgin state: the input would clamp at input.min) that turns about once every 20 frames (cosine moves of
// 10-30 frames), so the Table I rows change and the rare path runs as on a mirror; a
// period of kBankFrames frames, returning to its start. Counters: ns_per_channel (the
// median frame's time / C, see time_frames) and bytes_per_channel (what a frame reads and writes,
// CompensatorBank::bytes_per_channel()). Compare with BM_Compensator_Step<double, 12,
// Method::singularity_free> (one channel, one sample) in the same run.
constexpr std::size_t kBankFrames = 64;

template <class T>
std::vector<T> bank_strokes(std::size_t C, const std::vector<ReachableRange<T>>& range) {
  std::vector<T> z(kBankFrames * C);
  std::uint64_t s = 0x9e3779b97f4a7c15ull;
  auto u = [&] {
    s ^= s << 13;
    s ^= s >> 7;
    s ^= s << 17;
    return static_cast<double>(s >> 11) * 0x1p-53;
  };
  for (std::size_t c = 0; c < C; ++c) {
    const ReachableRange<T>& r = range[range.size() == 1 ? 0 : c];
    const double lo = static_cast<double>(r.lo) + 0.3 * static_cast<double>(r.span()), span = 0.6 * static_cast<double>(r.span());
    const double start = lo + span * u();
    double from = start;
    std::size_t f = 0;
    while (f < kBankFrames) {
      std::size_t len = 10 + static_cast<std::size_t>(20 * u());
      const bool last = f + len + 10 >= kBankFrames;
      if (last) len = kBankFrames - f;
      const double to = last ? start : lo + span * u();
      for (std::size_t i = 1; i <= len; ++i, ++f)
        z[f * C + c] = static_cast<T>(from + (to - from) * 0.5 * (1 - std::cos(3.141592653589793 * static_cast<double>(i) / static_cast<double>(len))));
      from = to;
    }
  }
  return z;
}

template <class T, bool kShared>
struct BankCase {
  explicit BankCase(std::size_t channels) : C(channels) {
    const std::size_t models = kShared ? 1 : C;
    std::uint64_t s = 12345;
    auto u = [&] {
      s = s * 6364136223846793005ull + 1442695040888963407ull;
      return static_cast<double>(s >> 11) * 0x1p-53;
    };
    for (std::size_t c = 0; c < models; ++c) {
      bench::BenchModel<T> m(12);
      for (auto& w : m.play_weights) w = static_cast<T>(static_cast<double>(w) * (0.9 + 0.2 * u()));
      owned.push_back(std::move(m));
    }
    for (auto& m : owned) params.push_back(m.params());
    ok = !(kShared ? bank.configure_shared(params[0], C) : bank.configure(Span<const ModelParams<T>>(params)));
    std::vector<ReachableRange<T>> range;
    for (auto& p : params) {
      Compensator<T, 12, 3> one;
      ok = ok && !one.configure(p);
      range.push_back(one.reachable_z());
    }
    z = bank_strokes<T>(C, range);
    x.assign(C, T(0));
    flags.assign(C, 0);
  }
  void frame() {
    (void)bank.step(Span<const T>(&z[f * C], C), Span<T>(x), Span<std::uint32_t>(flags));
    f = (f + 1) % kBankFrames;
  }
  std::size_t C;
  std::vector<bench::BenchModel<T>> owned;
  std::vector<ModelParams<T>> params;
  CompensatorBank<T, 12, 3> bank;
  std::vector<T> z, x;
  std::vector<std::uint32_t> flags;
  std::size_t f = 0;
  bool ok = false;
};

// ns_per_channel: the median frame's time / C (like BatchTimer's p50_ns, robust to the
// preemptions of a shared machine); mean_ns_per_channel: the mean over all frames.
template <class F>
void time_frames(benchmark::State& st, std::size_t C, std::size_t bytes, F&& frame) {
  std::vector<double> ns;
  ns.reserve(1 << 16);
  double total = 0;
  for (auto _ : st) {
    const auto t0 = std::chrono::steady_clock::now();
    frame();
    benchmark::ClobberMemory();
    const double d = std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count();
    total += d;
    if (ns.size() < ns.capacity()) ns.push_back(d);
  }
  st.SetItemsProcessed(static_cast<std::int64_t>(st.iterations() * C));
  if (ns.empty()) return;
  std::nth_element(ns.begin(), ns.begin() + static_cast<std::ptrdiff_t>(ns.size() / 2), ns.end());
  st.counters["ns_per_channel"] = ns[ns.size() / 2] / static_cast<double>(C);
  st.counters["mean_ns_per_channel"] = total / static_cast<double>(st.iterations()) / static_cast<double>(C);
  st.counters["bytes_per_channel"] = static_cast<double>(bytes);
}

template <class T, std::size_t N>
void BM_CompensatorBank(benchmark::State& st) {
  static_assert(N == 12, "the bank cases are of BenchModel's 12 plays");
  BankCase<T, false> c(static_cast<std::size_t>(st.range(0)));
  if (!c.ok || !c.bank.lanes()) st.SkipWithError("configure");
  time_frames(st, c.C, c.bank.bytes_per_channel(), [&] { c.frame(); });
  st.SetLabel("per-channel models, singularity-free");
}

template <class T, std::size_t N>
void BM_CompensatorBankShared(benchmark::State& st) {
  BankCase<T, true> c(static_cast<std::size_t>(st.range(0)));
  if (!c.ok || !c.bank.lanes()) st.SkipWithError("configure");
  time_frames(st, c.C, c.bank.bytes_per_channel(), [&] { c.frame(); });
  st.SetLabel("one shared model, singularity-free");
}

// The memory floor of a frame: one streaming pass over as many bytes as the bank's frame
// reads (parameters, set-points) and writes (states, inputs, flags), per channel, in arrays
// of C; read-only and read-write in the bank's proportions.
template <class T, std::size_t N, bool kShared>
void stream_pass(benchmark::State& st) {
  const std::size_t C = static_cast<std::size_t>(st.range(0));
  // CompensatorBank::bytes_per_channel()'s split: parameters and set-points read, states (q, last x, Table I row) read
  // and written, inputs and flags written.
  const std::size_t n = N, m = 3;
  const std::size_t ro = (kShared ? 0 : 2 * n + 3 * m + 4) + 1 + 5;  // + z, Table I row constants
  const std::size_t rw = n + 1 + 1;                                      // q, last x, y_prev
  const std::size_t wo = 1;                                              // x (+ flags below)
  std::vector<T> a(ro * C, T(1)), b(rw * C, T(0)), o(wo * C, T(0));
  std::vector<std::uint32_t> fl(C, 0);
  time_frames(st, C, (ro + rw + wo) * sizeof(T) + sizeof(std::uint32_t), [&] {
    for (std::size_t c0 = 0; c0 < C; ++c0) o[c0] = a[c0];
    for (std::size_t k = 1; k < ro; ++k)
      for (std::size_t c0 = 0; c0 < C; ++c0) o[c0] += a[k * C + c0];
    for (std::size_t k = 0; k < rw; ++k)
      for (std::size_t c0 = 0; c0 < C; ++c0) b[k * C + c0] += o[c0];
    for (std::size_t c0 = 0; c0 < C; ++c0) fl[c0] = 0;
    benchmark::DoNotOptimize(o.data());
    benchmark::DoNotOptimize(fl.data());
  });
}
template <class T, std::size_t N>
void BM_CompensatorBank_Stream(benchmark::State& st) {
  stream_pass<T, N, false>(st);
}
template <class T, std::size_t N>
void BM_CompensatorBankShared_Stream(benchmark::State& st) {
  stream_pass<T, N, true>(st);
}
BENCHMARK_TEMPLATE(BM_CompensatorBank, double, 12)->Arg(64)->Arg(512)->Arg(4096);
BENCHMARK_TEMPLATE(BM_CompensatorBank, float, 12)->Arg(64)->Arg(512)->Arg(3368)->Arg(4096);  // 3368: PALM-3000
BENCHMARK_TEMPLATE(BM_CompensatorBankShared, double, 12)->Arg(4096);
BENCHMARK_TEMPLATE(BM_CompensatorBankShared, float, 12)->Arg(4096);
BENCHMARK_TEMPLATE(BM_CompensatorBank_Stream, double, 12)->Arg(64)->Arg(512)->Arg(4096);
BENCHMARK_TEMPLATE(BM_CompensatorBank_Stream, float, 12)->Arg(64)->Arg(512)->Arg(4096);
BENCHMARK_TEMPLATE(BM_CompensatorBankShared_Stream, double, 12)->Arg(4096);
BENCHMARK_TEMPLATE(BM_CompensatorBankShared_Stream, float, 12)->Arg(4096);

// `--count=CASE SAMPLES`: runs SAMPLES / 256 batches of one case's batch() and nothing
// else (bench/instructions.sh counts them under callgrind). CASE: classical|
// singularity-free|preview|rate, then :N (12 or 128), then optionally :float or :dynamic;
// or coupled:A (A = 1, 2, 3 axes of the 12-play singularity-free compensator).
template <class Case>
int run_count(Case&& c, long samples) {
  if (!c.ok) return 2;
  for (long b = 0; b < samples / static_cast<long>(kBatch); ++b) c.batch();
  return 0;
}

template <class T, std::size_t N>
int count_case(const std::string& method, bool dynamic) {
  const long samples = count_samples;
  if (dynamic) {
    if (method == "classical") return run_count(CompensatorCase<T, dynamic_size, Method::classical>(N), samples);
    if (method == "preview") return run_count(CompensatorCase<T, dynamic_size, Method::preview>(N), samples);
    if (method == "singularity-free") return run_count(CompensatorCase<T, dynamic_size, Method::singularity_free>(N), samples);
    return 2;
  }
  if (method == "classical") return run_count(CompensatorCase<T, N, Method::classical>(N), samples);
  if (method == "preview") return run_count(CompensatorCase<T, N, Method::preview>(N), samples);
  if (method == "singularity-free") return run_count(CompensatorCase<T, N, Method::singularity_free>(N), samples);
  if (method == "rate") return run_count(RateCase<T, N>(), samples);
  return 2;
}

int count_mode(const std::string& spec, long samples) {
  count_samples = samples;
  if (spec == "coupled:1") return run_count(CoupledCase<1>(), samples);
  if (spec == "coupled:2") return run_count(CoupledCase<2>(), samples);
  if (spec == "coupled:3") return run_count(CoupledCase<3>(), samples);
  const auto c1 = spec.find(':');
  if (c1 == std::string::npos) return 2;
  const std::string method = spec.substr(0, c1);
  const std::string rest = spec.substr(c1 + 1);
  const std::size_t n = std::strtoul(rest.c_str(), nullptr, 10);
  const bool is_float = rest.find(":float") != std::string::npos;
  const bool dynamic = rest.find(":dynamic") != std::string::npos;
  if (n == 12) return is_float ? count_case<float, 12>(method, dynamic) : count_case<double, 12>(method, dynamic);
  if (n == 128) return is_float ? count_case<float, 128>(method, dynamic) : count_case<double, 128>(method, dynamic);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 2 && std::strncmp(argv[1], "--count=", 8) == 0) {
    const int rc = count_mode(argv[1] + 8, argc > 2 ? std::atol(argv[2]) : 10240);
    if (rc) std::fprintf(stderr, "bench_core: bad --count case '%s'\n", argv[1] + 8);
    return rc;
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
