// The feedback building blocks (include/pihyst/control): PID, notch biquad, low-pass, ILC.
// Expected numbers are closed forms written out here (hand sums, geometric series, the
// analog prototype's transfer function), never values read back from the code under test.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <complex>
#include <vector>

#include "allocation_counter.hpp"
#include "pihyst/control/biquad.hpp"
#include "pihyst/control/ilc.hpp"
#include "pihyst/control/low_pass.hpp"
#include "pihyst/control/pid.hpp"

namespace {

using pihyst::Errc;
using pihyst::test::g_allocations;
using namespace pihyst::control;
constexpr double kPi = 3.14159265358979323846;

PidOptions<double> pid_opts(double kp, double ki, double kd, double dt) {
  PidOptions<double> o;
  o.kp = kp;
  o.ki = ki;
  o.kd = kd;
  o.sample_period_s = dt;
  return o;
}

TEST(Pid, StepResponseOfPiByHand) {
  // r = 1, y = 0 held: u_k = kp + ki T k (the integral of e = 1 up to the previous sample).
  Pid<double> pid;
  ASSERT_FALSE(pid.configure(pid_opts(2.0, 10.0, 0.0, 0.01)));
  for (int k = 0; k < 20; ++k) EXPECT_NEAR(pid.step(1.0, 0.0, true), 2.0 + 0.1 * k, 1e-12) << k;
}

TEST(Pid, DerivativeOnMeasurementIsAFilteredDifference) {
  // y_k = 0.1 k (r = 0, kp = ki = 0): D_k = a D_(k-1) - c with a = Tf/(Tf+T), c = kd 0.1/(Tf+T),
  // D_0 = 0 (no history), so D_k = -c (1 - a^k)/(1 - a), tending to -kd dy/dt = -5.
  PidOptions<double> o = pid_opts(0.0, 0.0, 0.5, 0.01);
  o.derivative_filter_s = 0.02;
  Pid<double> pid;
  ASSERT_FALSE(pid.configure(o));
  const double a = 0.02 / 0.03, c = 0.5 * 0.1 / 0.03;
  for (int k = 0; k < 60; ++k) {
    const double expected = -c * (1 - std::pow(a, k)) / (1 - a);
    EXPECT_NEAR(pid.step(0.0, 0.1 * k, true), expected, 1e-12) << k;
  }
  EXPECT_NEAR(pid.output(), -5.0, 1e-9);
}

TEST(Pid, NoDerivativeKickOnASetPointStep) {
  PidOptions<double> o = pid_opts(1.0, 0.0, 1.0, 0.001);
  o.setpoint_weight = 0.5;
  Pid<double> pid;
  ASSERT_FALSE(pid.configure(o));
  (void)pid.step(0.0, 0.0, true);
  // the set-point jumps to 2 with y still 0: P = kp (b r - y) = 1, D stays 0
  EXPECT_DOUBLE_EQ(pid.step(2.0, 0.0, true), 1.0);
}

TEST(Pid, InvalidReadingNeverReachesTheIntegrator) {
  Pid<double> pid;
  ASSERT_FALSE(pid.configure(pid_opts(0.0, 100.0, 0.0, 0.01)));
  (void)pid.step(1.0, 0.0, true);  // integral 1 after this sample
  const double i = pid.integrator();
  EXPECT_NEAR(i, 1.0, 1e-12);
  for (int k = 0; k < 10; ++k) {
    EXPECT_EQ(pid.step(1.0, 1e9, false), pid.output());
    EXPECT_EQ(pid.step(1.0, std::nan(""), true), pid.output());
  }
  EXPECT_EQ(pid.integrator(), i);
}

TEST(Pid, ConditionalIntegrationStopsOnlyInTheSaturatedDirection) {
  Pid<double> pid;
  ASSERT_FALSE(pid.configure(pid_opts(0.0, 100.0, 0.0, 0.01)));
  for (int k = 0; k < 5; ++k) (void)pid.step(1.0, 0.0, true, Saturation::high);  // e > 0 pushes high: frozen
  EXPECT_EQ(pid.integrator(), 0.0);
  (void)pid.step(0.0, 1.0, true, Saturation::high);  // e < 0 unwinds: integrates
  EXPECT_NEAR(pid.integrator(), -1.0, 1e-12);
  (void)pid.step(0.0, 1.0, true, Saturation::low);  // now frozen
  EXPECT_NEAR(pid.integrator(), -1.0, 1e-12);
}

TEST(Pid, BackCalculationBleedsTheIntegratorAtTheLimit) {
  // u saturates at 1: I_(k+1) = I_k + ki T e + kt T (1 - (P + I_k)); with kp = 0, e = 1,
  // ki T = 1, kt T = 0.5 the fixed point is I = 1 + 2 = 3 (a geometric approach by hand).
  PidOptions<double> o = pid_opts(0.0, 100.0, 0.0, 0.01);
  o.output_max = 1.0;
  o.back_calculation = 50.0;
  Pid<double> pid;
  ASSERT_FALSE(pid.configure(o));
  double i = 0;
  for (int k = 0; k < 40; ++k) {
    const double u = pid.step(1.0, 0.0, true);
    EXPECT_EQ(u, std::min(1.0, i));
    i = i + 1.0 + 0.5 * (std::min(1.0, i) - i);
    EXPECT_NEAR(pid.integrator(), i, 1e-12) << k;
  }
  EXPECT_NEAR(pid.integrator(), 3.0, 1e-6);
}

TEST(Pid, PresetIsBumpless) {
  PidOptions<double> o = pid_opts(3.0, 50.0, 0.2, 0.001);
  o.derivative_filter_s = 0.001;
  Pid<double> pid;
  ASSERT_FALSE(pid.configure(o));
  pid.preset(0.7, 2.0, 1.5);
  // same r and y: P unchanged, D = 0 (y did not move), I = 0.7 - P: output 0.7 again (+ ki T e on I after)
  EXPECT_NEAR(pid.step(2.0, 1.5, true), 0.7, 1e-12);
}

TEST(Pid, RefusesNegativeOrNonFiniteGainsNamingTheField) {
  Pid<double> pid;
  PidOptions<double> o = pid_opts(-1.0, 0.0, 0.0, 0.001);
  auto e = pid.configure(o);
  EXPECT_EQ(e.code, Errc::bad_gain);
  EXPECT_STREQ(e.field, "pid.kp");
  EXPECT_EQ(e.value, -1.0);
  o.kp = 1;
  o.ki = std::numeric_limits<double>::infinity();
  EXPECT_STREQ(pid.configure(o).field, "pid.ki");
  o.ki = 0;
  o.kd = std::nan("");
  EXPECT_STREQ(pid.configure(o).field, "pid.kd");
  o.kd = 0;
  o.setpoint_weight = 1.5;
  EXPECT_STREQ(pid.configure(o).field, "pid.setpoint_weight");
  o.setpoint_weight = 1;
  o.output_min = 1;
  o.output_max = 1;
  EXPECT_STREQ(pid.configure(o).field, "pid.output_max");
}

// The analog prototype of the notch at the pre-warped frequency (written out here).
std::complex<double> notch_analog(double f0, double depth_db, double width, double fs, double f) {
  const double w0 = 2 * fs * std::tan(kPi * f0 / fs);
  const double omega = 2 * fs * std::tan(kPi * f / fs);  // where the bilinear map sends f
  const double zp = width / (2 * f0), zz = zp * std::pow(10.0, -depth_db / 20);
  const std::complex<double> s(0, omega);
  return (s * s + 2 * zz * w0 * s + w0 * w0) / (s * s + 2 * zp * w0 * s + w0 * w0);
}

TEST(Notch, FrequencyResponseIsTheAnalogPrototypeAtThePreWarpedFrequency) {
  const double fs = 10000, f0 = 1000, depth = 30, width = 200;
  BiquadCoefficients<double> c;
  ASSERT_FALSE(design_notch<double>({f0, depth, width}, fs, c));
  for (double f : {0.0, 10.0, 300.0, 900.0, 1000.0, 1100.0, 2500.0, 4900.0}) {
    const std::complex<double> z1 = std::polar(1.0, -2 * kPi * f / fs);  // z^-1
    const std::complex<double> h = (c.b0 + c.b1 * z1 + c.b2 * z1 * z1) / (1.0 + c.a1 * z1 + c.a2 * z1 * z1);
    const std::complex<double> ha = notch_analog(f0, depth, width, fs, f);
    EXPECT_NEAR(std::abs(h - ha), 0.0, 1e-12) << f;  // double round-off on O(1) values
  }
}

TEST(Notch, SimulatedSineAtTheCentreIsAttenuatedByTheDepth) {
  // Steady state of the filter on sin(2 pi f0 t): amplitude 10^(-30/20) = 0.031623.
  const double fs = 10000, f0 = 1000;
  BiquadCoefficients<double> c;
  ASSERT_FALSE(design_notch<double>({f0, 30.0, 200.0}, fs, c));
  Biquad<double> q;
  q.set(c);
  // amplitude by projection on sin and cos over whole periods, after the transient (time
  // constant 1/(pi width) = 1.6 ms = 16 samples) has decayed for 20000 samples
  double s_sum = 0, c_sum = 0;
  const int start = 20000, n = 20000;  // n: 2000 periods of f0
  for (int k = 0; k < start + n; ++k) {
    const double ph = 2 * kPi * f0 * k / fs;
    const double y = q.step(std::sin(ph));
    if (k >= start) {
      s_sum += y * std::sin(ph);
      c_sum += y * std::cos(ph);
    }
  }
  const double amplitude = 2.0 / n * std::hypot(s_sum, c_sum);
  EXPECT_NEAR(amplitude, std::pow(10.0, -1.5), 1e-9);  // projection is exact over whole periods
}

TEST(Notch, RefusedAtOrAboveNyquist) {
  BiquadCoefficients<double> c;
  auto e = design_notch<double>({5000.0, 20.0, 100.0}, 10000.0, c);
  EXPECT_EQ(e.code, Errc::not_below_nyquist);
  EXPECT_STREQ(e.field, "notch.frequency_hz");
  EXPECT_EQ(e.value, 5000.0);
  EXPECT_EQ(design_notch<double>({7000.0, 20.0, 100.0}, 10000.0, c).code, Errc::not_below_nyquist);
  EXPECT_STREQ(design_notch<double>({1000.0, -3.0, 100.0}, 10000.0, c).field, "notch.depth_db");
  EXPECT_STREQ(design_notch<double>({1000.0, 20.0, 0.0}, 10000.0, c).field, "notch.width_hz");
}

TEST(Biquad, SettleStartsInSteadyState) {
  BiquadCoefficients<double> c;
  ASSERT_FALSE(design_notch<double>({1000.0, 20.0, 100.0}, 10000.0, c));
  Biquad<double> q;
  q.set(c);
  q.settle(3.0);
  for (int k = 0; k < 5; ++k) EXPECT_NEAR(q.step(3.0), 3.0, 1e-12);  // notch DC gain is 1
}

TEST(LowPass, ExactStepResponse) {
  // ZOH-exact: after k samples of a unit step y = 1 - exp(-2 pi fc k T).
  FirstOrderLowPass<double> lp;
  ASSERT_FALSE(lp.configure(100.0, 10000.0));
  for (int k = 1; k < 50; ++k) EXPECT_NEAR(lp.step(1.0), 1 - std::exp(-2 * kPi * 100.0 * k / 10000.0), 1e-12);
  EXPECT_EQ(lp.configure(5000.0, 10000.0).code, Errc::not_below_nyquist);
}

IlcOptions<double> ilc_opts(std::size_t P) {
  IlcOptions<double> o;
  o.period_samples = P;
  o.gain = 0.5;
  o.lead_samples = 1;
  o.q_taps = 31;
  o.q_cutoff_hz = 2000;
  o.sample_rate_hz = 10000;
  return o;
}

TEST(Ilc, QIsZeroPhaseWithUnitDcGain) {
  Ilc<double, 400> ilc;
  ASSERT_FALSE(ilc.configure(ilc_opts(200)));
  double sum = 0;
  for (std::size_t i = 0; i < ilc.taps(); ++i) {
    sum += ilc.q_coefficient(i);
    EXPECT_DOUBLE_EQ(ilc.q_coefficient(i), ilc.q_coefficient(ilc.taps() - 1 - i));  // symmetric: no phase
  }
  EXPECT_NEAR(sum, 1.0, 1e-14);
}

// y[k+1] = a y[k] + b u[k] (DC gain 1); u[k] the ILC correction alone; r periodic (P = 200).
// With lead 1 the learning operator per frequency is 1 - gamma b e^{jw}/(e^{jw} - a):
// |.| = 0.5 at DC and 0.974 at Nyquist (< 1 everywhere: monotone convergence); Q ~ 1 on the
// reference's harmonics (50 and 150 Hz at 10 kHz, far below the 2 kHz cut-off: |1 - Q| < 1e-4 there).
struct FirstOrderPlant {
  double a = 0.9, b = 0.1, y = 0;
  double step(double u) {
    const double out = y;
    y = a * y + b * u;
    return out;
  }
};

double reference(std::int64_t k, std::size_t P) {
  const double ph = 2 * kPi * static_cast<double>(k % static_cast<std::int64_t>(P)) / static_cast<double>(P);
  return std::sin(ph) + 0.3 * std::sin(3 * ph);
}

TEST(Ilc, ConvergesOnAKnownLinearPlant) {
  const std::size_t P = 200;
  Ilc<double, 400> ilc;
  ASSERT_FALSE(ilc.configure(ilc_opts(P)));
  FirstOrderPlant plant;
  std::vector<double> rms;
  double sum = 0;
  for (std::int64_t k = 0; k < static_cast<std::int64_t>(P) * 300; ++k) {
    const double y = plant.step(ilc.correction(k));  // y[k] answers u[k-1]
    // error of sample k-1's correction: e[k] = r[k] - y[k], learnt as index k (lead 1 pairs it with u[k-1])
    const double e = reference(k, P) - y;
    ilc.learn(k, e, true);
    sum += e * e;
    if ((k + 1) % static_cast<std::int64_t>(P) == 0) {
      rms.push_back(std::sqrt(sum / static_cast<double>(P)));
      sum = 0;
    }
  }
  // first period: no correction, rms of r itself = sqrt((1 + 0.09)/2) = 0.738
  EXPECT_NEAR(rms[0], std::sqrt(1.09 / 2), 0.01);
  for (std::size_t j = 2; j < 20; ++j) EXPECT_LT(rms[j], rms[j - 1]) << j;  // monotone
  EXPECT_LT(rms.back(), 1e-3 * rms[0]);
  EXPECT_EQ(ilc.holds(), 0u);
  EXPECT_EQ(ilc.iterations(), 300u);
}

// The plant's 1 kHz, zeta = 0.05 resonance G(s) = w0^2 / (s^2 + 2 zeta w0 s + w0^2), exact for
// a held input (the free response of e = y - u in closed form: sigma = zeta w0,
// wd = w0 sqrt(1 - zeta^2)); y[k] answers u[k-1] as above.
struct ResonantPlant {
  double p11, p12, p21, p22, y = 0, v = 0;
  ResonantPlant(double f0, double zeta, double fs) {
    const double w0 = 2 * kPi * f0, s = zeta * w0, wd = w0 * std::sqrt(1 - zeta * zeta), T = 1 / fs;
    const double ex = std::exp(-s * T), c = std::cos(wd * T), sn = std::sin(wd * T);
    p11 = ex * (c + s / wd * sn);
    p12 = ex * sn / wd;
    p21 = -ex * w0 * w0 / wd * sn;
    p22 = ex * (c - s / wd * sn);
  }
  double step(double u) {
    const double out = y, e = y - u;
    y = u + p11 * e + p12 * v;
    v = p21 * e + p22 * v;
    return out;
  }
};

// A scan with content at the harmonics the P-type law cannot learn on a resonant plant: 50 Hz
// and 150 Hz plus 0.05 at 950 Hz (harmonic 19, next to the resonance) and 0.02 at 1550 Hz.
double scan_reference(std::int64_t k, std::size_t P) {
  const double ph = 2 * kPi * static_cast<double>(k % static_cast<std::int64_t>(P)) / static_cast<double>(P);
  return std::sin(ph) + 0.3 * std::sin(3 * ph) + 0.05 * std::sin(19 * ph) + 0.02 * std::sin(31 * ph);
}

std::vector<double> period_rms_on_resonance(const IlcOptions<double>& o, int periods, double f0, double zeta,
                                            std::uint64_t* holds) {
  Ilc<double, 400> ilc;
  EXPECT_FALSE(ilc.configure(o));
  ResonantPlant plant(f0, zeta, o.sample_rate_hz);
  std::vector<double> rms;
  double sum = 0;
  const auto P = static_cast<std::int64_t>(o.period_samples);
  for (std::int64_t k = 0; k < P * periods; ++k) {
    const double e = scan_reference(k, o.period_samples) - plant.step(scan_reference(k, o.period_samples) + ilc.correction(k));
    ilc.learn(k, e, true);
    sum += e * e;
    if ((k + 1) % P == 0) {
      rms.push_back(std::sqrt(sum / static_cast<double>(P)));
      sum = 0;
    }
  }
  *holds = ilc.holds();
  return rms;
}

// Model-inversion ILC (L = 1/G by central differences, exact at w0; lead 0 since y[k] answers
// u[k-1] already; Q at 2.5 kHz, above the resonance). Linear analysis (numpy, the plant and
// the law above): L G is close to (1 + z^-1)/2 shifted by one sample, so per frequency
// |1 - gamma L G| <= 1 - gamma (2 - gamma) cos^2(wT/2)... < 1 up to Q's band: the error at
// 950 and 1550 Hz is learnt too. After 30 periods (gamma = 0.5): the feed-forward-alone error
// (the reference through 1 - G, dominated by the 950 Hz ringing, ~0.2) falls below 1/100.
TEST(Ilc, ModelInversionLearnsThroughTheResonance) {
  IlcOptions<double> o = ilc_opts(200);
  o.lead_samples = 0;
  o.q_cutoff_hz = 2500;
  o.plant_resonance_hz = 1000;
  o.plant_damping = 0.05;
  // the rms undershoots to 0.00017 at period 12 and settles at Q's floor 0.00031 (Q < 1 at
  // 950 and 1550 Hz): that rise is not divergence
  o.growth_tolerance = 0.5;
  std::uint64_t holds = 0;
  const std::vector<double> rms = period_rms_on_resonance(o, 100, 1000, 0.05, &holds);
  EXPECT_LT(rms[30], rms[1] / 100);
  EXPECT_LT(rms[99], rms[1] / 100);  // no divergence
  EXPECT_EQ(holds, 0u);
  // The P-type law with the same Q diverges there (|1 - gamma G| > 1 near 1 kHz):
  IlcOptions<double> p = o;
  p.plant_resonance_hz = 0;
  p.lead_samples = 1;
  const std::vector<double> rp = period_rms_on_resonance(p, 100, 1000, 0.05, &holds);
  EXPECT_GT(holds + (rp[99] > rp[1] ? 1u : 0u), 0u);
}

TEST(Ilc, LearningFilterIsTheResonanceInverseExactAtItsFrequency) {
  IlcOptions<double> o = ilc_opts(200);
  o.plant_resonance_hz = 1000;
  o.plant_damping = 0.05;
  Ilc<double, 400> ilc;
  ASSERT_FALSE(ilc.configure(o));
  ASSERT_EQ(ilc.l_taps(), 3u);
  // L(e^{jwT}) = sum_i l_i e^{j w T (i - 1)}; at DC 1, at w0 1/G(j w0) = 2 j zeta
  const double wt = 2 * kPi * 1000 / 10000;
  double re = 0, im = 0, dc = 0;
  for (std::size_t i = 0; i < 3; ++i) {
    const double n = static_cast<double>(i) - 1;
    re += ilc.l_coefficient(i) * std::cos(wt * n);
    im += ilc.l_coefficient(i) * std::sin(wt * n);
    dc += ilc.l_coefficient(i);
  }
  EXPECT_NEAR(dc, 1.0, 1e-12);
  EXPECT_NEAR(re, 0.0, 1e-12);
  EXPECT_NEAR(im, 2 * 0.05, 1e-12);
}

TEST(Ilc, HoldsWhenThePeriodRmsGrowsThreeTimesInARow) {
  Ilc<double, 400> ilc;
  ASSERT_FALSE(ilc.configure(ilc_opts(100)));
  // errors of rms 1, 2, 4, 8 in four periods: three growths -> held at the end of the fourth
  double e = 1;
  for (std::int64_t k = 0; k < 400; ++k) {
    if (k % 100 == 0 && k > 0) e *= 2;
    EXPECT_FALSE(ilc.held()) << k;
    ilc.learn(k, e, true);
  }
  EXPECT_TRUE(ilc.held());
  EXPECT_EQ(ilc.holds(), 1u);
  const double u = ilc.correction(50);
  for (std::int64_t k = 400; k < 600; ++k) ilc.learn(k, 100.0, true);
  EXPECT_EQ(ilc.correction(50), u);  // the correction is kept
  EXPECT_EQ(ilc.state(), IlcState::held);
  ilc.reset();
  EXPECT_FALSE(ilc.held());
  EXPECT_EQ(ilc.correction(50), 0.0);
}

TEST(Ilc, LearnsOnlyOnMarkedSamples) {
  Ilc<double, 400> ilc;
  ASSERT_FALSE(ilc.configure(ilc_opts(100)));
  for (std::int64_t k = 0; k < 1000; ++k) ilc.learn(k, 1.0, false);
  for (std::int64_t k = 0; k < 100; ++k) EXPECT_EQ(ilc.correction(k), 0.0);
  EXPECT_EQ(ilc.state(), IlcState::idle);
}

TEST(Ilc, RefusesBadOptionsNamingTheField) {
  Ilc<double, 400> ilc;
  IlcOptions<double> o = ilc_opts(500);
  auto e = ilc.configure(o);
  EXPECT_EQ(e.code, Errc::over_capacity);
  EXPECT_STREQ(e.field, "ilc.period_samples");
  o = ilc_opts(200);
  o.gain = -0.1;
  EXPECT_STREQ(ilc.configure(o).field, "ilc.gain");
  o = ilc_opts(200);
  o.q_cutoff_hz = 5000;
  EXPECT_EQ(ilc.configure(o).code, Errc::not_below_nyquist);
  o = ilc_opts(200);
  o.q_taps = 30;
  EXPECT_STREQ(ilc.configure(o).field, "ilc.q_taps");
  o = ilc_opts(200);
  o.lead_samples = 199;
  EXPECT_STREQ(ilc.configure(o).field, "ilc.lead_samples");
}

TEST(Control, StepsAllocateNothing) {
  Pid<double> pid;
  ASSERT_FALSE(pid.configure(pid_opts(1.0, 10.0, 0.01, 1e-4)));
  BiquadCoefficients<double> c;
  ASSERT_FALSE(design_notch<double>({1000.0, 20.0, 100.0}, 10000.0, c));
  Biquad<double> q;
  q.set(c);
  FirstOrderLowPass<double> lp;
  ASSERT_FALSE(lp.configure(2000.0, 10000.0));
  Ilc<double, 400> ilc;
  ASSERT_FALSE(ilc.configure(ilc_opts(200)));
  const long before = g_allocations.load();
  double acc = 0;
  for (std::int64_t k = 0; k < 5000; ++k) {
    const double u = pid.step(1.0, 0.5, true, Saturation::none);
    acc += lp.step(q.step(u)) + ilc.correction(k);
    ilc.learn(k, 0.01, true);
  }
  EXPECT_EQ(g_allocations.load(), before);
  EXPECT_TRUE(std::isfinite(acc));
}

}  // namespace
