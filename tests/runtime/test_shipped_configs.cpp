// The shipped ffctl configurations on the simulated plant: what docs/ffctl.md says they do
// (docs/numbers.md lists each number). The plant is a noisy, quantised sensor, so the
// references are physics and the paper, not this code's earlier output: the sensor floor
// sqrt(sigma^2 + q^2 / 12) of the plant's interferometer (sigma = 0.02 um noise, q = 0.08 um
// resolution) and the paper's Fig. 11-12 error of eq (9) on ill-conditioned weights
// (math.md §3.5). Runs are unpaced (simulated time; the plant advances one period per
// sample, so a paced ffctl run gives the same samples).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <pihyst/ffctl/ffctl.hpp>

#include "model_file_fixture.hpp"

namespace {

using pihyst::ffctl::FfctlConfig;
using pihyst::ffctl::FfctlRunner;
using pihyst::ffctl::FfctlSummary;

const std::string kConfigs = std::string(PIHYST_SOURCE_DIR) + "/configs";
const double kSensorFloor = std::sqrt(0.02 * 0.02 + 0.08 * 0.08 / 12.0);  // 0.0306 um

std::string file_text(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream ss;
  ss << in.rdbuf();
  EXPECT_FALSE(ss.str().empty()) << path;
  return ss.str();
}

struct Outcome {
  double rms = 0, max = 0;
  std::uint64_t samples = 0, weights_held = 0, faults = 0;
};

// configs/<name>.toml with `edits` (from -> to, each must be there), for `seconds`.
Outcome run(const std::string& name, const std::vector<std::pair<std::string, std::string>>& edits, double seconds) {
  std::string text = file_text(kConfigs + "/" + name + ".toml");
  for (const auto& [from, to] : edits) text = pihyst::test::replaced_in(text, from, to);
  FfctlConfig cfg = pihyst::ffctl::parse_ffctl_config(text, name + ".toml", kConfigs);
  cfg.lcm.enabled = false;
  cfg.loop.paced = false;
  cfg.loop.max_samples = static_cast<std::uint64_t>(std::llround(seconds * cfg.loop.rate_hz));
  FfctlRunner runner(std::move(cfg));
  runner.start();
  const FfctlSummary s = runner.finish();
  Outcome r;
  r.rms = s.loop.rmse_um;
  r.max = s.loop.max_error_um;
  r.samples = s.loop.samples;
  r.weights_held = s.loop.weights_held;
  r.faults = s.loop.faults;
  std::printf("[ info ] %s: rms %.4f um, max %.4f um, %llu samples, %llu weights held\n", name.c_str(), r.rms, r.max,
              static_cast<unsigned long long>(r.samples), static_cast<unsigned long long>(r.weights_held));
  return r;
}

std::pair<std::string, std::string> method_is(const std::string& m) {
  return {"method = \"singularity-free\"", "method = \"" + m + "\""};
}
const std::pair<std::string, std::string> kStaticModel{"models/sim-identified-rate.toml", "models/tan2009-sec3d.toml"};

// sim.toml (the embedded default): the rms error is the interferometer's floor (+15 %), and
// the largest error is at most half the resolution plus 5 sigma of the noise.
TEST(ShippedConfigs, DefaultRunIsAtTheSensorFloor) {
  const Outcome r = run("sim", {}, 2.0);
  EXPECT_EQ(r.faults, 0u);
  EXPECT_GT(r.rms, 0.95 * kSensorFloor);
  EXPECT_LT(r.rms, 1.15 * kSensorFloor);
  EXPECT_LT(r.max, 0.04 + 5 * 0.02);
}

// The classical inverse of the rate model: at the 8 Hz triangle's rate S_0 < 0, so once the
// rate estimate is up (the first few samples) every sample keeps the last invertible weights.
// Those are the start's (rate 0), which track worse than the mapping, but far better than
// eq (9) on the ill-conditioned weights.
TEST(ShippedConfigs, ClassicalHoldsTheWeightsAtSpeed) {
  const Outcome r = run("sim", {method_is("classical")}, 1.0);
  EXPECT_GT(static_cast<double>(r.weights_held), 0.99 * static_cast<double>(r.samples));
  EXPECT_GT(r.rms, 1.15 * kSensorFloor);
  EXPECT_LT(r.rms, 0.2411);
}

// allow_ill_conditioned: eq (9) on the ill-conditioned weights, the paper's Fig. 11-12
// failure (rms 0.2411 um on the static plant, math.md §3.5), within 0.02 um.
TEST(ShippedConfigs, ClassicalIllConditionedFailsAsInFig11) {
  const Outcome r = run("sim", {method_is("classical"), {"[backend]", "allow_ill_conditioned = true\n[backend]"}}, 1.0);
  EXPECT_EQ(r.weights_held, 0u);
  EXPECT_NEAR(r.rms, 0.2411, 0.02);
}

// Table I is built for the model's major loop: a triangle inside it (0.594-15.29 um) leaves
// an offset on the falling branches well above the sensor floor.
TEST(ShippedConfigs, OffTheLoopTableOneLeavesAnError) {
  const Outcome r = run("sim", {{"z_min_um = 0.525", "z_min_um = 0.594"}, {"z_max_um = 15.368", "z_max_um = 15.29"}}, 2.0);
  EXPECT_GT(r.rms, 2.0 * kSensorFloor);
}

// The preview inverse with the paper's static Section III-D model does not need the loop:
// at the sensor floor (+15 %).
TEST(ShippedConfigs, PreviewIsAtTheSensorFloor) {
  const Outcome r = run("sim", {method_is("preview"), kStaticModel}, 2.0);
  EXPECT_GT(r.rms, 0.95 * kSensorFloor);
  EXPECT_LT(r.rms, 1.15 * kSensorFloor);
}

// ramps.toml and sines.toml with the identified model: within twice the sensor floor, as
// Table II on the simulated plant asserts for its motions.
TEST(ShippedConfigs, RampsAndSinesWithinTwiceTheFloor) {
  for (const char* name : {"ramps", "sines"}) {
    const Outcome r = run(name, {}, 2.0);
    EXPECT_EQ(r.faults, 0u) << name;
    EXPECT_GT(r.rms, 0.95 * kSensorFloor) << name;
    EXPECT_LT(r.rms, 2.0 * kSensorFloor) << name;
  }
}

}  // namespace
