// 05: a deformable mirror: 3,368 piezo-stack actuators (PALM-3000's count), each with its
// own model, compensated one frame at a time by a CompensatorBank. The same example through
// the C API is examples/c/05_deformable_mirror.c, through Python
// examples/python/05_deformable_mirror.py: the three draw the same models and strokes
// (splitmix64, seed 3368) and print the same error numbers (test
// Examples.DeformableMirrorVersionsAgree).
// The models: the identified Section III-D model with a per-actuator spread of +-10 % in
// the weights of plays 2-11 (actuators of one mirror differ a little). The set-points: a
// turbulence-like stroke per actuator (random, smooth, bounded: three sinusoids of random
// period 15-300 frames and phase, in 35-85 % of the actuator's reachable stroke). Each
// frame: bank.step (timed), then every actuator (its model) moves with the input applied.
// Printed: the per-frame latency percentiles, and the open-loop hysteresis error with the
// bank and without it (a linear map of z onto the input range, what a mirror without
// hysteresis compensation applies). `--frames N`: N frames instead of 2,000 (the tests).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include <pihyst/compensator_bank.hpp>
#include <pihyst/owned_model.hpp>
#include <pihyst/paper.hpp>

namespace {

// splitmix64 (Steele, Lea, Flood 2014): one generator the C++, C and Python versions all
// have, so their models and strokes are the same numbers.
std::uint64_t rng_state = 3368;
double uniform() {
  std::uint64_t v = (rng_state += 0x9E3779B97F4A7C15ull);
  v = (v ^ (v >> 30)) * 0xBF58476D1CE4E5B9ull;
  v = (v ^ (v >> 27)) * 0x94D049BB133111EBull;
  v ^= v >> 31;
  return static_cast<double>(v >> 11) * 0x1.0p-53;  // [0, 1)
}

}  // namespace

int main(int argc, char** argv) {
  constexpr std::size_t C = 3368;
  std::size_t frames = 2000;
  const bool flag = argc == 3 && std::strcmp(argv[1], "--frames") == 0;
  if (flag) frames = std::strtoul(argv[2], nullptr, 10);
  if ((argc != 1 && !flag) || frames <= 100) {
    std::fprintf(stderr, "usage: %s [--frames N]  (N > 100)\n", argv[0]);
    return 2;
  }

  // One identified model, spread per actuator.
  std::vector<pihyst::OwnedModel<double>> models(C);
  std::vector<pihyst::ModelParams<double>> params(C);
  for (std::size_t c = 0; c < C; ++c) {
    auto& m = models[c];
    m.play_thresholds.assign(pihyst::paper::sec3d_thresholds.begin(), pihyst::paper::sec3d_thresholds.end());
    m.play_weights.assign(pihyst::paper::sec3d_weights.begin(), pihyst::paper::sec3d_weights.end());
    for (std::size_t k = 2; k < m.play_weights.size(); ++k) m.play_weights[k] *= 0.9 + 0.2 * uniform();
    m.dz_thresholds.assign(pihyst::paper::sec3d_dz_thresholds.begin(), pihyst::paper::sec3d_dz_thresholds.end());
    m.dz_weights.assign(pihyst::paper::sec3d_dz_weights.begin(), pihyst::paper::sec3d_dz_weights.end());
    params[c] = m.params();
  }

  // Configuration (allocates, validates every channel once): the bank, and the actuators.
  pihyst::CompensatorBank<double, 12, 3> bank;
  if (pihyst::Error e = bank.configure(pihyst::Span<const pihyst::ModelParams<double>>(params))) {
    std::fprintf(stderr, "channel %zu: %s\n", e.axis, e.field);
    return 1;
  }
  std::vector<pihyst::PiModel<double, 12, 3>> mirror(C), uncompensated(C);
  std::vector<double> z_lo(C), z_hi(C);
  for (std::size_t c = 0; c < C; ++c) {
    pihyst::Compensator<double, 12, 3> one;
    if (mirror[c].configure(params[c]) || uncompensated[c].configure(params[c]) || one.configure(params[c])) return 1;
    z_lo[c] = one.reachable_z().lo;
    z_hi[c] = one.reachable_z().hi;
  }

  // The stroke of every actuator, frame-major.
  std::vector<double> z(frames * C);
  for (std::size_t c = 0; c < C; ++c) {
    double period[3], phase[3];
    for (int i = 0; i < 3; ++i) {
      period[i] = 15 + 285 * uniform();
      phase[i] = 6.283185307179586 * uniform();
    }
    const double mid = z_lo[c] + 0.6 * (z_hi[c] - z_lo[c]), amp = 0.25 * (z_hi[c] - z_lo[c]) / 3;
    for (std::size_t t = 0; t < frames; ++t) {
      double s = 0;
      for (int i = 0; i < 3; ++i) s += std::sin(6.283185307179586 * static_cast<double>(t) / period[i] + phase[i]);
      z[t * C + c] = mid + amp * s;
    }
  }

  std::vector<double> x(C), latency_us(frames);
  std::vector<std::uint32_t> flags(C);
  double err2_bank = 0, err2_none = 0, err_max_bank = 0, err_max_none = 0;
  std::size_t flagged = 0;
  for (std::size_t t = 0; t < frames; ++t) {
    const pihyst::Span<const double> frame(&z[t * C], C);
    const auto t0 = std::chrono::steady_clock::now();
    (void)bank.step(frame, pihyst::Span<double>(x), pihyst::Span<std::uint32_t>(flags));
    latency_us[t] = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    for (std::size_t c = 0; c < C; ++c) {
      flagged += flags[c] != 0;
      const double e_bank = mirror[c].step(x[c]) - frame[c];
      // Without the bank: z mapped linearly onto the input range.
      const double x_lin = 10.0 * (frame[c] - z_lo[c]) / (z_hi[c] - z_lo[c]);
      const double e_none = uncompensated[c].step(x_lin) - frame[c];
      if (t >= 100) {  // after the first turns (both start from the virgin state)
        err2_bank += e_bank * e_bank;
        err2_none += e_none * e_none;
        err_max_bank = std::max(err_max_bank, std::fabs(e_bank));
        err_max_none = std::max(err_max_none, std::fabs(e_none));
      }
    }
  }
  std::vector<double> sorted = latency_us;
  std::sort(sorted.begin(), sorted.end());
  auto pct = [&](double p) { return sorted[std::min(sorted.size() - 1, static_cast<std::size_t>(p * static_cast<double>(sorted.size())))]; };
  const double n = static_cast<double>((frames - 100) * C);
  const double rms_bank = std::sqrt(err2_bank / n), rms_none = std::sqrt(err2_none / n);
  std::printf("%zu actuators, %zu frames (%s path, %zu B per channel and frame)\n", C, frames,
              bank.lanes() ? "lane-parallel" : "per-channel", bank.bytes_per_channel());
  std::printf("frame latency: p50 %.1f us, p99 %.1f us, max %.1f us (%.2f ns per actuator at p50)\n", pct(0.5),
              pct(0.99), sorted.back(), 1e3 * pct(0.5) / static_cast<double>(C));
  std::printf("open-loop hysteresis error (um): with the bank rms %.9e max %.9e; without rms %.9e max %.9e\n",
              rms_bank, err_max_bank, rms_none, err_max_none);
  std::printf("flagged samples: %zu\n", flagged);
  // The example checks itself. The singularity-free inverse (Table I) is exact along the
  // major loop; a turbulence-like stroke turns inside it, where the mapping is close but
  // not exact (docs/math.md; Method::preview is exact there), hence a ratio, not round-off.
  return rms_bank < rms_none / 4 ? 0 : 1;
}
