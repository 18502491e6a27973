#pragma once
// Off-line runs on the simulated plant, for the tools, the studies, the tests and the
// Python package (not real-time: they allocate and throw):
//   OpenLoopSampler: a record as a DAQ takes it (the input held one period, then the reading);
//   TruthTap:        a driver over the plant that keeps its true displacement at every read;
//   run_on_plant:    the real loop (ControlLoop, unpaced: simulated time) on the plant,
//                    with its statistics, every trace sample and the truth;
//   the same for a coupled stage of many axes (CoupledSimPlant): sample_axes (a record of
//   every axis at once) and run_on_coupled_plant (the loop of many axes, its decoupling).
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "pihyst/compensator.hpp"
#include "pihyst/method.hpp"
#include "pihyst/io/model_file.hpp"
#include "pihyst/runtime/coupled_sim_plant.hpp"
#include "pihyst/runtime/loop.hpp"
#include "pihyst/runtime/sim_plant.hpp"
#include "pihyst/runtime/trajectory.hpp"

namespace pihyst::runtime {

struct OpenLoopSample {
  double reading_um = 0;  // what the A/D reported after the period
  double true_um = 0;     // the plant's true displacement then
  double dac_v = 0;       // what the D/A put out (its code, in volts)
  bool saturated = false; // the reading is at an end of the A/D range
};

// Sample k: x is written at k T and the reading taken at (k + 1) T, as Table II's records
// and pihyst.sim.Plant's runs are taken.
class OpenLoopSampler {
 public:
  // Validates the configuration (ConfigError naming the field) and activates the plant.
  OpenLoopSampler(const SimPlantConfig& config, double period_s);
  // Throws std::runtime_error when the plant refuses the write or gives no reading.
  OpenLoopSample sample(double x);
  std::uint64_t samples() const noexcept { return k_; }
  double period_s() const noexcept { return period_s_; }
  const SimPlant& plant() const noexcept { return *plant_; }

 private:
  std::unique_ptr<SimPlant> plant_;
  double period_s_;
  std::uint64_t k_ = 0;
};

// Open-loop runs through a sampler, from where it is: each sample's input (V), reading and
// true displacement (um) and D/A output (V).
struct OpenLoopRun {
  std::vector<double> x, reading_um, true_um, dac_v;
  std::size_t saturated = 0;  // readings at an end of the A/D range
};
// x as given; a non-finite x is refused naming its sample (io::InputError, field "x").
OpenLoopRun run_open_loop(OpenLoopSampler& plant, const std::vector<double>& x);
// Feed-forward: x[i] = step(z_desired[i]), then the sample. `step` is a compensator's
// step; the preview method gets each sample's next extremum of z_desired
// (offline::next_extremum_targets) when `preview` is true.
using CompensatorStep = std::function<double(const StepInput<double>&)>;
OpenLoopRun track_open_loop(OpenLoopSampler& plant, const CompensatorStep& step, const std::vector<double>& z_desired,
                            bool preview);

// Forwards to the plant and keeps its true displacement at every read: truth()[i] answers
// the command of sample i - 1, like the reading of sample i without sensor delay. Reserved
// up front, so the loop thread does not allocate; reads past the capacity are not kept.
class TruthTap final : public driver::IoDriver {
 public:
  TruthTap(SimPlant& plant, std::size_t capacity) : plant_(plant) { truth_.reserve(capacity); }
  void configure(double period_s) override { plant_.configure(period_s); }
  void activate() override { plant_.activate(); }
  void deactivate() override { plant_.deactivate(); }
  driver::IoStatus read(std::int64_t now_ns, driver::Reading& out) noexcept override {
    const driver::IoStatus s = plant_.read(now_ns, out);
    if (truth_.size() < truth_.capacity()) truth_.push_back(plant_.true_position_um());
    return s;
  }
  driver::IoStatus write(const driver::Command& c) noexcept override { return plant_.write(c); }
  driver::IoStatus disable_output() noexcept override { return plant_.disable_output(); }
  driver::OutputRange output_range() const noexcept override { return plant_.output_range(); }
  const char* name() const noexcept override { return "sim (truth tap)"; }
  const std::vector<double>& truth() const noexcept { return truth_; }

 private:
  SimPlant& plant_;
  std::vector<double> truth_;
};

struct PlantRun {
  LoopStats loop;                   // the loop's own statistics
  ControlStats control;             // PID and ILC
  std::vector<TraceSample> traces;  // every sample, the stop ramp included
  std::vector<double> truth;        // TruthTap::truth()
};

// The loop of an off-line run: unpaced, `seconds` at `rate_hz` (rounded to whole samples).
LoopConfig offline_loop(double rate_hz, double seconds, const ControlConfig& control = {});

// `loop.max_samples` samples (> 0) of `motion` through the real loop, unpaced, with the
// model's inverse by `method` (the classical inverse also on an ill-conditioned model, as
// Table II's "without mapping" needs). Throws ConfigError or std::invalid_argument.
PlantRun run_on_plant(const SimPlantConfig& plant, const io::ModelFile& model, Method method, LoopConfig loop,
                      const TrajectorySpec& motion);

// A coupled stage's open-loop record: x[i][k] written to axis i at k T, the readings taken
// at (k + 1) T, as OpenLoopSampler's. dac_v[i] what each D/A put out, reading_um[i] and
// true_um[i] each axis's. Throws std::runtime_error when the stage refuses a write or
// gives no reading, ConfigError for the configuration (CoupledSimPlant's).
struct AxesOpenLoopRun {
  std::vector<std::vector<double>> dac_v, reading_um, true_um;  // [axis][sample]
};
AxesOpenLoopRun sample_axes(const std::vector<SimPlantConfig>& axes, const std::vector<double>& coupling,
                            const std::vector<std::vector<double>>& x, double period_s);

// A run of the loop of many axes on the coupled stage: every sample's record of every axis
// (AxisTraceRecord), and each axis's true displacement (truth[a][i] answers the command of
// sample i - 1, as TruthTap's).
struct CoupledPlantRun {
  LoopStats loop;
  std::vector<AxisTraceRecord> traces;
  std::vector<std::vector<double>> truth;  // [axis][sample]
};

// One axis of run_on_coupled_plant: its plant, model (its inverse by `method`), control
// and motion.
struct CoupledAxisRun {
  SimPlantConfig plant;
  io::ModelFile model;
  ControlConfig control;
  TrajectorySpec motion;
};

// `loop.max_samples` samples (> 0) through the loop of axes.size() axes (2 to
// max_loop_axes), unpaced. plant_coupling: the stage's K (CoupledSimPlant); decoupling:
// the K the loop takes out (empty: none). Throws ConfigError or std::invalid_argument.
CoupledPlantRun run_on_coupled_plant(const std::vector<CoupledAxisRun>& axes, const std::vector<double>& plant_coupling,
                                     const std::vector<double>& decoupling, Method method, LoopConfig loop);

}  // namespace pihyst::runtime
