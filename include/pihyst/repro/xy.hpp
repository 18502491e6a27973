#pragma once
// A coupled XY stage, measured (pihyst repro xy, docs/feedback.md "An XY stage"): two axes,
// each repro feedback's plant (the 1 kHz resonance, one sample of sensor delay, creep) with
// its own noise, coupled 3 % each way (z = K Γ(x), math.md §9.1); each axis's model and K
// identified from the stage's own open-loop records of both axes moving at once
// (identify_tool's coupled identification, math.md §9.6); then the real loop of two axes
// (unpaced) on a raster - x the fast line-rate triangle, y the slow ramp - under:
//   ff-uncoupled  each axis's inverse, K ignored;
//   ff            with the decoupling w = K⁻¹ z (the identified K);
//   ff+pid        and repro feedback's FF + PID on each axis;
//   ff+pid+ilc    and its learning configuration (slow PID + ILC over the frame), the frame
//                 after ilc_periods frames learnt.
// Not real-time: allocates and throws.
#include <cstdint>
#include <string>
#include <vector>

#include "pihyst/io/model_file.hpp"
#include "pihyst/runtime/sim_plant.hpp"

namespace pihyst::repro {

struct XyStudyOptions {
  std::uint64_t seed = 1;
  double rate_hz = 10000.0;
  double coupling = 0.03;         // the stage's off-diagonals, K_01 = K_10
  std::uint64_t ilc_periods = 30; // frames learnt before the ff+pid+ilc window
};

struct XyRow {
  std::string config;  // ff-uncoupled | ff | ff+pid | ff+pid+ilc
  std::string axis;    // x (fast) | y (slow)
  std::string motion;  // raster-fast | raster-slow
  std::uint64_t ilc_periods = 0;
  double window_start_s = 0, window_end_s = 0;
  double rms_true_um = 0, rms_measured_um = 0, max_true_um = 0;
  double sensor_floor_um = 0;
};

struct XyStudy {
  std::vector<runtime::SimPlantConfig> plant;  // per axis
  std::vector<double> coupling_true;           // the stage's K, 2 x 2 row-major
  std::vector<double> coupling_identified;     // from its records, diag(K) = 1
  double coupling_condition_number = 0;        // the identified K's
  std::vector<io::ModelFile> models;           // per axis, identified (on w = K⁻¹ z)
  std::vector<double> fit_rms_um;              // per axis: the coupled model on the records' z
  double line_rate_hz = 0, z_min_um = 0, z_max_um = 0;
  std::size_t lines = 0, frame_samples = 0;
  std::vector<XyRow> rows;
  const XyRow* row(const std::string& config, const std::string& axis) const;
};

XyStudy xy_study(const XyStudyOptions& options = {});

}  // namespace pihyst::repro
