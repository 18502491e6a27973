// pihyst.control: the feedback and learning blocks of the loop (docs/feedback.md) one by one
// (Pid, Notch, Ilc), and the mapping of the loop's [control], [ilc] and [trajectory]
// settings from Python mappings, under ffctl's key names (docs/ffctl.md). The checks are
// the library's (validate_pid, design_notch, Ilc::configure, ControlConfig::validate,
// TrajectorySpec::validate): the bindings only map names.
#include <cmath>
#include <limits>
#include <memory>
#include <set>

#include "bindings.hpp"
#include "control.hpp"
#include "pihyst/control/biquad.hpp"
#include "pihyst/control/ilc.hpp"
#include "pihyst/control/pid.hpp"
#include "pihyst/text/error_text.hpp"

namespace pihyst::python {
namespace {

namespace ctl = pihyst::control;
namespace rt = pihyst::runtime;

[[noreturn]] void refuse(const pihyst::Error& e, const std::string& what) {
  throw BindingError(what + ": " + pihyst::text::to_string(e), e.field, e.index, e.value);
}

// Reads a mapping's keys under `prefix` ("control.pid"); a key that is not one of `known`
// is refused by name, as ffctl refuses an unknown key.
class Keys {
 public:
  Keys(nb::handle mapping, std::string prefix, std::set<std::string> known)
      : prefix_(std::move(prefix)), known_(std::move(known)) {
    if (mapping.is_none()) return;
    if (!nb::isinstance<nb::dict>(mapping))
      throw BindingError(prefix_ + ": expected a dict of settings, got " + std::string(nb::type_name(mapping.type()).c_str()),
                         prefix_);
    d_ = nb::borrow<nb::dict>(mapping);
    for (auto [k, v] : *d_) {
      const std::string key = nb::cast<std::string>(nb::str(k));
      if (!known_.count(key)) {
        std::string list;
        for (const std::string& n : known_) list += (list.empty() ? "" : ", ") + n;
        throw BindingError(prefix_ + "." + key + ": not a setting here (one of " + list + ")", prefix_ + "." + key);
      }
    }
  }
  bool has(const char* key) const { return d_ && d_->contains(key) && !(*d_)[key].is_none(); }
  nb::handle get(const char* key) const { return (*d_)[key]; }
  std::string field(const char* key) const { return prefix_ + "." + key; }

  template <class T>
  void read(const char* key, T& out) const {
    if (!has(key)) return;
    try {
      out = nb::cast<T>(get(key));
    } catch (const nb::cast_error&) {
      throw BindingError(field(key) + ": expected " + type_text<T>() + ", got " +
                             std::string(nb::type_name(get(key).type()).c_str()),
                         field(key));
    }
  }
  // An integer >= 0 (ffctl's integer keys), refused by name when negative or not an integer.
  void read_count(const char* key, std::size_t& out) const {
    if (!has(key)) return;
    long long v = 0;
    read(key, v);
    if (v < 0) throw BindingError(field(key) + " = " + std::to_string(v) + ": must be >= 0", field(key), no_index, double(v));
    out = static_cast<std::size_t>(v);
  }

 private:
  template <class T>
  static const char* type_text() {
    if constexpr (std::is_same_v<T, bool>) return "True or False";
    else if constexpr (std::is_integral_v<T>) return "an integer";
    else if constexpr (std::is_same_v<T, std::string>) return "a string";
    else if constexpr (std::is_same_v<T, std::vector<double>>) return "a sequence of numbers";
    else return "a number";
  }
  std::string prefix_;
  std::set<std::string> known_;
  std::optional<nb::dict> d_;
};

ctl::PidOptions<double> pid_options(const Keys& k) {
  ctl::PidOptions<double> o;
  k.read("kp", o.kp);
  k.read("ki", o.ki);
  k.read("kd", o.kd);
  k.read("setpoint_weight", o.setpoint_weight);
  k.read("derivative_filter_s", o.derivative_filter_s);
  k.read("output_min", o.output_min);
  k.read("output_max", o.output_max);
  k.read("back_calculation", o.back_calculation);
  return o;
}
const std::set<std::string> kPidKeys{"kp",         "ki",         "kd",          "setpoint_weight", "derivative_filter_s",
                                     "output_min", "output_max", "back_calculation"};

void read_ilc(const Keys& k, rt::IlcConfig& o) {
  k.read("enabled", o.enabled);
  k.read_count("period_samples", o.period_samples);
  k.read("gain", o.gain);
  k.read_count("lead_samples", o.lead_samples);
  k.read_count("q_taps", o.q_taps);
  k.read("q_cutoff_hz", o.q_cutoff_hz);
  k.read("growth_tolerance", o.growth_tolerance);
  k.read("error_notch", o.error_notch);
  k.read("plant_resonance_hz", o.plant_resonance_hz);
  k.read("plant_damping", o.plant_damping);
}
const std::set<std::string> kIlcKeys{"enabled",          "period_samples", "gain",        "lead_samples",       "q_taps",
                                     "q_cutoff_hz",      "growth_tolerance", "error_notch", "plant_resonance_hz",
                                     "plant_damping"};

class PyPid {
 public:
  PyPid(double sample_period, nb::kwargs settings) {
    ctl::PidOptions<double> o = pid_options(Keys(settings, "pid", kPidKeys));
    o.sample_period_s = sample_period;
    if (pihyst::Error e = pid_.configure(o)) refuse(e, "Pid");
  }
  double step(double r, double y, bool valid, const std::string& saturation) {
    ctl::Saturation s = ctl::Saturation::none;
    if (saturation == "low") s = ctl::Saturation::low;
    else if (saturation == "high") s = ctl::Saturation::high;
    else if (saturation != "none")
      throw BindingError("saturation: '" + saturation + "' is not one of none, low, high", "saturation");
    return pid_.step(r, y, valid, s);
  }
  void reset() { pid_.reset(); }
  void preset(double u_now, double r, double y) { pid_.preset(u_now, r, y); }

 private:
  ctl::Pid<double> pid_;
};

class PyNotch {
 public:
  PyNotch(double frequency_hz, double depth_db, double width_hz, double sample_rate_hz) {
    ctl::NotchOptions<double> o;
    o.frequency_hz = frequency_hz;
    o.depth_db = depth_db;
    o.width_hz = width_hz;
    if (pihyst::Error e = ctl::design_notch(o, sample_rate_hz, c_)) refuse(e, "Notch");
    f_.set(c_);
  }
  double step(double x) { return f_.step(x); }
  void reset() { f_.reset(); }
  nb::dict coefficients() const {
    nb::dict d;
    d["b0"] = c_.b0;
    d["b1"] = c_.b1;
    d["b2"] = c_.b2;
    d["a1"] = c_.a1;
    d["a2"] = c_.a2;
    return d;
  }

 private:
  ctl::BiquadCoefficients<double> c_;
  ctl::Biquad<double> f_;
};

class PyIlc {
 public:
  PyIlc(double sample_rate_hz, nb::kwargs settings) {
    rt::IlcConfig c;
    read_ilc(Keys(settings, "ilc", kIlcKeys), c);
    if (c.error_notch) throw BindingError("ilc.error_notch: the notch is the loop's ([control.notch]); Ilc alone has none", "ilc.error_notch");
    rt::ControlConfig cc;
    cc.ilc = c;
    if (pihyst::Error e = ilc_.configure(cc.ilc_options(sample_rate_hz))) refuse(e, "Ilc");
  }
  double correction(std::int64_t k) const { return ilc_.correction(k); }
  void learn(std::int64_t k, double e, bool learn) { ilc_.learn(k, e, learn); }
  void reset() { ilc_.reset(); }
  void hold() { ilc_.hold(); }
  void resume() { ilc_.resume(); }
  std::uint64_t iterations() const { return ilc_.iterations(); }
  std::uint64_t holds() const { return ilc_.holds(); }
  std::string state() const {
    switch (ilc_.state()) {
      case ctl::IlcState::learning: return "learning";
      case ctl::IlcState::idle: return "idle";
      case ctl::IlcState::held: return "held";
    }
    return "idle";
  }

 private:
  ctl::Ilc<double> ilc_;
};

}  // namespace

rt::ControlConfig control_from_mapping(nb::handle control) {
  rt::ControlConfig c;
  const Keys k(control, "control", {"mode", "inject", "sensor_delay_samples", "low_pass_hz", "pid", "notch", "ilc"});
  if (k.has("mode")) {
    std::string mode;
    k.read("mode", mode);
    if (mode == "feedforward") c.mode = rt::ControlMode::feedforward;
    else if (mode == "feedback") c.mode = rt::ControlMode::feedback;
    else if (mode == "both") c.mode = rt::ControlMode::both;
    else throw BindingError("control.mode: '" + mode + "' is not one of feedforward, feedback, both", "control.mode");
  }
  if (k.has("inject")) {
    std::string inject;
    k.read("inject", inject);
    if (inject == "displacement") c.inject = rt::ControlInject::displacement;
    else if (inject == "voltage") c.inject = rt::ControlInject::voltage;
    else throw BindingError("control.inject: '" + inject + "' is not one of displacement, voltage", "control.inject");
  }
  k.read("sensor_delay_samples", c.sensor_delay_samples);
  k.read("low_pass_hz", c.low_pass_hz);
  if (k.has("pid")) {
    const double period = c.pid.sample_period_s;
    c.pid = pid_options(Keys(k.get("pid"), "control.pid", kPidKeys));
    c.pid.sample_period_s = period;  // the loop's (ControlConfig::validate)
  }
  if (k.has("notch")) {
    const Keys n(k.get("notch"), "control.notch", {"frequencies_hz", "depths_db", "widths_hz"});
    n.read("frequencies_hz", c.notch.frequencies_hz);
    n.read("depths_db", c.notch.depths_db);
    n.read("widths_hz", c.notch.widths_hz);
  }
  if (k.has("ilc")) read_ilc(Keys(k.get("ilc"), "ilc", kIlcKeys), c.ilc);
  return c;
}

rt::TrajectorySpec trajectory_from_mapping(nb::handle trajectory) {
  rt::TrajectorySpec t;
  // every kind's keys; each kind then takes only its own
  const std::set<std::string> settings{"frequency_hz", "z_min_um", "z_max_um", "turnaround", "seed",
                                       "velocity_min_um_s", "velocity_max_um_s", "min_swing_um", "offset_um",
                                       "amplitudes_um", "frequencies_hz", "phases_rad", "levels_um", "holds_s",
                                       "t", "z", "repeat"};
  std::set<std::string> known = settings;
  known.insert("kind");
  const Keys k(trajectory, "trajectory", known);
  std::string kind = "triangle";
  k.read("kind", kind);
  const auto only = [&](const std::set<std::string>& own) {
    for (const std::string& key : settings)
      if (!own.count(key) && k.has(key.c_str()))
        throw BindingError(k.field(key.c_str()) + ": not a setting of trajectory.kind = \"" + kind + "\"",
                           k.field(key.c_str()));
  };
  if (kind == "triangle") {
    only({"frequency_hz", "z_min_um", "z_max_um", "turnaround"});
    t.kind = rt::TrajectoryKind::triangle;
    k.read("frequency_hz", t.triangle.frequency_hz);
    k.read("z_min_um", t.triangle.z_min_um);
    k.read("z_max_um", t.triangle.z_max_um);
    k.read("turnaround", t.triangle.turnaround);
  } else if (kind == "ramps") {
    only({"seed", "z_min_um", "z_max_um", "velocity_min_um_s", "velocity_max_um_s", "min_swing_um"});
    t.kind = rt::TrajectoryKind::ramps;
    k.read("seed", t.ramps.seed);
    k.read("z_min_um", t.ramps.z_min_um);
    k.read("z_max_um", t.ramps.z_max_um);
    k.read("velocity_min_um_s", t.ramps.velocity_min_um_s);
    k.read("velocity_max_um_s", t.ramps.velocity_max_um_s);
    k.read("min_swing_um", t.ramps.min_swing_um);
  } else if (kind == "sines") {
    only({"offset_um", "amplitudes_um", "frequencies_hz", "phases_rad"});
    t.kind = rt::TrajectoryKind::sines;
    k.read("offset_um", t.sines.offset_um);
    k.read("amplitudes_um", t.sines.amplitudes_um);
    k.read("frequencies_hz", t.sines.frequencies_hz);
    k.read("phases_rad", t.sines.phases_rad);
  } else if (kind == "steps") {
    only({"levels_um", "holds_s"});
    t.kind = rt::TrajectoryKind::steps;
    k.read("levels_um", t.steps.levels_um);
    k.read("holds_s", t.steps.holds_s);
  } else if (kind == "csv") {  // the samples themselves (ffctl reads them from trajectory.file)
    only({"t", "z", "repeat"});
    t.kind = rt::TrajectoryKind::csv;
    if (k.has("t")) t.csv.t = to_vector(as_array(k.get("t"), "trajectory.t"));
    if (k.has("z")) t.csv.z = to_vector(as_array(k.get("z"), "trajectory.z"));
    k.read("repeat", t.csv.repeat);
  } else {
    throw BindingError("trajectory.kind: '" + kind + "' is not one of triangle, ramps, sines, steps, csv", "trajectory.kind");
  }
  t.validate();  // ConfigError naming the field
  return t;
}

void bind_control(nb::module_& m) {
  nb::class_<PyPid>(m, "Pid",
                    "The loop's PID (docs/feedback.md; include/pihyst/control/pid.hpp): set-point weighting on P, a\n"
                    "filtered derivative on the measurement, back-calculation anti-windup against the output limits.")
      .def(nb::init<double, nb::kwargs>(), "sample_period"_a = 1e-4, "settings"_a,
           nb::sig("def __init__(self, sample_period: float = 0.0001, *, kp: float = 0, ki: float = 0, kd: float = 0, "
                   "setpoint_weight: float = 1, derivative_filter_s: float = 0, output_min: float = -inf, "
                   "output_max: float = inf, back_calculation: float = 0) -> None"),
           "The settings are [control.pid]'s (docs/ffctl.md); the sample period in s. pihyst.Error names the field.")
      .def("step", &PyPid::step, "r"_a, "y"_a, "valid"_a = true, "saturation"_a = "none",
           "One sample: the output for set-point r and measurement y. valid=False holds the output (a bad\n"
           "reading); saturation 'low'/'high': the actuator path limited the last command that way (no\n"
           "integration further that way).")
      .def("reset", &PyPid::reset, "Integrator and derivative to 0.")
      .def("preset", &PyPid::preset, "u_now"_a, "r"_a, "y"_a, "Bumpless transfer: the next output continues from u_now.");

  nb::class_<PyNotch>(m, "Notch", "A notch (biquad, bilinear with pre-warping; include/pihyst/control/biquad.hpp).")
      .def(nb::init<double, double, double, double>(), "frequency_hz"_a, "depth_db"_a, "width_hz"_a,
           "sample_rate_hz"_a = 10000.0,
           "Attenuation depth_db at frequency_hz, -3 dB width width_hz, below Nyquist. pihyst.Error names the field.")
      .def("step", &PyNotch::step, "x"_a, "One sample through the filter.")
      .def("reset", &PyNotch::reset, "The filter's state to 0.")
      .def_prop_ro("coefficients", &PyNotch::coefficients, "{b0, b1, b2, a1, a2}: H(z) = (b0 + b1/z + b2/z^2) / (1 + a1/z + a2/z^2).");

  nb::class_<PyIlc>(m, "Ilc",
                    "Iterative learning control for a periodic set-point (docs/feedback.md; include/pihyst/control/ilc.hpp):\n"
                    "u_(j+1)[k] = Q(u_j[k] + gain (L e_j)[k + lead_samples]).")
      .def(nb::init<double, nb::kwargs>(), "sample_rate_hz"_a = 10000.0, "settings"_a,
           nb::sig("def __init__(self, sample_rate_hz: float = 10000.0, *, period_samples: int, gain: float = 0.5, "
                   "lead_samples: int = 1, q_taps: int = 63, q_cutoff_hz: float = 500.0, growth_tolerance: float = 0.1, "
                   "plant_resonance_hz: float = 0.0, plant_damping: float = 0.05) -> None"),
           "The settings are [ilc]'s (docs/ffctl.md). pihyst.Error names the field.")
      .def("correction", &PyIlc::correction, "k"_a, "The learnt correction for trajectory sample k (modulo the period).")
      .def("learn", &PyIlc::learn, "k"_a, "e"_a, "learn"_a = true,
           "The error (desired - measured) of trajectory sample k; learn=False: nothing learnt from it.")
      .def("reset", &PyIlc::reset, "Zero correction, counters cleared (a trajectory change).")
      .def("hold", &PyIlc::hold, "Pause learning, keep the correction (a fault).")
      .def("resume", &PyIlc::resume, "Resume learning after hold().")
      .def_prop_ro("iterations", &PyIlc::iterations, "Periods completed.")
      .def_prop_ro("holds", &PyIlc::holds, "Times learning was paused.")
      .def_prop_ro("state", &PyIlc::state, "'learning', 'idle' or 'held'.");
}

}  // namespace pihyst::python
