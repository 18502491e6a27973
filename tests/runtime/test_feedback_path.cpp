// The feedback stage on its own (feedback_path.hpp): PID, notches and low-pass in series,
// with a bumpless start. References by hand: P = kp (r - y); a first-order low-pass
// y += a (x - y), a = 1 - exp(-2 pi fc / fs); a notch passes DC with gain 1. Tolerance 1e-12.
#include <gtest/gtest.h>

#include <cmath>

#include <pihyst/driver/config_error.hpp>
#include <pihyst/runtime/feedback_path.hpp>

namespace {

using namespace pihyst::runtime;
using pihyst::control::Saturation;

TEST(FeedbackPath, ProportionalOnlyIsKpTimesTheError) {
  ControlConfig cc;
  cc.mode = ControlMode::both;
  cc.pid.kp = 2.0;
  FeedbackPath fb;
  fb.configure(cc, 10000.0, 1e-4);
  EXPECT_NEAR(fb.step(1.0, 0.25, true, Saturation::none), 2.0 * 0.75, 1e-12);
  EXPECT_NEAR(fb.step(1.0, 1.5, true, Saturation::none), -1.0, 1e-12);
  // an invalid reading holds the output
  EXPECT_NEAR(fb.step(1.0, 0.0, false, Saturation::none), -1.0, 1e-12);
  EXPECT_NEAR(fb.output(), -1.0, 1e-12);
}

TEST(FeedbackPath, ArmIsBumplessThroughTheNotch) {
  ControlConfig cc;
  cc.mode = ControlMode::both;
  cc.pid.kp = 0.5;
  cc.pid.ki = 100.0;
  cc.notch.frequencies_hz = {1000.0};
  cc.notch.depths_db = {20.0};
  cc.notch.widths_hz = {500.0};
  FeedbackPath fb;
  fb.configure(cc, 10000.0, 1e-4);
  fb.arm(0.7, 3.0, 3.0);  // at zero error the integrator takes the whole 0.7
  EXPECT_NEAR(fb.output(), 0.7, 1e-12);
  EXPECT_NEAR(fb.integrator(), 0.7, 1e-12);
  // zero error: no integration, the notch settled on 0.7 passes it unchanged (DC gain 1)
  for (int i = 0; i < 50; ++i) EXPECT_NEAR(fb.step(3.0, 3.0, true, Saturation::none), 0.7, 1e-12) << i;
}

TEST(FeedbackPath, LowPassIsFirstOrder) {
  ControlConfig cc;
  cc.mode = ControlMode::both;
  cc.pid.kp = 1.0;
  cc.low_pass_hz = 100.0;
  FeedbackPath fb;
  fb.configure(cc, 10000.0, 1e-4);
  fb.arm(0.0, 0.0, 0.0);
  const double a = 1.0 - std::exp(-2.0 * 3.14159265358979323846 * 100.0 / 10000.0);
  double y = 0.0;
  for (int i = 0; i < 20; ++i) {
    y += a * (1.0 - y);  // the PID output steps to 1 (kp = 1, error 1)
    EXPECT_NEAR(fb.step(1.0, 0.0, true, Saturation::none), y, 1e-12) << i;
  }
}

TEST(FeedbackPath, RefusesANotchAboveNyquistNamingTheField) {
  ControlConfig cc;
  cc.mode = ControlMode::both;
  cc.notch.frequencies_hz = {6000.0};
  cc.notch.depths_db = {20.0};
  cc.notch.widths_hz = {500.0};
  FeedbackPath fb;
  try {
    fb.configure(cc, 10000.0, 1e-4);
    FAIL() << "accepted a notch at 6 kHz at a 10 kHz rate";
  } catch (const pihyst::driver::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("control.notch.frequencies_hz"), std::string::npos) << e.what();
  }
}

}  // namespace
