#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include <pihyst/compensator.hpp>
#include <pihyst/paper.hpp>
#include <pihyst/runtime/trajectory_tools.hpp>

#include "test_support.hpp"

namespace {

struct Outcome {
  std::vector<double> error;
  std::size_t inexact = 0;      // samples above 1e-9
  std::size_t over_step = 0;    // inexact samples whose error exceeds the local step of z
  pihyst::PreviewStatus status;
};

Outcome run_preview(const pihyst::ModelParams<double>& p, const std::vector<double>& z) {
  const auto targets = pihyst::io::next_extremum_targets(z);
  pihyst::CompensatorOptions<double> opt;
  opt.method = pihyst::Method::preview;
  pihyst::InverseCompensator<double> comp;
  pihyst::PiModel<double> plant;
  EXPECT_FALSE(comp.configure(p, opt));
  EXPECT_FALSE(plant.configure(p));
  Outcome o;
  for (std::size_t i = 0; i < z.size(); ++i) {
    const auto r = comp.step(z[i], targets[i]);
    const double e = plant.step(r.x) - z[i];
    o.error.push_back(e);
    if (std::fabs(e) > 1e-9) {
      ++o.inexact;
      const double step = std::fmax(i > 0 ? std::fabs(z[i] - z[i - 1]) : 0.0, i + 1 < z.size() ? std::fabs(z[i + 1] - z[i]) : 0.0);
      if (std::fabs(e) > step) ++o.over_step;
    }
  }
  o.status = comp.preview_status();
  return o;
}

TEST(Preview, Sec3dRandomRampsExactExceptOneSamplePerReversal) {
  for (std::uint64_t seed : {1u, 2u, 3u, 4u, 5u}) {
    const auto z = pihyst::io::random_ramps(seed, 12, 1.5, 14.0, 0.0, 400, 1.0);
    const Outcome o = run_preview(pihyst::paper::sec3d_model(), z);
    std::printf("seed %d: inexact %zu over_step %zu reversals %llu infeasible %llu late %llu rms %.3g max %.3g\n",
                (int)seed, o.inexact, o.over_step, (unsigned long long)o.status.reversals,
                (unsigned long long)o.status.infeasible_segments, (unsigned long long)o.status.late_reversals,
                pihyst::test::rms(o.error), pihyst::test::max_abs(o.error));
    EXPECT_LE(o.inexact, o.status.reversals);
    EXPECT_EQ(o.over_step, 0u);
  }
}

}  // namespace
