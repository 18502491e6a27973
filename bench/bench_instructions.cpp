// Driver for bench/instructions.sh: runs `samples` compensator steps of one method and
// plays count N, so that callgrind's instruction total, differenced between two sample
// counts, gives instructions per sample independent of set-up.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include <pihyst/compensator.hpp>

#include "bench_models.hpp"

namespace {

using namespace pihyst;

template <std::size_t N>
int run(Method method, std::size_t samples) {
  bench::BenchModel<double> m(N);
  if (method == Method::classical) m.play_weights[0] = 0.5;
  CompensatorOptions<double> opt;
  opt.method = method;
  Compensator<double, N, 3> comp;
  PiModel<double, N, 3> model;
  if (comp.configure(m.params(), opt) || model.configure(m.params())) return 2;
  const auto sp = bench::make_set_points<double>(model, 1 << 14);
  double sink = 0;
  for (std::size_t i = 0; i < samples; ++i) {
    const std::size_t j = i % sp.z.size();
    sink += (method == Method::preview ? comp.step({sp.z[j], sp.target[j], true}) : comp.step(sp.z[j])).x;
  }
  std::printf("%g\n", sink);  // keeps the work observable
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s classical|singularity-free|preview N samples\n", argv[0]);
    return 2;
  }
  const std::string name = argv[1];
  const Method method = name == "classical" ? Method::classical
                        : name == "preview" ? Method::preview
                                            : Method::singularity_free;
  const std::size_t samples = std::strtoul(argv[3], nullptr, 10);
  switch (std::atoi(argv[2])) {
    case 4: return run<4>(method, samples);
    case 8: return run<8>(method, samples);
    case 12: return run<12>(method, samples);
    case 16: return run<16>(method, samples);
    case 32: return run<32>(method, samples);
    case 64: return run<64>(method, samples);
    case 128: return run<128>(method, samples);
    default: std::fprintf(stderr, "N must be one of 4 8 12 16 32 64 128\n"); return 2;
  }
}
