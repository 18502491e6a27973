#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include <pihyst/model.hpp>
#include <pihyst/paper.hpp>
#include <pihyst/io/model_file.hpp>
#include <pihyst/runtime/plant_from_model.hpp>
#include <pihyst/runtime/sim_plant.hpp>

#include "allocation_counter.hpp"

using namespace pihyst::runtime;
using namespace pihyst::driver;

namespace {

constexpr double kPeriod = 1e-4;
constexpr std::int64_t kPeriodNs = 100000;

SimPlant make(SimPlantConfig c) {
  SimPlant p(std::move(c));
  p.configure(kPeriod);
  p.activate();
  return p;
}

SimPlantConfig quiet() {  // no noise, a fine sensor: the true position shows through
  SimPlantConfig c = SimPlantConfig::defaults();
  c.sensor_noise_um = 0.0;
  c.sensor_resolution_um = 1e-6;
  c.adc_bits = 24;
  return c;
}

TEST(SimPlant, DacQuantisesToSixteenBits) {
  SimPlant p = make(SimPlantConfig::defaults());
  const double lsb = 10.0 / 65535.0;  // 0-10 V over 2^16 - 1 steps
  for (double v : {0.0, 1e-5, 0.123456, 5.0, 7.77777, 9.99999, 10.0}) {
    ASSERT_EQ(p.write(Command{0, v}), IoStatus::ok);
    const double expected_code = std::nearbyint(v / lsb);
    EXPECT_EQ(p.dac_code(), static_cast<std::uint32_t>(expected_code)) << v;
    EXPECT_LE(std::fabs(p.dac_voltage() - v), lsb / 2 + 1e-12) << v;
  }
}

TEST(SimPlant, DacAndAmplifierRangeLimits) {
  SimPlantConfig c = SimPlantConfig::defaults();
  c.amplifier_max_v = 80.0;  // the amplifier saturates before the D/A does
  SimPlant p = make(c);
  EXPECT_DOUBLE_EQ(p.output_range().min_v, 0.0);
  EXPECT_DOUBLE_EQ(p.output_range().max_v, 8.0);  // what the loop may use: 80 V / 10
  Reading r;
  ASSERT_EQ(p.write(Command{0, 12.0}), IoStatus::ok);
  EXPECT_EQ(p.dac_code(), 65535u);
  ASSERT_EQ(p.read(kPeriodNs, r), IoStatus::ok);
  EXPECT_DOUBLE_EQ(p.amplifier_output_v(), 80.0);
  ASSERT_EQ(p.write(Command{0, 5.0}), IoStatus::ok);
  ASSERT_EQ(p.read(2 * kPeriodNs, r), IoStatus::ok);
  EXPECT_NEAR(p.amplifier_output_v(), 10.0 * 32768.0 * 10.0 / 65535.0, 1e-12);  // x10 of the quantised D/A
  ASSERT_EQ(p.write(Command{0, -3.0}), IoStatus::ok);
  EXPECT_EQ(p.dac_code(), 0u);
  ASSERT_EQ(p.write(Command{0, std::numeric_limits<double>::quiet_NaN()}), IoStatus::ok);
  EXPECT_EQ(p.dac_code(), 0u);  // NaN never reaches the D/A as anything but its minimum
}

// Rate law: S_0(v) = 0.4 - 2.003 v / 160 (from the header's construction), the paper's
// S for k >= 1 (math.md reference values), ill-conditioned at 8 Hz, not at 1 Hz.
TEST(SimPlant, DefaultRateLawIsIllConditionedAtEightHertzOnly) {
  const SimPlant p(SimPlantConfig::defaults());
  const std::vector<double> paper_s{-1.603, 0.5448, 4.9371, 1.6607, 2.4271, 2.6116,
                                    2.8399, 3.1621, 3.5136, 3.7312, 3.867,  3.4681};
  const std::vector<double> s160 = p.cumulative_weights_at(160.0);  // full-range 8 Hz: 2 x 10 V x 8 Hz
  ASSERT_EQ(s160.size(), paper_s.size());
  for (std::size_t k = 0; k < paper_s.size(); ++k) EXPECT_NEAR(s160[k], paper_s[k], 1e-4) << k;
  const std::vector<double> s20 = p.cumulative_weights_at(20.0);  // full-range 1 Hz
  EXPECT_NEAR(s20[0], 0.149625, 1e-12);
  for (std::size_t k = 0; k < s20.size(); ++k) EXPECT_GT(s20[k], 0.0) << k;
  for (std::size_t k = 1; k < s20.size(); ++k) EXPECT_NEAR(s20[k], s160[k], 1e-12) << k;
}

// With beta = 0 the plant is the Section III-D model: compare with the core PiModel
// over the paper's triangle path (D/A-quantised inputs).
TEST(SimPlant, RateIndependentPlantIsTheModel) {
  SimPlantConfig c = quiet();
  c.weight_alpha.assign(pihyst::paper::sec3d_weights.begin(), pihyst::paper::sec3d_weights.end());
  c.weight_beta.assign(12, 0.0);
  SimPlant p = make(c);
  pihyst::PiModel<double, 12, 3> model;
  ASSERT_FALSE(model.configure(pihyst::paper::sec3d_model()));
  const pihyst::paper::TrianglePath path{10.0, 1e-2, 4};
  double worst = 0;
  for (std::size_t i = 0; i < path.size(); ++i) {
    ASSERT_EQ(p.write(Command{0, path[i]}), IoStatus::ok);
    Reading r;
    ASSERT_EQ(p.read(static_cast<std::int64_t>(i) * kPeriodNs, r), IoStatus::ok);
    const double z = model.step(p.dac_voltage());
    worst = std::max(worst, std::fabs(p.true_position_um() - z));
  }
  EXPECT_LT(worst, 1e-12);
}

// The plant's rate law within its range (max_rate_v_per_s, math.md §5.7): beyond it the
// weights are those at the range's end (alpha + beta v_max, summed here); a motion slower
// than the range gives the unbounded plant's displacement exactly, a faster one does not.
TEST(SimPlantRateRange, WeightsSaturateBeyondTheStatedRate) {
  SimPlantConfig c = quiet();
  c.max_rate_v_per_s = 160.0;
  SimPlant bounded(c);
  const std::vector<double> at = bounded.cumulative_weights_at(1000.0);
  double acc = 0;
  for (std::size_t k = 0; k < c.weight_alpha.size(); ++k) {
    acc += c.weight_alpha[k] + c.weight_beta[k] * 160.0;
    EXPECT_NEAR(at[k], acc, 1e-12) << k;
  }
  auto run = [](SimPlantConfig cfg, double v_per_s) {
    SimPlant p = make(std::move(cfg));
    const pihyst::paper::TrianglePath path{10.0, v_per_s * kPeriod, 2};  // 0..10 V at v_per_s
    std::vector<double> z;
    for (std::size_t i = 0; i < path.size(); ++i) {
      EXPECT_EQ(p.write(Command{0, path[i]}), IoStatus::ok);
      Reading r;
      EXPECT_EQ(p.read(static_cast<std::int64_t>(i) * kPeriodNs, r), IoStatus::ok);
      z.push_back(p.true_position_um());
    }
    return z;
  };
  SimPlantConfig unbounded = quiet();
  EXPECT_EQ(run(c, 80.0), run(unbounded, 80.0));  // within the range
  const auto fast = run(c, 600.0), fast_unbounded = run(unbounded, 600.0);
  double diff = 0;
  for (std::size_t i = 0; i < fast.size(); ++i) {
    ASSERT_TRUE(std::isfinite(fast[i]));
    diff = std::max(diff, std::fabs(fast[i] - fast_unbounded[i]));
  }
  EXPECT_GT(diff, 0.1);
}

TEST(SimPlantRateRange, BadMaxRateIsRefused) {
  for (double bad : {0.0, -5.0, std::nan("")}) {
    SimPlantConfig c = SimPlantConfig::defaults();
    c.max_rate_v_per_s = bad;
    try {
      c.validate();
      ADD_FAILURE() << bad << " accepted";
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("backend.sim.max_rate_v_per_s"), std::string::npos) << e.what();
    }
  }
}

TEST(SimPlant, InterferometerResolutionAndAdc) {
  SimPlantConfig c = SimPlantConfig::defaults();
  c.sensor_noise_um = 0.0;
  SimPlant p = make(c);
  const double adc_lsb = 30.0 / 65535.0;  // -5..25 um over 16 bits
  for (int i = 0; i < 2000; ++i) {
    ASSERT_EQ(p.write(Command{0, 5.0 + 4.0 * std::sin(i * 0.01)}), IoStatus::ok);
    Reading r;
    ASSERT_EQ(p.read(i * kPeriodNs, r), IoStatus::ok);
    // the interferometer rounds to 0.08 um, the A/D then to its own step
    EXPECT_LE(std::fabs(r.position_um - p.true_position_um()), 0.04 + adc_lsb / 2 + 1e-12);
    const double steps = r.position_um / 0.08;
    EXPECT_LE(std::fabs(steps - std::nearbyint(steps)) * 0.08, adc_lsb / 2 + 1e-12);
  }
}

TEST(SimPlant, SensorNoiseHasTheConfiguredDeviation) {
  SimPlantConfig c = quiet();
  c.sensor_noise_um = 0.05;
  SimPlant p = make(c);
  ASSERT_EQ(p.write(Command{0, 5.0}), IoStatus::ok);
  double sum = 0, sum2 = 0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    Reading r;
    ASSERT_EQ(p.read(i * kPeriodNs, r), IoStatus::ok);
    const double e = r.position_um - p.true_position_um();
    sum += e;
    sum2 += e * e;
  }
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(sd, 0.05, 0.05 * 0.05);        // 5 % (the estimate's sd is 0.5 %)
  EXPECT_NEAR(mean, 0.0, 5 * 0.05 / std::sqrt(n));
}

std::vector<double> run_readings(std::uint64_t seed) {
  SimPlantConfig c = SimPlantConfig::defaults();
  c.seed = seed;
  SimPlant p = make(c);
  std::vector<double> out;
  for (int i = 0; i < 500; ++i) {
    (void)p.write(Command{0, 5.0 + 4.0 * std::sin(i * 0.05)});
    Reading r;
    (void)p.read(i * kPeriodNs, r);
    out.push_back(r.position_um);
  }
  return out;
}

TEST(SimPlant, DeterministicPerSeed) {
  EXPECT_EQ(run_readings(7), run_readings(7));
  EXPECT_NE(run_readings(7), run_readings(8));
}

// Second order, zeta = 0.3: a step overshoots by exp(-pi zeta / sqrt(1 - zeta^2)) = 37.2 %.
TEST(SimPlant, SecondOrderStepOvershoot) {
  SimPlantConfig c = quiet();
  c.dynamics = true;
  c.natural_frequency_hz = 1000.0;
  c.damping_ratio = 0.3;
  c.weight_beta.assign(12, 0.0);
  c.velocity_filter_s = 0.0;
  SimPlant p = make(c);
  (void)p.write(Command{0, 3.0});
  double peak = 0, last = 0;
  for (int i = 0; i < 400; ++i) {  // 40 ms, 40 natural periods
    Reading r;
    (void)p.read(i * kPeriodNs, r);
    peak = std::max(peak, p.true_position_um());
    last = p.true_position_um();
  }
  pihyst::PiModel<double, 12, 3> model;
  pihyst::ModelParams<double> mp = pihyst::paper::sec3d_model();
  std::vector<double> w(c.weight_alpha);
  mp.play_weights = w;
  ASSERT_FALSE(model.configure(mp));
  const double z_static = model.step(p.dac_voltage());
  EXPECT_NEAR(last, z_static, 1e-6 * std::fabs(z_static));
  const double overshoot = (peak - z_static) / z_static;
  // sampled at 10 kHz (10 samples per period): the sampled peak is within 3 % of it
  EXPECT_NEAR(overshoot, std::exp(-M_PI * 0.3 / std::sqrt(1 - 0.09)), 0.03 * 0.372);
}

SimPlantConfig with_fault(FaultKind k, double late_by = 0.0) {
  SimPlantConfig c = SimPlantConfig::defaults();
  c.fault.kind = k;
  c.fault.start_s = 10 * kPeriod;
  c.fault.duration_s = 5 * kPeriod;
  c.fault.late_by_s = late_by;
  return c;
}

TEST(SimPlantFault, SensorDropout) {
  SimPlant p = make(with_fault(FaultKind::sensor_dropout));
  for (int i = 0; i < 30; ++i) {
    Reading r;
    const IoStatus s = p.read(i * kPeriodNs, r);
    const std::uint64_t step = p.steps();  // read i is plant step i + 1
    const bool in = step >= 10 && step < 15;
    EXPECT_EQ(s, in ? IoStatus::no_data : IoStatus::ok) << i;
  }
}

// A repeating window: steps [10, 15), [30, 35), [50, 55), ...
TEST(SimPlantFault, PeriodicWindowRepeats) {
  SimPlantConfig c = with_fault(FaultKind::sensor_dropout);
  c.fault.period_s = 20 * kPeriod;
  SimPlant p = make(c);
  int faulted = 0;
  for (int i = 0; i < 100; ++i) {
    Reading r;
    const IoStatus s = p.read(i * kPeriodNs, r);
    const std::uint64_t step = p.steps();
    const bool in = step >= 10 && (step - 10) % 20 < 5;
    EXPECT_EQ(s, in ? IoStatus::no_data : IoStatus::ok) << i;
    faulted += in;
  }
  EXPECT_EQ(faulted, 5 * 5);  // windows at steps 10, 30, 50, 70 and 90, 5 steps each
}

TEST(SimPlantFault, NanReading) {
  SimPlant p = make(with_fault(FaultKind::nan_reading));
  for (int i = 0; i < 30; ++i) {
    Reading r;
    ASSERT_EQ(p.read(i * kPeriodNs, r), IoStatus::ok);
    const bool in = p.steps() >= 10 && p.steps() < 15;
    EXPECT_EQ(std::isnan(r.position_um), in) << i;
  }
}

TEST(SimPlantFault, StuckDacReportsReadbackMismatch) {
  SimPlant p = make(with_fault(FaultKind::stuck_dac));
  (void)p.write(Command{0, 2.0});
  const std::uint32_t before = p.code_for(2.0);
  for (int i = 0; i < 30; ++i) {
    Reading r;
    (void)p.read(i * kPeriodNs, r);
    const bool in = p.steps() >= 10 && p.steps() < 15;
    const double v = 2.0 + 0.1 * (i + 1);
    const IoStatus s = p.write(Command{0, v});
    if (in) {
      EXPECT_EQ(s, IoStatus::readback_mismatch) << i;
      EXPECT_EQ(p.dac_code(), p.code_for(2.0 + 0.1 * 9)) << i;  // the code written before the fault
    } else {
      EXPECT_EQ(s, IoStatus::ok) << i;
      EXPECT_EQ(p.dac_code(), p.code_for(v)) << i;
    }
  }
  (void)before;
  ASSERT_EQ(p.disable_output(), IoStatus::ok);
  Reading r;
  (void)p.read(31 * kPeriodNs, r);
  EXPECT_EQ(p.amplifier_output_v(), 0.0);
}

TEST(SimPlantFault, LateSamplesCarryTheirAge) {
  SimPlantConfig c = with_fault(FaultKind::late_samples, 3 * kPeriod);
  c.sensor_noise_um = 0;
  c.sensor_resolution_um = 1e-6;
  c.adc_bits = 24;
  SimPlant p = make(c);
  std::vector<double> truth;
  for (int i = 0; i < 30; ++i) {
    (void)p.write(Command{0, 1.0 + 0.2 * i});
    Reading r;
    ASSERT_EQ(p.read(i * kPeriodNs, r), IoStatus::ok);
    truth.push_back(p.true_position_um());
    const bool in = p.steps() >= 10 && p.steps() < 15;
    if (in) {
      EXPECT_EQ(r.t_ns, i * kPeriodNs - 3 * kPeriodNs) << i;
      EXPECT_NEAR(r.position_um, truth[static_cast<std::size_t>(i - 3)], 1e-5) << i;
    } else {
      EXPECT_EQ(r.t_ns, i * kPeriodNs) << i;
      EXPECT_NEAR(r.position_um, truth.back(), 1e-5) << i;
    }
  }
}

TEST(SimPlantFault, DriverError) {
  SimPlant p = make(with_fault(FaultKind::driver_error));
  for (int i = 0; i < 30; ++i) {
    Reading r;
    const IoStatus s = p.read(i * kPeriodNs, r);
    const bool in = p.steps() >= 10 && p.steps() < 15;
    EXPECT_EQ(s, in ? IoStatus::error : IoStatus::ok) << i;
    EXPECT_EQ(p.write(Command{0, 1.0}), in ? IoStatus::error : IoStatus::ok) << i;
  }
}

TEST(SimPlant, NotActiveBeforeActivate) {
  SimPlant p(SimPlantConfig::defaults());
  Reading r;
  EXPECT_EQ(p.read(0, r), IoStatus::not_active);
  EXPECT_EQ(p.write(Command{0, 1.0}), IoStatus::not_active);
  EXPECT_THROW(p.activate(), DriverError);
}

TEST(SimPlant, BadConfigNamesTheField) {
  struct Case {
    void (*mutate)(SimPlantConfig&);
    const char* message;
  };
  const Case cases[] = {
      {[](SimPlantConfig& c) { c.dac_bits = 1; }, "backend.sim.dac_bits = 1: must be an integer in [2, 24]"},
      {[](SimPlantConfig& c) { c.dac_max_v = -1; }, "backend.sim.dac_max_v = -1: must be finite and > dac_min_v"},
      {[](SimPlantConfig& c) { c.amplifier_gain = 0; }, "backend.sim.amplifier_gain = 0: must be a finite number > 0"},
      {[](SimPlantConfig& c) { c.weight_beta.pop_back(); },
       "backend.sim.weight_beta: has 11 elements, expected 12 (one per play threshold)"},
      {[](SimPlantConfig& c) { c.play_thresholds[3] = 0.05; },
       "backend.sim.play_thresholds[3] = 0.05: thresholds must be strictly increasing"},
      {[](SimPlantConfig& c) { c.sensor_resolution_um = 0; },
       "backend.sim.sensor_resolution_um = 0: must be a finite number > 0"},
      {[](SimPlantConfig& c) { c.fault.duration_s = -1; },
       "backend.sim.fault.duration_s = -1: must be finite and >= 0 (0: until the end)"},
  };
  for (const Case& k : cases) {
    SimPlantConfig c = SimPlantConfig::defaults();
    k.mutate(c);
    try {
      SimPlant p(c);
      ADD_FAILURE() << "accepted: " << k.message;
    } catch (const ConfigError& e) {
      EXPECT_EQ(std::string(e.what()), k.message);
    }
  }
}

}  // namespace

namespace {

// A ramp of D/A voltages; the readings of the delayed plant are the undelayed plant's
// readings n periods later (same seed-free, noise-free sensor: equal to 1e-6 um).
TEST(SimPlant, SensorDelayShiftsReadingsByWholePeriods) {
  SimPlantConfig c = quiet();
  SimPlant now = make(c);
  c.sensor_delay_samples = 1;
  SimPlant late = make(c);
  std::vector<double> a, b;
  for (int k = 0; k < 300; ++k) {
    const double v = 0.03 * k;
    Reading r1, r2;
    ASSERT_EQ(now.write(Command{0, v}), IoStatus::ok);
    ASSERT_EQ(late.write(Command{0, v}), IoStatus::ok);
    ASSERT_EQ(now.read((k + 1) * kPeriodNs, r1), IoStatus::ok);
    ASSERT_EQ(late.read((k + 1) * kPeriodNs, r2), IoStatus::ok);
    a.push_back(r1.position_um);
    b.push_back(r2.position_um);
    EXPECT_DOUBLE_EQ(late.true_position_um(), now.true_position_um());  // only the sensor lags
  }
  for (std::size_t k = 1; k < a.size(); ++k) EXPECT_NEAR(b[k], a[k - 1], 2e-6) << k;  // two A/D quanta
}

TEST(SimPlant, LoadDisturbanceIsAStepAtItsStartTime) {
  SimPlantConfig c = quiet();
  SimPlant ref = make(c);
  c.disturbance = {true, 0.01, 2.5};  // at sample 100
  SimPlant p = make(c);
  for (int k = 1; k <= 200; ++k) {
    Reading r1, r2;
    ASSERT_EQ(ref.write(Command{0, 4.0}), IoStatus::ok);
    ASSERT_EQ(p.write(Command{0, 4.0}), IoStatus::ok);
    ASSERT_EQ(ref.read(k * kPeriodNs, r1), IoStatus::ok);
    ASSERT_EQ(p.read(k * kPeriodNs, r2), IoStatus::ok);
    EXPECT_DOUBLE_EQ(p.true_position_um() - ref.true_position_um(), k > 100 ? 2.5 : 0.0) << k;
  }
}

TEST(SimPlant, RefusesABadDelayOrDisturbanceNamingTheField) {
  SimPlantConfig c = SimPlantConfig::defaults();
  c.sensor_delay_samples = 9;
  try {
    c.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "backend.sim.sensor_delay_samples");
    EXPECT_EQ(e.value(), "9");
  }
  c.sensor_delay_samples = 0;
  c.disturbance.step_um = std::numeric_limits<double>::infinity();
  EXPECT_THROW(c.validate(), ConfigError);
}

// Plant creep (math.md §8.6). A static plant (beta = 0) so that the quasi-static
// displacement is constant after the step and only the creep moves it.
SimPlantConfig static_quiet() {
  SimPlantConfig c = quiet();
  c.weight_beta.assign(c.weight_beta.size(), 0.0);
  return c;
}

TEST(SimPlant, CreepStepResponseIsTheSumOfExponentialsAndFollowsTheLogLaw) {
  SimPlantConfig c = static_quiet();
  SimPlant ref = make(c);
  c.creep.enabled = true;  // defaults: 1 %/decade over 1 ms .. 1000 s, 4 per decade
  SimPlant p = make(c);
  // The spectrum as math.md §8.6 states it, recomputed here: tau_i = e^gamma 1e-3 10^(i/4),
  // i = 0..24, weights 0.01/4 (half at the ends).
  const double a = 0.01, gamma = 0.5772156649015329;
  std::vector<double> tau, w;
  for (int i = 0; i <= 24; ++i) {
    tau.push_back(std::exp(gamma) * 1e-3 * std::pow(10.0, i / 4.0));
    w.push_back(i == 0 || i == 24 ? a / 8 : a / 4);
  }
  auto closed_form = [&](double t) {
    double s = 0;
    for (std::size_t i = 0; i < tau.size(); ++i) s -= w[i] * std::expm1(-t / tau[i]);
    return s;
  };
  // Over [10 ms, 100 s] the closed form is within 0.0247 a of a log10(t / 1 ms) (a numpy
  // evaluation on 2000 log-spaced points; the error is the spectrum's truncation at the
  // band's ends): 0.03 a is asserted.
  const double log_law_tol = 0.03 * a;
  double worst_law = 0, worst_exact = 0;
  const long n_max = 1000000;  // 100 s at 10 kHz
  long next_check = 100;       // 10 ms
  for (long k = 1; k <= n_max; ++k) {
    Reading r1, r2;
    ASSERT_EQ(ref.write(Command{0, 6.0}), IoStatus::ok);
    ASSERT_EQ(p.write(Command{0, 6.0}), IoStatus::ok);
    ASSERT_EQ(ref.read(k * kPeriodNs, r1), IoStatus::ok);
    ASSERT_EQ(p.read(k * kPeriodNs, r2), IoStatus::ok);
    if (k == next_check) {
      const double t = static_cast<double>(k) * kPeriod, z0 = ref.true_position_um();
      ASSERT_GT(z0, 5.0);
      const double creep = p.true_position_um() / z0 - 1.0;
      worst_exact = std::max(worst_exact, std::fabs(creep - closed_form(t)));
      worst_law = std::max(worst_law, std::fabs(creep - a * std::log10(t / 1e-3)));
      next_check = std::max(next_check + 1, static_cast<long>(static_cast<double>(next_check) * 1.1));
    }
  }
  // the discrete update is exact for a held input (math.md §8.1): round-off only
  EXPECT_LT(worst_exact, 1e-12);
  EXPECT_LT(worst_law, log_law_tol);
  // at 100 s: five decades after 1 ms, 5 % of the step
  EXPECT_NEAR(p.true_position_um() / ref.true_position_um() - 1.0, 5 * a, log_law_tol);
}

TEST(SimPlant, CreepOffIsTodaysPlantAndOnAllocatesNothingPerSample) {
  SimPlantConfig c = SimPlantConfig::defaults();
  SimPlant off = make(c);
  SimPlantConfig def = c;
  def.creep.percent_per_decade = 5.0;  // not enabled: no effect
  SimPlant also_off = make(def);
  c.creep.enabled = true;
  SimPlant on = make(c);
  const long before = pihyst::test::g_allocations.load();
  bool differs = false;
  for (int k = 1; k <= 2000; ++k) {
    const double v = 5.0 + 4.0 * std::sin(k * 0.005);
    Reading r1, r2, r3;
    ASSERT_EQ(off.write(Command{0, v}), IoStatus::ok);
    ASSERT_EQ(also_off.write(Command{0, v}), IoStatus::ok);
    ASSERT_EQ(on.write(Command{0, v}), IoStatus::ok);
    ASSERT_EQ(off.read(k * kPeriodNs, r1), IoStatus::ok);
    ASSERT_EQ(also_off.read(k * kPeriodNs, r2), IoStatus::ok);
    ASSERT_EQ(on.read(k * kPeriodNs, r3), IoStatus::ok);
    ASSERT_EQ(r1.position_um, r2.position_um) << k;
    differs = differs || on.true_position_um() != off.true_position_um();
  }
  EXPECT_EQ(pihyst::test::g_allocations.load(), before);
  EXPECT_TRUE(differs);
}

TEST(SimPlant, RefusesBadCreepNamingTheField) {
  struct Row {
    void (*set)(PlantCreepConfig&);
    const char* field;
    const char* value;
  };
  const Row rows[] = {
      {[](PlantCreepConfig& k) { k.percent_per_decade = std::nan(""); }, "backend.sim.creep.percent_per_decade", "nan"},
      {[](PlantCreepConfig& k) { k.percent_per_decade = -1; }, "backend.sim.creep.percent_per_decade", "-1"},
      {[](PlantCreepConfig& k) { k.percent_per_decade = 11; }, "backend.sim.creep.percent_per_decade", "11"},
      {[](PlantCreepConfig& k) { k.min_time_s = 0; }, "backend.sim.creep.min_time_s", "0"},
      {[](PlantCreepConfig& k) { k.max_time_s = 5e-3; }, "backend.sim.creep.max_time_s", "0.005"},
      {[](PlantCreepConfig& k) { k.max_time_s = std::numeric_limits<double>::infinity(); }, "backend.sim.creep.max_time_s", "inf"},
      {[](PlantCreepConfig& k) { k.max_time_s = 1e7; }, "backend.sim.creep.max_time_s", "10000000"},
      {[](PlantCreepConfig& k) { k.per_decade = 0; }, "backend.sim.creep.per_decade", "0"},
  };
  for (const Row& row : rows) {
    SimPlantConfig c = SimPlantConfig::defaults();
    c.creep.enabled = true;
    row.set(c.creep);
    try {
      c.validate();
      ADD_FAILURE() << row.field;
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.field(), row.field);
      EXPECT_EQ(e.value(), row.value);
    }
  }
}

// A model file's actuator, offset and creep in the plant (plant_from_model.hpp). Plays
// r = {0, 1}, w = {2, 1}; one creep operator r = 0, tau = 10 ms, u = 0.5; identity dead zone;
// input 0..5 V; the sensor reads -100 um where the model's output is 0.
constexpr const char* kOffsetCreepModel =
    "[play]\nthresholds = [0, 1]\nweights = [2, 1]\n"
    "[dead_zone]\nthresholds = [0]\nweights = [1]\n"
    "[input]\nmin = 0\nmax = 5\n"
    "[output]\noffset = -100\n"
    "[creep]\nthresholds = [0]\ntime_constants = [0.01]\nweights = [0.5]\n";

TEST(PlantFromModel, IsTheModelWithItsOffsetAndCreep) {
  SimPlantConfig c = quiet();
  apply_model(c, pihyst::io::parse_model(kOffsetCreepModel, "m.toml"), "model");
  // the D/A and the amplifier (gain 10 kept) span the input range
  EXPECT_EQ(c.dac_min_v, 0.0);
  EXPECT_EQ(c.dac_max_v, 5.0);
  EXPECT_EQ(c.amplifier_min_v, 0.0);
  EXPECT_EQ(c.amplifier_max_v, 50.0);
  // the sensor: H's major loop 0..14 (2*5 + 1*4) plus K's interval 0.5*[0, 5], widened by
  // half the 16.5 um span on each side, offset by -100 (by hand)
  EXPECT_NEAR(c.sensor_min_um, -108.25, 1e-12);
  EXPECT_NEAR(c.sensor_max_um, -75.25, 1e-12);
  c.dac_bits = 24;  // a fine D/A, so that x = 2 is applied within 3e-7 V
  SimPlant p = make(c);
  Reading r;
  ASSERT_EQ(p.write(Command{0, 0.0}), IoStatus::ok);  // sample 0 at rest at 0
  ASSERT_EQ(p.read(kPeriodNs, r), IoStatus::ok);
  EXPECT_NEAR(r.position_um, -100.0, 1e-5);
  // A step to X = 2 V from sample 1: H = 2*2 + 1*(2 - 1) = 5, and the creep state
  // c_k = X (1 - e^(-(k-1) T / tau)) (math.md §8.1: c_k sees x up to k - 1).
  const double X = 2.0, T = kPeriod, tau = 0.01, u = 0.5;
  for (int k = 1; k <= 300; ++k) {
    ASSERT_EQ(p.write(Command{k * kPeriodNs, X}), IoStatus::ok);
    ASSERT_EQ(p.read((k + 1) * kPeriodNs, r), IoStatus::ok);
    const double expected = -100.0 + 5.0 + u * X * (1.0 - std::exp(-(k - 1) * T / tau));
    ASSERT_NEAR(r.position_um, expected, 1e-5) << "sample " << k;  // A/D step 33 um / 2^24 = 2e-6 um
    ASSERT_NEAR(p.true_position_um(), expected, 1e-6) << "sample " << k;
  }
  EXPECT_EQ(r.flags, reading_ok);
}

TEST(PlantFromModel, RefusesWhatThePlantCannotBe) {
  const std::string rate_model =
      "[play]\nthresholds = [0, 1]\nweights = [2, 1]\nrate_slopes = [0.01, 0]\n"
      "[dead_zone]\nthresholds = [0]\nweights = [1]\n[input]\nmin = 0\nmax = 5\n"
      "[rate]\nsource = \"desired_output\"\nsample_period = 1e-4\n";
  SimPlantConfig c = SimPlantConfig::defaults();
  try {
    apply_model(c, pihyst::io::parse_model(rate_model, "m.toml"), "backend.sim.model_file");
    ADD_FAILURE() << "accepted a rate law on the desired output's rate";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "backend.sim.model_file");
    EXPECT_NE(std::string(e.what()).find("rate.source = \"input\""), std::string::npos) << e.what();
  }
  // on the input's rate, the slopes are the plant's beta and the filter its velocity filter
  std::string on_input = rate_model;
  on_input.replace(on_input.find("desired_output"), 14, "input");
  on_input += "time_constant = 0.003\n";
  apply_model(c, pihyst::io::parse_model(on_input, "m.toml"), "backend.sim.model_file");
  EXPECT_EQ(c.weight_beta, (std::vector<double>{0.01, 0.0}));
  EXPECT_EQ(c.velocity_filter_s, 0.003);
  // the model's creep and the plant's log law at once
  SimPlantConfig both = SimPlantConfig::defaults();
  both.creep.enabled = true;
  EXPECT_THROW(apply_model(both, pihyst::io::parse_model(kOffsetCreepModel, "m.toml"), "model"), ConfigError);
  SimPlantConfig later = SimPlantConfig::defaults();
  apply_model(later, pihyst::io::parse_model(kOffsetCreepModel, "m.toml"), "model");
  later.creep.enabled = true;  // switched on after the model: validate() refuses it
  try {
    later.validate();
    ADD_FAILURE() << "accepted two creeps";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "backend.sim.creep.enabled");
  }
  SimPlantConfig bad = SimPlantConfig::defaults();
  bad.model_creep_thresholds = {0.0};
  bad.model_creep_time_constants = {-1.0};
  bad.model_creep_weights = {0.5};
  try {
    bad.validate();
    ADD_FAILURE() << "accepted a negative time constant";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "backend.sim.model_creep.time_constants");
    EXPECT_EQ(e.index(), 0u);
  }
}

}  // namespace
