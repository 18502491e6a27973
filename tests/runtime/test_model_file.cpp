#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include <pihyst/paper.hpp>
#include <pihyst/io/model_file.hpp>

#include "model_file_fixture.hpp"

namespace {

using pihyst::io::InputError;
using pihyst::io::parse_model;

const std::string kValid = R"(
name = "demo"
[play]
thresholds = [0, 0.5, 1.0]
weights = [1.0, 0.5, 0.25]
[dead_zone]
thresholds = [0.0]
weights = [1.0]
[input]
min = 0.0
max = 10
)";

// The valid model with the first `from` replaced by `to`.
std::string with(const std::string& from, const std::string& to) { return pihyst::test::replaced_in(kValid, from, to); }

std::string error_of(const std::string& text) { return pihyst::test::model_error(text); }

TEST(ModelFile, ParsesValidModelWithDefaults) {
  const auto m = parse_model(kValid, "m.toml");
  EXPECT_EQ(m.name, "demo");
  ASSERT_EQ(m.play_thresholds.size(), 3u);
  EXPECT_EQ(m.play_weights[2], 0.25);
  EXPECT_EQ(m.input_max, 10.0);  // integers are numbers too
  EXPECT_EQ(m.c, 1.0);
  EXPECT_TRUE(std::isnan(m.loop.top));
  EXPECT_TRUE(m.play_initial.empty());
}

TEST(ModelFile, ShippedPaperModelsMatchThePaper) {
  const auto m = pihyst::io::load_model_file(PIHYST_SOURCE_DIR "/configs/models/tan2009-sec3d.toml");
  ASSERT_EQ(m.play_weights.size(), 12u);
  for (std::size_t k = 0; k < 12; ++k) {
    EXPECT_EQ(m.play_thresholds[k], pihyst::paper::sec3d_thresholds[k]);
    EXPECT_EQ(m.play_weights[k], pihyst::paper::sec3d_weights[k]);
  }
  for (std::size_t j = 0; j < 3; ++j) EXPECT_EQ(m.dz_weights[j], pihyst::paper::sec3d_dz_weights[j]);
  const auto s2 = pihyst::io::load_model_file(PIHYST_SOURCE_DIR "/configs/models/tan2009-sec2.toml");
  for (std::size_t k = 0; k < 6; ++k) EXPECT_EQ(s2.play_weights[k], pihyst::paper::sec2_weights[k]);
}

TEST(ModelFile, WriterRoundTrips) {
  auto m = parse_model(kValid, "m.toml");
  m.play_initial = {0.1, 0.2, 0.3};
  m.c = 0.3;
  m.loop.top = 9.5;
  const auto back = parse_model(pihyst::io::to_toml(m), "round.toml");
  EXPECT_EQ(back.play_weights, m.play_weights);
  EXPECT_EQ(back.play_initial, m.play_initial);
  EXPECT_EQ(back.c, 0.3);
  EXPECT_EQ(back.loop.top, 9.5);
  EXPECT_EQ(back.name, "demo");
}

// Each refusal names the file, the field (and index) and the value.
TEST(ModelFile, BadInputIsRefusedWithFieldAndValue) {
  struct Case {
    std::string text, message;
  };
  const Case cases[] = {
      {with("weights = [1.0, 0.5, 0.25]\n", ""), "m.toml: missing play.weights (an array of numbers in [play])"},
      {with("weights = [1.0, 0.5, 0.25]", "weights = [1.0, \"x\", 0.25]"),
       "m.toml:5: play.weights[1] = \"x\": expected a number, got a string"},
      {with("[0, 0.5, 1.0]", "[0, 1.0, 0.5]"),
       "m.toml: play.thresholds[2] = 0.5: thresholds must be strictly increasing"},
      {with("[0, 0.5, 1.0]", "[0.1, 0.5, 1.0]"), "m.toml: play.thresholds[0] = 0.1: the first threshold must be 0"},
      {with("weights = [1.0, 0.5, 0.25]", "weights = [1.0, 0.5]"),
       "m.toml: play.weights has 2 elements, expected 3: has the wrong number of elements"},
      {with("weights = [1.0, 0.5, 0.25]", "weights = [1.0, nan, 0.25]"),
       "m.toml: play.weights[1] = nan: must be a finite number"},
      {with("max = 10", "max = -1"), "m.toml: input.max = -1: input range needs finite min < max"},
      {with("max = 10", "max = 10\nmaxx = 3"), "m.toml:12: unknown key 'input.maxx' (allowed: min, max)"},
      {with("[input]\nmin = 0.0\nmax = 10\n", ""), "m.toml: missing section [input]"},
      {with("[play]", "[play]\ninitial = [0, 2, 0]"),
       "m.toml: play.initial[1] = 2: initial play states must be reachable"},
      {with("name = \"demo\"", "name = \"demo\"\n[singularity_free]\nc = 0"),
       "m.toml: singularity_free.c = 0: the constant c must be finite and > 0"},
      {"[play\nthresholds = 1", "m.toml:1: TOML syntax error"},
      {with("weights = [1.0]\n[input]", "weights = 1.0\n[input]"),
       "m.toml:8: dead_zone.weights = 1: expected an array of numbers, got a single number"},
  };
  for (const auto& c : cases) {
    const std::string got = error_of(c.text);
    EXPECT_EQ(got.rfind(c.message, 0), 0u) << "expected prefix: " << c.message << "\n got: " << got;
  }
}

TEST(ModelFile, MissingFileIsNamed) {
  try {
    pihyst::io::load_model_file("/nonexistent/model.toml");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "/nonexistent/model.toml: cannot open model file (no such file)");
  }
}

}  // namespace

// [creep] (math.md §8): parsed, written back to the same numbers, and run at a sample
// period given by the run; without one the model with creep is refused.
namespace {
TEST(ModelFileCreep, ParsesRoundTripsAndNeedsTheRunsPeriod) {
  const std::string text = kValid + "[creep]\nthresholds = [0.0, 0.5]\ntime_constants = [0.01, 1]\nweights = [0.2, 0.1]\n";
  const auto m = parse_model(text, "m.toml");
  ASSERT_TRUE(m.has_creep());
  EXPECT_EQ(m.creep_time_constants, (std::vector<double>{0.01, 1.0}));
  const auto back = parse_model(pihyst::io::to_toml(m), "again.toml");
  EXPECT_EQ(back.creep_thresholds, m.creep_thresholds);
  EXPECT_EQ(back.creep_time_constants, m.creep_time_constants);
  EXPECT_EQ(back.creep_weights, m.creep_weights);
  pihyst::RateDependentPiModel<double> g;
  EXPECT_EQ(g.configure(m.rate_params()).code, pihyst::Errc::bad_sample_period);
  ASSERT_FALSE(g.configure(m.rate_params(1e-3)));
  // averaged weights: u_j / 2 on each tau; at rest at the first input 2 (c = 2 and 1.5):
  // z = H + K = (1*2 + 0.5*1.5 + 0.25*1) + (0.2*2 + 0.1*1.5)
  EXPECT_NEAR(g.step(2.0), 2.0 + 0.75 + 0.25 + 0.4 + 0.15, 1e-12);
  EXPECT_FALSE(parse_model(kValid, "m.toml").has_creep());
  EXPECT_EQ(pihyst::io::to_toml(parse_model(kValid, "m.toml")).find("[creep]"), std::string::npos);
}
}  // namespace
