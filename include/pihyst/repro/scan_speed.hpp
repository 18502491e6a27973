#pragma once
// Learning at scan speed (pihyst repro scan-speed, docs/feedback.md "Scan speed"): a plant
// with a lightly damped 400 Hz resonance (zeta 0.05), one sample of sensor delay, creep, and
// a rate law bounded at the paper's validated 160 V/s (math.md §5.7); the hysteresis model
// identified from the plant's triangle records (identify_on_plant, as Table II), the linear
// dynamics from a record of steps (math.md §7.4), and the real loop (unpaced) on the 20, 50
// and 100 Hz rasters (12 um peak to peak) and the 50 + 150 Hz sum of sines, under the
// feed-forward alone, feed-forward + PID, and feed-forward + PID + the learning law built on
// the inverse of the identified resonance (control/ilc.hpp) after 10 and 30 periods.
// Not real-time: allocates and throws.
#include <cstdint>
#include <string>
#include <vector>

#include "pihyst/io/model_file.hpp"
#include "pihyst/repro/feedback.hpp"
#include "pihyst/runtime/control_config.hpp"
#include "pihyst/runtime/sim_plant.hpp"
#include "pihyst/runtime/trajectory.hpp"

namespace pihyst::repro {

struct ScanSpeedOptions {
  std::uint64_t seed = 1;
  double rate_hz = 10000.0;
  std::vector<std::uint64_t> ilc_periods{10, 30};
};

struct ScanSpeedMotion {
  std::string name;  // raster-20hz | raster-50hz | raster-100hz | sines-50hz
  runtime::TrajectorySpec spec;
  std::size_t period_samples = 0;
};

// What the dynamics fit found (identify::DynamicsFit's numbers; this target's public
// headers include no identify header).
struct ScanSpeedDynamics {
  double natural_frequency_hz = 0, damping_ratio = 0;
  std::size_t delay_samples = 0;
  double natural_frequency_se_hz = 0, rms_residual_um = 0, rms_dynamic_um = 0;
};

struct ScanSpeedStudy {
  runtime::SimPlantConfig plant;
  io::ModelFile model;                // identified from the plant's records (rate law, its range)
  ScanSpeedDynamics dynamics;         // identified from the plant's step record
  runtime::ControlConfig ff_pid;      // FF + PID (a notch on the identified resonance)
  runtime::ControlConfig learning;    // FF + a slower PID + the model-inversion ILC
  std::vector<ScanSpeedMotion> motions;
  double z_low_um = 0, z_high_um = 0;
  std::vector<FeedbackRow> rows;  // motion, config (ff | ff+pid | ff+pid+ilc), ilc_periods
  const FeedbackRow* row(const std::string& motion, const std::string& config, std::uint64_t periods = 0) const;
};

runtime::SimPlantConfig scan_speed_plant(std::uint64_t seed);
// The plant, the identified model and dynamics, the controllers and motions; no rows.
ScanSpeedStudy scan_speed_setup(const ScanSpeedOptions& options = {});
// One learning run of `periods` periods of motion m (ff+pid+ilc), for tests (divergence).
runtime::PlantRun scan_speed_learning_run(const ScanSpeedStudy& st, const ScanSpeedMotion& m, std::uint64_t periods,
                                          double rate_hz);
ScanSpeedStudy scan_speed_study(const ScanSpeedOptions& options = {});

}  // namespace pihyst::repro
