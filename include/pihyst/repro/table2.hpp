#pragma once
// The paper's Table II, simulated (pihyst repro table2): on the simulated plant,
// identify a rate-dependent model from the plant's own records (input triangles at
// several speeds; never its parameters), then run the feed-forward loop (the real
// ControlLoop, unpaced: simulated time) on the 8 Hz triangle, 200 ms of
// non-periodic ramps and the sinusoid sum, without the mapping (classical inverse of the
// identified weights, ill-conditioned at speed), with it (singularity-free), and with
// the preview inverse (rate-independent model fitted at the fastest record's speed).
// Errors are desired - measured (sensor noise and quantisation included), as on the
// hardware. Not real-time: allocates and throws.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "pihyst/io/model_file.hpp"
#include "pihyst/runtime/loop.hpp"
#include "pihyst/runtime/sim_plant.hpp"
#include "pihyst/runtime/trajectory.hpp"

namespace pihyst::repro {

struct Table2Options {
  std::uint64_t seed = 1;
  double rate_hz = 10000.0;
  // The identified model's structure. Play thresholds: the paper's Section III-D layout
  // (dense near 0 V, where the first loading slope turns negative at speed); the
  // simulated plant happens to use the same ones, which the weights do not learn from.
  // A coarse layout (e.g. identify::Layout::one_sided) merges that region and fits a
  // well-conditioned model, for which the mapping changes nothing. The inverse
  // dead-zone thresholds are spread over the records' displacement range.
  std::vector<double> play_thresholds{0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.2, 1.6, 2.4, 3.2, 4, 5};
  std::size_t dead_zones = 3;
  std::vector<double> identification_hz{1.0, 2.0, 4.0, 6.0, 8.0};  // 0-10-0 V input triangles
  double identification_periods = 3.0;
  double triangle_hz = 8.0;
  double triangle_s = 0.5;
  double ramps_s = 0.2;
  double sines_s = 1.0;
  double rate_filter_s = 0.002;  // the compensator's |dz/dt| low-pass (a tuning, not identified)
  // Identify a creep stage too (math.md §8): one creep threshold per play threshold and
  // these time constants (s), per-tau weights - what `pihyst identify --creep N` fits with
  // N = the number of plays. Empty: no creep (Table II's models).
  std::vector<double> creep_time_constants;
  bool keep_traces = false;      // keep t, desired, measured for plots
  // Throws std::invalid_argument naming the field and the value.
  void validate() const;
};

struct Table2Row {
  std::string motion;  // triangle | nonperiodic | sines
  std::string method;  // without-mapping | with-mapping | preview
  runtime::LoopStats loop;  // the loop's own statistics: rmse_um, max_error_um over its tracking samples, ...
  double true_rms_um = 0;   // against the actuator's true displacement (no sensor)
  std::vector<double> t, desired, measured;  // keep_traces
};

struct Table2Result {
  io::ModelFile model;       // identified, rate-dependent
  io::ModelFile model_fast;  // identified, rate-independent, at the fastest record
  double fit_rms_um = 0, fit_max_um = 0;            // model on its records
  double fast_fit_rms_um = 0;
  std::string sign_pattern_slow, sign_pattern_fast;  // S_k signs at the slowest/fastest record's rate
  double sign_change_rate = 0;                       // rate where the conditioning changes (NaN: none)
  double z_low_um = 0, z_high_um = 0;               // the motions' range (model's major loop)
  std::vector<double> record_rates;                 // of the identification records
  std::vector<Table2Row> rows;
  const Table2Row* row(const std::string& motion, const std::string& method) const;
  // (rms without - rms with) / rms without (LoopStats::rmse_um), negative when the mapping helps (as in Table II)
  double reduction(const std::string& motion) const;
};

Table2Result table2(const Table2Options& options = {});

// The steps of table2() on any plant configuration (pihyst repro feedback uses them on a
// plant with a resonance and a sensor delay): the identification from the plant's records
// (model, model_fast, fits, z_low_um/z_high_um; no rows), and Table II's three motions in
// the identified range.
Table2Result identify_on_plant(const runtime::SimPlantConfig& plant, const Table2Options& options);
struct Table2Motions {
  runtime::TrajectorySpec triangle, nonperiodic, sines;
};
Table2Motions table2_motions(const Table2Result& identified, const Table2Options& options);

// One motion through the real loop on the plant: runtime::run_on_plant (runtime/plant_run.hpp).

}  // namespace pihyst::repro
