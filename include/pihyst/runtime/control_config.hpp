#pragma once
// What the loop runs beside (or instead of) the feed-forward inverse (docs/feedback.md):
// the ffctl sections [control], [control.pid], [control.notch] and [ilc].
//   mode = feedforward: the inverse alone (the default, as before);
//   mode = feedback:    the PID alone drives the D/A (inject must be "voltage");
//   mode = both:        the inverse plus the PID, injected in displacement (added to the
//                       set-point before the inverse, which linearises the loop) or in
//                       voltage (added after the inverse).
// ilc.enabled adds a learnt correction in displacement before the inverse (modes
// feedforward and both) for a periodic trajectory whose period is ilc.period_samples.
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "pihyst/control/biquad.hpp"
#include "pihyst/control/ilc.hpp"
#include "pihyst/control/pid.hpp"

namespace pihyst::runtime {

struct TrajectorySpec;

enum class ControlMode : std::uint8_t { feedforward, feedback, both };
enum class ControlInject : std::uint8_t { displacement, voltage };
const char* control_mode_name(ControlMode m) noexcept;
const char* control_inject_name(ControlInject i) noexcept;

// The longest ILC period the loop takes (samples): 10 s at 10 kHz.
inline constexpr std::size_t max_ilc_period = 100000;

struct NotchSet {  // [control.notch]: up to two notches in series on the PID output
  static constexpr std::size_t max_notches = 2;
  std::vector<double> frequencies_hz, depths_db, widths_hz;
};

struct IlcConfig {  // [ilc]
  bool enabled = false;
  std::size_t period_samples = 0;  // must equal the trajectory's period in samples
  double gain = 0.5;
  std::size_t lead_samples = 1;
  std::size_t q_taps = 63;
  double q_cutoff_hz = 500.0;
  double growth_tolerance = 0.1;
  // The learning filter: the inverse of the plant's resonance (Hz, damping ratio) from the
  // correction to the reading; 0: none (the P-type law, Q must then cut below the resonance).
  double plant_resonance_hz = 0.0;
  double plant_damping = 0.05;
  // Learn from the error through [control.notch]'s notches: a learning filter that keeps
  // the learning off the resonance they sit on (then lead_samples makes up their delay).
  bool error_notch = false;
};

struct ControlConfig {
  ControlMode mode = ControlMode::feedforward;
  ControlInject inject = ControlInject::displacement;
  // Readings answer the command this many samples older than a fresh one would (a sensor's
  // pipeline delay): the error compares each reading with the set-point it answers.
  int sensor_delay_samples = 0;
  double low_pass_hz = 0.0;  // first-order low-pass on the PID output; 0: none
  // [control.pid]; sample_period_s comes from the loop rate. Output limits in the inject
  // unit (um or V); infinite: none.
  control::PidOptions<double> pid{};
  NotchSet notch{};
  IlcConfig ilc{};

  bool feedback() const noexcept { return mode != ControlMode::feedforward; }
  // Throws ConfigError naming the field ("control.*", "ilc.*") and the value. rate_hz: the
  // loop rate (Nyquist, the PID's period).
  void validate(double rate_hz) const;
  // The ILC's period against the trajectory's (periodic, a whole number of samples, equal),
  // naming both in the error. Nothing when ILC is off.
  void validate_trajectory(const TrajectorySpec& spec, double rate_hz) const;
  control::IlcOptions<double> ilc_options(double rate_hz) const noexcept;
};

}  // namespace pihyst::runtime
