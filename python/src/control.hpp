#pragma once
// The loop's settings from Python mappings, under ffctl's key names (control.cpp).
#include "bindings.hpp"
#include "pihyst/runtime/control_config.hpp"
#include "pihyst/runtime/trajectory.hpp"

namespace pihyst::python {

// {"mode", "inject", "sensor_delay_samples", "low_pass_hz", "pid": {...}, "notch": {...},
// "ilc": {...}} as [control], [control.pid], [control.notch] and [ilc]; None: feed-forward.
// Checked with the loop's configuration (ControlConfig::validate) when it runs.
runtime::ControlConfig control_from_mapping(nb::handle control);
// {"kind", ...} as [trajectory] (kind "csv" takes the samples "t" and "z" themselves);
// validated (TrajectorySpec::validate).
runtime::TrajectorySpec trajectory_from_mapping(nb::handle trajectory);

}  // namespace pihyst::python
