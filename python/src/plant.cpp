// pihyst.sim's plant (python/pihyst/sim.py wraps it): its configuration and open-loop runs.
#include <cmath>
#include <memory>

#include "compensator.hpp"
#include "control.hpp"
#include "pihyst/runtime/stats_json.hpp"
#include "pihyst/runtime/trace_flags.hpp"
#include "pihyst/runtime/plant_from_model.hpp"
#include "pihyst/runtime/plant_run.hpp"
#include "pihyst/runtime/sim_plant.hpp"
#include "pihyst/text/number_text.hpp"

namespace pihyst::python {
namespace {

// The run's trace as arrays (one entry per sample, in order), truth aligned with it.
nb::dict plant_run_dict(pihyst::runtime::PlantRun& run, double rate_hz) {
  const std::size_t n = run.traces.size();
  std::vector<double> t(n), desired(n), command(n), measured(n), model(n), error(n), truth(n);
  std::vector<std::uint32_t> flags(n);
  std::vector<std::int64_t> index(n);
  for (std::size_t i = 0; i < n; ++i) {
    const pihyst::runtime::TraceSample& s = run.traces[i];
    index[i] = s.index;
    t[i] = static_cast<double>(s.index) / rate_hz;
    desired[i] = s.desired_um;
    command[i] = s.command_v;
    measured[i] = s.measured_um;
    model[i] = s.model_um;
    error[i] = s.error_um;
    flags[i] = s.flags;
    const auto k = static_cast<std::size_t>(s.index);
    truth[i] = k < run.truth.size() ? run.truth[k] : std::numeric_limits<double>::quiet_NaN();
  }
  nb::dict d;
  d["index"] = to_numpy(std::move(index));
  d["t"] = to_numpy(std::move(t));
  d["desired_um"] = to_numpy(std::move(desired));
  d["command_v"] = to_numpy(std::move(command));
  d["measured_um"] = to_numpy(std::move(measured));
  d["model_um"] = to_numpy(std::move(model));
  d["error_um"] = to_numpy(std::move(error));
  d["true_um"] = to_numpy(std::move(truth));
  d["flags"] = to_numpy(std::move(flags));
  d["stats"] = to_python(pihyst::runtime::loop_stats_json(run.loop));
  return d;
}

class Plant {
 public:
  Plant(pihyst::runtime::SimPlantConfig cfg, double rate_hz) : cfg_(std::move(cfg)), period_(1.0 / rate_hz) {
    if (!(std::isfinite(rate_hz) && rate_hz > 0))
      throw BindingError("sim.Plant: rate_hz = " + pihyst::text::number_text(rate_hz) + ": must be a finite number > 0",
                         "rate_hz", pihyst::no_index, rate_hz);
    reset();
  }

  void reset() {
    plant_ = std::make_unique<pihyst::runtime::OpenLoopSampler>(cfg_, period_);  // validates (ConfigError: ValueError)
    saturated_ = 0;
  }

  std::tuple<OutArray<double>, OutArray<double>, OutArray<double>> run(nb::handle x_obj) {
    const std::vector<double> x = to_vector(as_array(x_obj, "x"));
    pihyst::runtime::OpenLoopRun r;
    {
      nb::gil_scoped_release release;
      r = pihyst::runtime::run_open_loop(*plant_, x);
    }
    saturated_ += r.saturated;
    return {to_numpy(std::move(r.reading_um)), to_numpy(std::move(r.true_um)), to_numpy(std::move(r.dac_v))};
  }

  std::tuple<OutArray<double>, OutArray<double>, OutArray<double>> track(nb::handle z_obj, PyCompensator& comp) {
    const std::vector<double> zd = to_vector(as_array(z_obj, "z_desired"));
    pihyst::runtime::OpenLoopRun r;
    {
      nb::gil_scoped_release release;
      r = pihyst::runtime::track_open_loop(
          *plant_, [&comp](const pihyst::StepInput<double>& in) { return comp.step_raw(in).x; }, zd,
          comp.method_enum() == pihyst::Method::preview);
    }
    saturated_ += r.saturated;
    return {to_numpy(std::move(r.x)), to_numpy(std::move(r.reading_um)), to_numpy(std::move(r.true_um))};
  }

  // The real loop (unpaced) on a fresh plant of this configuration: every sample's trace,
  // the true displacement at its read, and the loop's statistics (ffctl's summary keys).
  nb::dict run_loop(const Model& model, const std::string& method, nb::handle trajectory, double seconds, nb::handle control) {
    const double rate_hz = 1.0 / period_;
    if (!(std::isfinite(seconds) && seconds > 0 && seconds * rate_hz >= 1 && seconds <= pihyst::runtime::TrajectoryLimits::max_time_s))
      throw BindingError("seconds = " + pihyst::text::number_text(seconds) + ": must be at least one sample period and finite",
                         "seconds", pihyst::no_index, seconds);
    const pihyst::runtime::TrajectorySpec spec = trajectory_from_mapping(trajectory);
    const pihyst::runtime::LoopConfig lc = pihyst::runtime::offline_loop(rate_hz, seconds, control_from_mapping(control));
    const pihyst::Method m = method_of(method);
    pihyst::runtime::PlantRun run;
    {
      nb::gil_scoped_release release;
      run = pihyst::runtime::run_on_plant(cfg_, model.file, m, lc, spec);
    }
    return plant_run_dict(run, rate_hz);
  }

  double period() const { return period_; }
  std::uint64_t samples() const { return plant_->samples(); }
  std::uint64_t saturated_readings() const { return saturated_; }  // at an end of the A/D range
  const pihyst::runtime::SimPlantConfig& config() const { return cfg_; }
  std::vector<double> cumulative_weights_at(double v) const { return plant_->plant().cumulative_weights_at(v); }

 private:
  pihyst::runtime::SimPlantConfig cfg_;
  double period_;
  std::unique_ptr<pihyst::runtime::OpenLoopSampler> plant_;
  std::uint64_t saturated_ = 0;
};
}  // namespace

void bind_plant(nb::module_& m) {
  nb::dict trace_flags;  // the trace's flag bits by name (docs/ffctl.md "Trace flags")
  for (const pihyst::runtime::TraceFlagName& f : pihyst::runtime::trace_flag_names)
    trace_flags[f.name] = static_cast<std::uint32_t>(f.flag);
  m.attr("TRACE_FLAGS") = trace_flags;

  // the simulated plant
  nb::class_<pihyst::runtime::SimPlantConfig>(m, "_PlantConfig", "The simulated plant's configuration (internal).")
      .def(nb::init<>())
      .def_static("defaults", &pihyst::runtime::SimPlantConfig::defaults)
      .def_rw("seed", &pihyst::runtime::SimPlantConfig::seed)
      .def_rw("play_thresholds", &pihyst::runtime::SimPlantConfig::play_thresholds)
      .def_rw("weight_alpha", &pihyst::runtime::SimPlantConfig::weight_alpha)
      .def_rw("weight_beta", &pihyst::runtime::SimPlantConfig::weight_beta)
      .def_rw("dz_thresholds", &pihyst::runtime::SimPlantConfig::dz_thresholds)
      .def_rw("dz_weights", &pihyst::runtime::SimPlantConfig::dz_weights)
      .def_rw("velocity_filter_s", &pihyst::runtime::SimPlantConfig::velocity_filter_s)
      .def_rw("max_rate_v_per_s", &pihyst::runtime::SimPlantConfig::max_rate_v_per_s)
      .def_rw("dynamics", &pihyst::runtime::SimPlantConfig::dynamics)
      .def_rw("natural_frequency_hz", &pihyst::runtime::SimPlantConfig::natural_frequency_hz)
      .def_rw("damping_ratio", &pihyst::runtime::SimPlantConfig::damping_ratio)
      .def_rw("sensor_resolution_um", &pihyst::runtime::SimPlantConfig::sensor_resolution_um)
      .def_rw("sensor_noise_um", &pihyst::runtime::SimPlantConfig::sensor_noise_um)
      .def("apply_model", [](pihyst::runtime::SimPlantConfig& c, const Model& m) { pihyst::runtime::apply_model(c, m.file, "model"); },
           "model"_a, "The plant becomes the model (runtime/plant_from_model.hpp).")
      .def_rw("dac_bits", &pihyst::runtime::SimPlantConfig::dac_bits)
      .def_rw("dac_min_v", &pihyst::runtime::SimPlantConfig::dac_min_v)
      .def_rw("dac_max_v", &pihyst::runtime::SimPlantConfig::dac_max_v)
      .def_rw("amplifier_gain", &pihyst::runtime::SimPlantConfig::amplifier_gain)
      .def_rw("amplifier_min_v", &pihyst::runtime::SimPlantConfig::amplifier_min_v)
      .def_rw("amplifier_max_v", &pihyst::runtime::SimPlantConfig::amplifier_max_v)
      .def_rw("sensor_delay_samples", &pihyst::runtime::SimPlantConfig::sensor_delay_samples)
      .def_rw("sensor_offset_um", &pihyst::runtime::SimPlantConfig::sensor_offset_um)
      .def_rw("adc_bits", &pihyst::runtime::SimPlantConfig::adc_bits)
      .def_rw("sensor_min_um", &pihyst::runtime::SimPlantConfig::sensor_min_um)
      .def_rw("sensor_max_um", &pihyst::runtime::SimPlantConfig::sensor_max_um)
      // [backend.sim.creep] (math.md §8.6), flat: the nested struct is a member by value
      .def_prop_rw(
          "creep_enabled", [](const pihyst::runtime::SimPlantConfig& c) { return c.creep.enabled; },
          [](pihyst::runtime::SimPlantConfig& c, bool v) { c.creep.enabled = v; })
      .def_prop_rw(
          "creep_percent_per_decade", [](const pihyst::runtime::SimPlantConfig& c) { return c.creep.percent_per_decade; },
          [](pihyst::runtime::SimPlantConfig& c, double v) { c.creep.percent_per_decade = v; })
      .def_prop_rw(
          "creep_min_time_s", [](const pihyst::runtime::SimPlantConfig& c) { return c.creep.min_time_s; },
          [](pihyst::runtime::SimPlantConfig& c, double v) { c.creep.min_time_s = v; })
      .def_prop_rw(
          "creep_max_time_s", [](const pihyst::runtime::SimPlantConfig& c) { return c.creep.max_time_s; },
          [](pihyst::runtime::SimPlantConfig& c, double v) { c.creep.max_time_s = v; })
      .def_prop_rw(
          "creep_per_decade", [](const pihyst::runtime::SimPlantConfig& c) { return c.creep.per_decade; },
          [](pihyst::runtime::SimPlantConfig& c, int v) { c.creep.per_decade = v; });
  nb::class_<Plant>(m, "_Plant", "The simulated plant (internal; use pihyst.sim.Plant).")
      .def(nb::init<pihyst::runtime::SimPlantConfig, double>(), "config"_a, "rate_hz"_a)
      .def("reset", &Plant::reset, "Back to time 0, the virgin state and the seed's noise.")
      .def("run", &Plant::run, "x"_a,
           nb::sig("def run(self, x: numpy.typing.NDArray[numpy.float64]) -> tuple[numpy.typing.NDArray[numpy.float64], "
                   "numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]"), "Drive x (V); returns (z_measured, z_true, x_applied).")
      .def("track", &Plant::track, "z_desired"_a, "compensator"_a,
           nb::sig("def track(self, z_desired: numpy.typing.NDArray[numpy.float64], compensator: Compensator) -> "
                   "tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64], "
                   "numpy.typing.NDArray[numpy.float64]]"),
           "Feed-forward: returns (x, z_measured, z_true).")
      .def("run_loop", &Plant::run_loop, "model"_a, "method"_a, "trajectory"_a, "seconds"_a, "control"_a = nb::none(),
           "The real loop (internal; use pihyst.sim.Plant.run_loop).")
      .def_prop_ro("period", &Plant::period, "The sample period (s).")
      .def_prop_ro("samples", &Plant::samples, "Samples run since the last reset.")
      .def_prop_ro("sensor_range", [](const Plant& p) { return std::make_tuple(p.config().sensor_min_um, p.config().sensor_max_um); },
                   "The A/D range (sensor_min_um, sensor_max_um), in um.")
      .def_prop_ro("saturated_readings", &Plant::saturated_readings,
                   "Readings at an end of the A/D range since the last reset.")
      .def("cumulative_weights_at", &Plant::cumulative_weights_at, "v"_a, "S_k of the plant at input velocity v (V/s).");
}

}  // namespace pihyst::python
