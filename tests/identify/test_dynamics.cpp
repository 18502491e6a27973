// The linear dynamics' fit (math.md §7.4, identify/dynamics.hpp) on records made here: the
// resonance integrated by a reference of its own (RK4 with fine sub-steps on the ODE
// y'' = w^2 (s - y) - 2 zeta w y', the input held over each period), delayed, with
// Gaussian noise of the sensor's 0.02 um.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <pihyst/identify/dynamics.hpp>

namespace {

namespace id = pihyst::identify;
constexpr double kPi = 3.14159265358979323846;

std::vector<double> reference_response(const std::vector<double>& s, double f0, double zeta, double T) {
  const double w = 2 * kPi * f0;
  const int sub = 200;
  const double h = T / sub;
  std::vector<double> out;
  double y = s.empty() ? 0 : s[0], v = 0;
  for (double u : s) {
    auto acc = [&](double yy, double vv) { return w * w * (u - yy) - 2 * zeta * w * vv; };
    for (int i = 0; i < sub; ++i) {
      const double k1y = v, k1v = acc(y, v);
      const double k2y = v + h / 2 * k1v, k2v = acc(y + h / 2 * k1y, v + h / 2 * k1v);
      const double k3y = v + h / 2 * k2v, k3v = acc(y + h / 2 * k2y, v + h / 2 * k2v);
      const double k4y = v + h * k3v, k4v = acc(y + h * k3y, v + h * k3v);
      y += h / 6 * (k1y + 2 * k2y + 2 * k3y + k4y);
      v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
    }
    out.push_back(y);
  }
  return out;
}

// A record: s, and z = the response delayed by `delay` samples plus noise.
id::DynamicsRecord make_record(const std::vector<double>& s, double f0, double zeta, std::size_t delay, double T,
                               unsigned seed) {
  const std::vector<double> y = reference_response(s, f0, zeta, T);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.02);
  id::DynamicsRecord r;
  r.source = "made";
  r.z_static = s;
  for (std::size_t k = 0; k < s.size(); ++k) r.z.push_back((k >= delay ? y[k - delay] : s[0]) + noise(rng));
  return r;
}

// Steps of 1-3 um every 20 ms (0.4 s at 10 kHz): they excite every frequency.
std::vector<double> steps(unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> level(1.0, 10.0);
  std::vector<double> s;
  double v = 5.0;
  for (int k = 0; k < 4000; ++k) {
    if (k % 200 == 0) v = level(rng);
    s.push_back(v);
  }
  return s;
}

TEST(DynamicsFit, RecoversResonanceDampingAndDelayFromSteps) {
  const double T = 1e-4;
  for (unsigned seed = 1; seed <= 3; ++seed) {
    const auto rec = make_record(steps(seed), 400.0, 0.05, 2, T, seed);
    id::DynamicsOptions o;
    o.sample_period = T;
    const id::DynamicsFit f = id::fit_dynamics({rec}, o);
    EXPECT_NEAR(f.natural_frequency_hz, 400.0, 4.0) << "seed " << seed;  // 1 %
    EXPECT_NEAR(f.damping_ratio, 0.05, 0.005) << "seed " << seed;        // 10 %
    EXPECT_EQ(f.delay_samples, 2u) << "seed " << seed;
    EXPECT_NEAR(f.rms_residual_um, 0.02, 0.002) << "seed " << seed;  // the noise alone is left
    EXPECT_GT(f.rms_dynamic_um, 10 * f.rms_residual_um);
    EXPECT_LT(f.natural_frequency_se_hz, 4.0);
  }
}

// A 5 Hz sine: the resonance at 400 Hz barely moves the output; refused with the reason.
TEST(DynamicsFit, RefusesRecordsTooSlowToExciteTheResonance) {
  const double T = 1e-4;
  std::vector<double> s;
  for (int k = 0; k < 4000; ++k) s.push_back(5.0 + 2.0 * std::sin(2 * kPi * 5.0 * k * T));
  id::DynamicsOptions o;
  o.sample_period = T;
  try {
    (void)id::fit_dynamics({make_record(s, 400.0, 0.05, 1, T, 4)}, o);
    FAIL() << "a 5 Hz record was fitted";
  } catch (const id::FitError& e) {
    EXPECT_EQ(e.field(), "excitation") << e.what();
    EXPECT_NE(std::string(e.what()).find("too slow to excite the resonance"), std::string::npos) << e.what();
  }
}

// A damped resonance far above Nyquist (20 kHz, zeta 0.7, at 10 kHz sampling) on exciting steps:
// the fit runs to Nyquist (or finds nothing to fit) and refuses. (A lightly damped one above
// Nyquist aliases below it, math.md §7.4: the records cannot tell.)
TEST(DynamicsFit, RefusesAResonanceAtOrAboveNyquist) {
  const double T = 1e-4;
  id::DynamicsOptions o;
  o.sample_period = T;
  try {
    const auto f = id::fit_dynamics({make_record(steps(5), 20000.0, 0.7, 1, T, 5)}, o);
    FAIL() << "a resonance above Nyquist was fitted: " << f.natural_frequency_hz << " " << f.damping_ratio << " " << f.rms_residual_um << " " << f.rms_dynamic_um << " se " << f.natural_frequency_se_hz;
  } catch (const id::FitError& e) {
    const std::string w = e.what();
    EXPECT_TRUE(w.find("at Nyquist") != std::string::npos || w.find("too slow") != std::string::npos) << w;
    EXPECT_TRUE(e.field() == "natural_frequency_hz" || e.field() == "excitation") << w;
  }
}

TEST(DynamicsFit, RefusesTooFewSamplesAndNonFiniteValues) {
  id::DynamicsOptions o;
  id::DynamicsRecord r;
  r.z_static.assign(50, 1.0);
  r.z.assign(50, 1.0);
  EXPECT_THROW((void)id::fit_dynamics({r}, o), id::FitError);
  r.z_static.assign(500, 1.0);
  r.z.assign(500, 1.0);
  r.z[7] = std::nan("");
  EXPECT_THROW((void)id::fit_dynamics({r}, o), id::FitError);
}

}  // namespace
