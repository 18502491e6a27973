#pragma once
// Feedback beside the feed-forward, measured on the simulated plant (pihyst repro
// feedback, docs/feedback.md): a plant with a lightly damped 1 kHz resonance (zeta 0.05)
// and one sample of sensor delay, models identified from that plant's own records
// (identify_on_plant, as Table II), and the real loop (unpaced) on five motions - the 8 Hz
// triangle, the 20 Hz raster (configs/scan-ilc.toml's learning scan), the 50 Hz scan (the
// hard case), Table II's non-periodic ramps and a 0 -> 10 um step with a load disturbance -
// under the PID alone, the feed-forward alone, feed-forward + PID (and + the learning
// configuration's slower PID), and feed-forward + PID + ILC after 10, 30 and 100 periods
// (periodic motions).
// Not real-time: allocates and throws.
#include <cstdint>
#include <string>
#include <vector>

#include "pihyst/io/model_file.hpp"
#include "pihyst/runtime/control_config.hpp"
#include "pihyst/runtime/plant_run.hpp"
#include "pihyst/runtime/sim_plant.hpp"

namespace pihyst::repro {

struct FeedbackStudyOptions {
  std::uint64_t seed = 1;
  double rate_hz = 10000.0;
  std::vector<std::uint64_t> ilc_periods{10, 30, 100};  // report the period after this many learnt
};

struct FeedbackRow {
  std::string motion;  // triangle-8hz | raster-20hz | scan-50hz | nonperiodic | step-disturbance
  std::string config;  // pid | ff | ff+pid | ff+pid-learning | ff+pid+ilc | ff+ilc
  std::uint64_t ilc_periods = 0;  // ff+pid+ilc, ff+ilc: periods learnt before the window
  double window_start_s = 0, window_end_s = 0;  // the samples the rms is over
  double rms_measured_um = 0;  // desired - reading (sensor noise, quantisation and delay aligned)
  double rms_true_um = 0;      // desired - true displacement
  double max_true_um = 0;
  // step-disturbance: time from the step (and from the disturbance) until the true error
  // stays within settle_band_um; negative: never within the run
  double settle_step_s = -1, settle_disturbance_s = -1;
  std::uint64_t ilc_holds = 0;
  double sensor_floor_um = 0;  // over the window: rms of reading - the true displacement it reports
};

struct FeedbackStudy {
  runtime::SimPlantConfig plant;
  io::ModelFile model;                     // identified from the plant's records (rate law)
  runtime::ControlConfig ff_pid, pid_alone;  // the controllers of the rows
  // The learning configuration (configs/scan-ilc.toml): FF + a slower PID (ff+pid-learning)
  // + ILC (the ff+pid+ilc rows; ff+ilc: without the PID). ilc.period_samples: the last
  // periodic motion's.
  runtime::ControlConfig ff_pid_learning;
  runtime::IlcConfig ilc;
  double sensor_floor_um = 0;  // the raster's (FF alone): rms of reading - true displacement it reports
  double settle_band_um = 0;
  double z_low_um = 0, z_high_um = 0;  // the identified model's major loop: the motions are placed in it
  std::vector<FeedbackRow> rows;
  const FeedbackRow* row(const std::string& motion, const std::string& config, std::uint64_t periods = 0) const;
};

// A row's errors over samples [from, to) of a run (rms_measured_um, rms_true_um,
// max_true_um; run_errors.hpp's window_errors): pihyst repro feedback's and scan-speed's.
void window_errors(const runtime::PlantRun& run, std::int64_t from, std::int64_t to, FeedbackRow& row);

// The study's controllers (docs/feedback.md "tuning"), for a plant whose reading lags
// `sensor_delay_samples`: FF + PID (ki = 1000/s, kp = ki / 15000, the 1 kHz notch), the
// learning configuration's slower PID (ki = 100/s) and its ILC (P-type, gamma 0.3, delta 1,
// Q 63 taps at 500 Hz; period_samples left for the motion). pihyst repro xy uses them per axis.
runtime::ControlConfig feedback_ff_pid(int sensor_delay_samples);
runtime::ControlConfig feedback_ff_pid_learning(int sensor_delay_samples);
runtime::IlcConfig feedback_ilc();

// The plant of the study: the default plant with the resonance and the sensor delay.
runtime::SimPlantConfig feedback_plant(std::uint64_t seed);
FeedbackStudy feedback_study(const FeedbackStudyOptions& options = {});

}  // namespace pihyst::repro
