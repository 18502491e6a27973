// pihyst repro table2: the paper's Table II on the simulated plant, with the model
// identified from the plant's records. The expectations are the plant's design
// (math.md §6: S_0(v) = 0.4 - 0.01251875 v in D/A V/s, so well-conditioned at the 1 Hz
// record's 20 V/s and ill-conditioned at the 8 Hz record's 160 V/s), the sensor's noise
// floor, and the paper's finding (the mapping reduces the rms error; Table II: -40.1 %
// and -41.4 % on hardware), not numbers taken from this code.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include <pihyst/io/model_file.hpp>
#include <pihyst/repro/table2.hpp>

namespace {

using pihyst::repro::Table2Options;
using pihyst::repro::Table2Result;

// Interferometer: 0.02 um Gaussian noise, then 0.08 um resolution (uniform +-0.04):
// sqrt(0.02^2 + 0.08^2 / 12) = 0.0306 um, below which no measured rms can go.
constexpr double kSensorFloor = 0.0306;

const Table2Result& result() {
  static const Table2Result r = pihyst::repro::table2(Table2Options{});
  return r;
}

TEST(Table2, IdentifiedModelIsIllConditionedOnlyAtSpeed) {
  const Table2Result& r = result();
  ASSERT_EQ(r.record_rates.size(), 5u);
  EXPECT_EQ(r.sign_pattern_slow.substr(0, 1), "+");
  EXPECT_EQ(r.sign_pattern_fast.substr(0, 1), "-");
  // The plant changes sign at 0.4 / 0.01251875 = 31.95 V/s of input, a 1.6 Hz record
  // (about 1.6 x 29.9 = 48 um/s of output). The identified law is affine in the output
  // rate, only an approximation of the plant's input-rate law, so the bracket asserted is
  // the 1 Hz and the 4 Hz records' rates.
  EXPECT_GT(r.sign_change_rate, r.record_rates[0]);
  EXPECT_LT(r.sign_change_rate, r.record_rates[2]);
  // The fit explains the records down to the sensor (noise + quantisation).
  EXPECT_LT(r.fit_rms_um, 1.5 * kSensorFloor);
  EXPECT_GT(r.fit_rms_um, 0.8 * kSensorFloor);
  // The result is a model file ffctl can load.
  const auto back = pihyst::io::parse_model(pihyst::io::to_toml(r.model), "identified");
  EXPECT_TRUE(back.rate_dependent());
}

TEST(Table2, TheMappingReducesTheErrorAsInThePaper) {
  const Table2Result& r = result();
  for (const char* motion : {"triangle", "nonperiodic", "sines"}) {
    const auto* without = r.row(motion, "without-mapping");
    const auto* with = r.row(motion, "with-mapping");
    const auto* preview = r.row(motion, "preview");
    ASSERT_TRUE(without && with && preview) << motion;
    // at least the paper's reduction (hardware: -40.1 %, -41.4 %)
    EXPECT_LT(r.reduction(motion), -0.40) << motion;
    // measured errors: never below the sensor floor, and the true error below them
    for (const auto* row : {without, with, preview}) {
      EXPECT_GT(row->loop.rmse_um, kSensorFloor * 0.95) << motion << " " << row->method;
      EXPECT_LT(row->true_rms_um, row->loop.rmse_um) << motion << " " << row->method;
      EXPECT_EQ(row->loop.faults, 0u) << motion << " " << row->method;
      EXPECT_EQ(row->loop.weights_held, 0u) << motion << " " << row->method;
      EXPECT_GE(row->loop.max_error_um, row->loop.rmse_um);
    }
    // with the mapping, the error is within about twice the sensor floor
    EXPECT_LT(with->loop.rmse_um, 2.0 * kSensorFloor) << motion;
  }
  // The run lengths of the paper's motions: 0.5 s, 200 ms, 1 s at 10 kHz (the first
  // sample answers no command yet).
  EXPECT_EQ(r.row("triangle", "with-mapping")->loop.tracking_samples, 4999u);
  EXPECT_EQ(r.row("nonperiodic", "with-mapping")->loop.tracking_samples, 1999u);
  EXPECT_EQ(r.row("sines", "with-mapping")->loop.tracking_samples, 9999u);
}

TEST(Table2, SameSeedSameTable) {
  Table2Options o;
  o.triangle_s = 0.1;
  o.ramps_s = 0.05;
  o.sines_s = 0.1;
  const Table2Result a = pihyst::repro::table2(o), b = pihyst::repro::table2(o);
  ASSERT_EQ(a.rows.size(), b.rows.size());
  for (std::size_t i = 0; i < a.rows.size(); ++i) {
    EXPECT_EQ(a.rows[i].loop.rmse_um, b.rows[i].loop.rmse_um) << i;
    EXPECT_EQ(a.rows[i].loop.max_error_um, b.rows[i].loop.max_error_um) << i;
  }
  o.seed = 2;
  const Table2Result c = pihyst::repro::table2(o);
  EXPECT_NE(a.rows[1].loop.rmse_um, c.rows[1].loop.rmse_um);  // the seed reaches the plant's noise
}

TEST(Table2, RefusesBadOptionsNamingThem) {
  Table2Options o;
  o.play_thresholds.clear();
  for (int k = 0; k <= 128; ++k) o.play_thresholds.push_back(0.01 * k);  // one more than the loop takes
  try {
    (void)pihyst::repro::table2(o);
    ADD_FAILURE() << "129 plays accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()),
              "table2: 129 play thresholds and 3 dead zones: the loop takes 1 to 128 plays and 1 to 8 dead zones");
  }
  o = Table2Options{};
  o.play_thresholds = {0, 1, 1, 3};
  try {
    (void)pihyst::repro::table2(o);
    ADD_FAILURE() << "repeated threshold accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "table2.play_thresholds[2] = 1: must start at 0 and increase");
  }
  o = Table2Options{};
  o.identification_hz = {8.0};
  try {
    (void)pihyst::repro::table2(o);
    ADD_FAILURE() << "one speed accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "table2.identification_hz: 1 speed(s) given, the rate law needs at least two");
  }
}

}  // namespace
