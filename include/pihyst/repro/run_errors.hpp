#pragma once
// The error figures of an off-line run over a window of samples [from, to), the one home
// of the studies' rms (pihyst repro feedback, pihyst repro xy; docs/feedback.md):
//   measured: the loop's aligned error of its tracking samples (desired − reading);
//   true:     the true displacement against the set-point of the same sample;
//   sensor floor: each reading against the true displacement it reports (delay samples
//             earlier), the rms the measured error cannot go below.
// Not real-time.
#include <cstddef>
#include <cstdint>

#include "pihyst/runtime/plant_run.hpp"

namespace pihyst::repro {

struct WindowErrors {
  double rms_measured_um = 0, rms_true_um = 0, max_true_um = 0;  // NaN: no sample in the window
};
WindowErrors window_errors(const runtime::PlantRun& run, std::int64_t from, std::int64_t to);
double sensor_floor(const runtime::PlantRun& run, std::int64_t from, std::int64_t to, int delay_samples);

// One axis of a run of many axes as a one-axis run: its trace samples (the axis's values
// and flags) and its truth.
runtime::PlantRun axis_run(const runtime::CoupledPlantRun& run, std::size_t axis);

}  // namespace pihyst::repro
