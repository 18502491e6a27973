// Named reproductions of the paper's figures (math.md sections 2-3 give the numbers).
#include <gtest/gtest.h>

#include <vector>

#include <pihyst/classical_inverse.hpp>
#include <pihyst/compensator.hpp>
#include <pihyst/paper.hpp>

#include "test_support.hpp"

namespace {

using pihyst::paper::TrianglePath;

struct FeedforwardRun {
  std::vector<double> x_path, x_comp, error;
};

// Desired z = the plant's own output on `path`; compensate; drive a fresh plant.
FeedforwardRun feedforward(const pihyst::ModelParams<double>& p, const TrianglePath& path, const pihyst::CompensatorOptions<double>& opt) {
  pihyst::PiModel<double> reference, plant;
  pihyst::Compensator<double> comp;
  EXPECT_FALSE(reference.configure(p));
  EXPECT_FALSE(plant.configure(p));
  EXPECT_FALSE(comp.configure(p, opt));
  FeedforwardRun run;
  for (std::size_t i = 0; i < path.size(); ++i) {
    const double z = reference.step(path[i]);
    const double x = comp.step(z).x;
    run.x_path.push_back(path[i]);
    run.x_comp.push_back(x);
    run.error.push_back(plant.step(x) - z);
  }
  return run;
}

// Fig. 10: after the mapping the inverse is the reflection of the loop along 45 degrees:
// Gamma o Gamma^-1 is the identity on 0->10->0->10 and the input is recovered (no flat
// region in this plant), both to 1e-9.
TEST(PaperReproduction, Fig10InverseIsReflectionAfterMapping) {
  const FeedforwardRun run = feedforward(pihyst::paper::sec3d_model(), TrianglePath{10.0, 1e-3, 3}, {});
  EXPECT_LE(pihyst::test::max_abs(run.error), 1e-9);
  std::vector<double> dx;
  for (std::size_t i = 0; i < run.x_path.size(); ++i) dx.push_back(run.x_comp[i] - run.x_path[i]);
  EXPECT_LE(pihyst::test::max_abs(dx), 1e-9);
}

// Fig. 11-12: feed-forward linearisation over 0->10->0->10->0->10->0 (steps of 1e-3).
// With the mapping: rms <= 1e-9 (reference 6.8e-15). Without it (eq 9 on the
// ill-conditioned weights, unclamped as in the paper): rms 0.2411, max 0.4552 (um), +-1e-3.
TEST(PaperReproduction, Fig11Fig12WithAndWithoutMapping) {
  const TrianglePath path{10.0, 1e-3, 6};
  const FeedforwardRun with = feedforward(pihyst::paper::sec3d_model(), path, {});
  EXPECT_LE(pihyst::test::rms(with.error), 1e-9);
  EXPECT_LE(pihyst::test::max_abs(with.error), 1e-9);

  pihyst::PiModel<double> reference, plant;
  pihyst::ClassicalInverse<double> inv;
  ASSERT_FALSE(reference.configure(pihyst::paper::sec3d_model()));
  ASSERT_FALSE(plant.configure(pihyst::paper::sec3d_model()));
  ASSERT_FALSE(inv.configure_unchecked(pihyst::paper::sec3d_model()));
  std::vector<double> err;
  for (std::size_t i = 0; i < path.size(); ++i) {
    const double z = reference.step(path[i]);
    err.push_back(plant.step(inv.step(z)) - z);
  }
  EXPECT_NEAR(pihyst::test::rms(err), 0.2411, 1e-3);
  EXPECT_NEAR(pihyst::test::max_abs(err), 0.4552, 1e-3);
}

// Section II weights (two negative slopes) through the whole singularity-free pipeline.
TEST(PaperReproduction, Sec2WeightsSingularityFreePipeline) {
  const FeedforwardRun run = feedforward(pihyst::paper::sec2_model(), TrianglePath{10.0, 1e-3, 4}, {});
  EXPECT_LE(pihyst::test::max_abs(run.error), 1e-9);
}

// An exact zero slope (S_1 = 0): the constant c fills the flat region. The output is
// tracked to 1e-9 for any c; the input differs from the path only on the flat part.
TEST(PaperReproduction, ExactZeroSlopeThroughPipeline) {
  const pihyst::ModelParams<double> p = pihyst::test::zero_slope_model().params();
  for (double c : {1.0, 0.25, 4.0}) {
    pihyst::CompensatorOptions<double> opt;
    opt.c = c;
    const FeedforwardRun run = feedforward(p, TrianglePath{10.0, 1e-3, 4}, opt);
    EXPECT_LE(pihyst::test::max_abs(run.error), 1e-9) << "c = " << c;
  }
}

// The mapping has no effect on a well-conditioned model (x0 = x1 = x2 = 0): the
// singularity-free compensator equals the classical one.
TEST(PaperReproduction, MappingIsIdentityWhenWellConditioned) {
  std::mt19937 rng(11);
  const auto om = pihyst::test::random_well_conditioned(rng, 12, 3, false);
  pihyst::CompensatorOptions<double> sf, cl;
  cl.method = pihyst::Method::classical;
  pihyst::Compensator<double> a, b;
  ASSERT_FALSE(a.configure(om.params(), sf));
  ASSERT_FALSE(b.configure(om.params(), cl));
  pihyst::PiModel<double> g;
  ASSERT_FALSE(g.configure(om.params()));
  for (double x : pihyst::test::random_path(rng, 5000, 0.0, 10.0, 0.0)) {
    const double z = g.step(x);
    EXPECT_NEAR(a.step(z).x, b.step(z).x, 1e-9);
  }
}

}  // namespace
