#include "pihyst/runtime/control_config.hpp"

#include "pihyst/text/error_text.hpp"
#include "pihyst/text/whole_number.hpp"

#include <cmath>
#include <string>

#include "pihyst/control/low_pass.hpp"
#include "pihyst/text/number_text.hpp"
#include "pihyst/driver/config_error.hpp"
#include "pihyst/runtime/trajectory.hpp"

namespace pihyst::runtime {
namespace {

[[noreturn]] void bad(const std::string& field, double v, const std::string& why) { throw driver::ConfigError(field, v, why); }

// A core Error under the configuration's name: "pid.kp" -> "control.pid.kp".
void require(const Error& e, const char* prefix) {
  if (!e) return;
  const driver::ConfigError c = driver::ConfigError::from(e);
  throw c.renamed(std::string(prefix) + c.field());
}

}  // namespace

const char* control_mode_name(ControlMode m) noexcept {
  switch (m) {
    case ControlMode::feedforward: return "feedforward";
    case ControlMode::feedback: return "feedback";
    case ControlMode::both: return "both";
  }
  return "unknown";
}

const char* control_inject_name(ControlInject i) noexcept {
  return i == ControlInject::voltage ? "voltage" : "displacement";
}

control::IlcOptions<double> ControlConfig::ilc_options(double rate_hz) const noexcept {
  control::IlcOptions<double> o;
  o.period_samples = ilc.period_samples;
  o.gain = ilc.gain;
  o.lead_samples = ilc.lead_samples;
  o.q_taps = ilc.q_taps;
  o.q_cutoff_hz = ilc.q_cutoff_hz;
  o.sample_rate_hz = rate_hz;
  o.growth_tolerance = ilc.growth_tolerance;
  o.plant_resonance_hz = ilc.plant_resonance_hz;
  o.plant_damping = ilc.plant_damping;
  return o;
}

void ControlConfig::validate(double rate_hz) const {
  if (sensor_delay_samples < 0 || sensor_delay_samples > 8)
    bad("control.sensor_delay_samples", sensor_delay_samples, "must be an integer in [0, 8]");
  if (mode == ControlMode::feedback && inject != ControlInject::voltage)
    throw driver::ConfigError("control.inject", "\"displacement\"",
                      "control.mode = \"feedback\" drives the D/A from the PID alone (no inverse to inject into): "
                      "control.inject must be \"voltage\"");
  control::PidOptions<double> p = pid;
  p.sample_period_s = 1.0 / rate_hz;
  require(control::validate_pid(p), "control.");
  if (low_pass_hz != 0.0) {
    control::FirstOrderLowPass<double> lp;
    require(lp.configure(low_pass_hz, rate_hz), "control.");
  }
  const NotchSet& n = notch;
  if (n.frequencies_hz.size() > NotchSet::max_notches)
    throw driver::ConfigError("control.notch.frequencies_hz", "",
                      "has " + std::to_string(n.frequencies_hz.size()) + " elements: at most 2 notches in series");
  if (n.depths_db.size() != n.frequencies_hz.size())
    throw driver::ConfigError("control.notch.depths_db", "",
                      "has " + std::to_string(n.depths_db.size()) + " elements, expected " +
                          std::to_string(n.frequencies_hz.size()) + " (one per notch frequency)");
  if (n.widths_hz.size() != n.frequencies_hz.size())
    throw driver::ConfigError("control.notch.widths_hz", "",
                      "has " + std::to_string(n.widths_hz.size()) + " elements, expected " +
                          std::to_string(n.frequencies_hz.size()) + " (one per notch frequency)");
  for (std::size_t i = 0; i < n.frequencies_hz.size(); ++i) {
    control::BiquadCoefficients<double> c;
    const Error e = control::design_notch<double>({n.frequencies_hz[i], n.depths_db[i], n.widths_hz[i]}, rate_hz, c);
    if (e) {
      const std::string key = std::string(e.field) == "notch.frequency_hz" ? "frequencies_hz"
                              : std::string(e.field) == "notch.depth_db"   ? "depths_db"
                                                                          : "widths_hz";
      throw driver::ConfigError("control.notch." + key, e.value,
                        text::reason(e) +
                            (e.code == Errc::not_below_nyquist ? " (" + text::number_text(rate_hz / 2) + " Hz at loop.rate_hz = " +
                                                                     text::number_text(rate_hz) + ")"
                                                               : std::string()),
                        i);
    }
  }
  if (ilc.enabled) {
    if (mode == ControlMode::feedback)
      throw driver::ConfigError("ilc.enabled", "true",
                        "the ILC correction enters in displacement before the inverse: it needs control.mode = "
                        "\"feedforward\" or \"both\", not \"feedback\"");
    if (ilc.period_samples > max_ilc_period)
      bad("ilc.period_samples", static_cast<double>(ilc.period_samples),
          "is longer than the loop's ILC capacity of " + std::to_string(max_ilc_period) + " samples");
    if (ilc.error_notch && notch.frequencies_hz.empty())
      throw driver::ConfigError("ilc.error_notch", "true", "learns through [control.notch]'s notches, but control.notch has none");
    control::Ilc<double, dynamic_size> probe;
    require(probe.configure(ilc_options(rate_hz)), "");
  }
}

void ControlConfig::validate_trajectory(const TrajectorySpec& spec, double rate_hz) const {
  if (!ilc.enabled) return;
  const double t = spec.period_s();
  if (!(t > 0))
    throw driver::ConfigError("ilc.enabled", "true",
                      std::string("learning needs a periodic trajectory; trajectory.kind = \"") +
                          trajectory_kind_name(spec.kind) + "\"" +
                          (spec.kind == TrajectoryKind::csv ? " without repeat = true" : "") +
                          (spec.kind == TrajectoryKind::sines ? " with frequencies that have no common period" : "") +
                          " is not");
  const double samples = t * rate_hz;
  const std::string traj = "the trajectory's period is " + text::number_text(t) + " s = " + text::number_text(samples) +
                           " samples at loop.rate_hz = " + text::number_text(rate_hz);
  if (!text::is_whole_number(samples))  // a few ulps: what rounding of the configured values causes
    bad("ilc.period_samples", static_cast<double>(ilc.period_samples), traj + ", not a whole number of samples");
  if (static_cast<double>(ilc.period_samples) != std::nearbyint(samples))
    bad("ilc.period_samples", static_cast<double>(ilc.period_samples), "must equal the trajectory's period: " + traj);
}

}  // namespace pihyst::runtime
