// The rate-dependent extension of the TOML model file: [play] rate_slopes and [rate].
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include <pihyst/io/model_file.hpp>

#include "model_file_fixture.hpp"

namespace {

using pihyst::io::InputError;
using pihyst::io::parse_model;

const std::string kRate = R"(
[play]
thresholds = [0, 0.5, 1.0]
weights = [1.0, 0.5, 0.25]
rate_slopes = [-0.01, 0.002, 0.0]
[dead_zone]
thresholds = [0.0]
weights = [1.0]
[input]
min = 0.0
max = 10
[rate]
source = "input"
sample_period = 1e-4
time_constant = 2e-3
initial = 5
)";

// The valid model with the first `from` replaced by `to`.
std::string with(const std::string& from, const std::string& to) { return pihyst::test::replaced_in(kRate, from, to); }

std::string error_of(const std::string& text) { return pihyst::test::model_error(text); }

TEST(ModelFileRate, ParsesAndRoundTrips) {
  const auto m = parse_model(kRate, "m.toml");
  ASSERT_TRUE(m.rate_dependent());
  EXPECT_EQ(m.rate_slopes, (std::vector<double>{-0.01, 0.002, 0.0}));
  EXPECT_EQ(m.rate.source, pihyst::RateSource::input);
  EXPECT_EQ(m.rate.sample_period, 1e-4);
  EXPECT_EQ(m.rate.time_constant, 2e-3);
  EXPECT_EQ(m.rate.initial_rate, 5.0);
  const auto back = parse_model(pihyst::io::to_toml(m), "again.toml");
  EXPECT_EQ(back.rate_slopes, m.rate_slopes);
  EXPECT_EQ(back.rate.source, m.rate.source);
  EXPECT_EQ(back.rate.sample_period, m.rate.sample_period);
  EXPECT_EQ(back.rate.time_constant, m.rate.time_constant);
  EXPECT_EQ(back.rate.initial_rate, m.rate.initial_rate);
  const auto p = m.rate_params();
  EXPECT_EQ(p.rate_slopes.size(), 3u);
  EXPECT_EQ(p.model.play_weights[0], 1.0);
}

// Old files (no rate_slopes, no [rate]) stay valid and rate-independent, and write no [rate].
TEST(ModelFileRate, OldFilesStayValid) {
  const auto m = pihyst::io::load_model_file(PIHYST_SOURCE_DIR "/configs/models/tan2009-sec3d.toml");
  EXPECT_FALSE(m.rate_dependent());
  EXPECT_EQ(pihyst::io::to_toml(m).find("[rate]"), std::string::npos);
  EXPECT_EQ(pihyst::io::to_toml(m).find("rate_slopes"), std::string::npos);
}

TEST(ModelFileRate, BadRateSectionsAreRefused) {
  const std::pair<std::string, std::string> cases[] = {
      {with("rate_slopes = [-0.01, 0.002, 0.0]\n", ""), "m.toml:11: [rate] needs play.rate_slopes"},
      {with("[-0.01, 0.002, 0.0]", "[-0.01, 0.002]"), "m.toml: play.rate_slopes has 2 elements, expected 3"},
      {with("[-0.01, 0.002, 0.0]", "[-0.01, nan, 0.0]"), "m.toml: play.rate_slopes[1] = nan: must be a finite number"},
      {with("sample_period = 1e-4\n", ""), "m.toml: missing rate.sample_period"},
      {with("sample_period = 1e-4", "sample_period = 0"), "m.toml: rate.sample_period = 0: must be a finite number > 0 (s,"},
      {with("time_constant = 2e-3", "time_constant = -1"), "m.toml: rate.time_constant = -1: must be a finite number >= 0 (s,"},
      {with("initial = 5", "initial = -5"), "m.toml: rate.initial = -5: must be a finite number >= 0 (um/s,"},
      {with("\"input\"", "\"velocity\""), "m.toml:13: rate.source: 'velocity' is not one of desired_output, input, external"},
      {with("initial = 5", "inital = 5"), "m.toml:16: unknown key 'rate.inital'"},
      {with("[rate]\nsource = \"input\"\nsample_period = 1e-4\ntime_constant = 2e-3\ninitial = 5\n", ""),
       "m.toml: missing section [rate]"},
  };
  for (const auto& [text, expect] : cases) {
    const std::string e = error_of(text);
    EXPECT_NE(e.find(expect), std::string::npos) << "expected: " << expect << "\n got: " << e;
  }
}

}  // namespace

// [rate] max_rate, the law's range (math.md §5.7): absent is unbounded and not written; a
// finite one round-trips; 0, negatives and nan are refused naming the field.
TEST(ModelFileRateRange, MaxRateRoundTripsAndIsOptional) {
  const auto unbounded = parse_model(kRate, "m.toml");
  EXPECT_TRUE(std::isinf(unbounded.rate.max_rate));
  EXPECT_EQ(pihyst::io::to_toml(unbounded).find("max_rate"), std::string::npos);
  const auto m = parse_model(with("initial = 5\n", "initial = 5\nmax_rate = 250.5\n"), "m.toml");
  EXPECT_EQ(m.rate.max_rate, 250.5);
  const auto back = parse_model(pihyst::io::to_toml(m), "again.toml");
  EXPECT_EQ(back.rate.max_rate, 250.5);
  EXPECT_EQ(m.rate_params().rate.max_rate, 250.5);
}

TEST(ModelFileRateRange, BadMaxRateIsRefused) {
  for (const char* bad : {"0", "-1", "nan"}) {
    const std::string e = error_of(with("initial = 5\n", std::string("initial = 5\nmax_rate = ") + bad + "\n"));
    EXPECT_NE(e.find("rate.max_rate"), std::string::npos) << bad << ": " << e;
    EXPECT_NE(e.find("must be a number > 0"), std::string::npos) << bad << ": " << e;
  }
}
