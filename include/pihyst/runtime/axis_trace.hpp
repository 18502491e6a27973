#pragma once
// The per-axis trace of a loop of more than one axis: one record per sample holding
// every axis's values, so a consumer never sees part of a sample. The loop's TraceSample ring
// (loop.hpp, the LCM trace_batch_t) stays axis 0's; this ring is beside it, A > 1 only.
// Not published over LCM yet: the plan is a new message type (an axis_trace_batch_t beside
// trace_batch_t, with n_axes and per-axis arrays of these fields, and a fingerprint the
// decoder checks), filled from this ring by ffctl's publisher as trace_batch_t is from the
// TraceSample ring; trace_batch_t itself stays as it is.
#include <array>
#include <cstdint>

#include "pihyst/runtime/axis_pipeline.hpp"

namespace pihyst::runtime {

// One axis in one sample: TraceSample's fields for that axis.
struct AxisTraceValues {
  double desired_um = 0;
  double command_v = 0;    // what the axis's D/A holds after the sample
  double measured_um = 0;  // NaN: no valid reading
  double model_um = 0;
  double error_um = 0;     // NaN: no valid reading
  std::uint32_t flags = 0; // this axis's TraceFlag bits (reading, limits, tracking, switch)
};

struct AxisTraceRecord {
  std::int64_t index = 0;
  std::int64_t t_ns = 0;         // nominal sample time (CLOCK_MONOTONIC)
  std::uint32_t loop_flags = 0;  // the loop's own bits (state, fault event, overrun, output disabled)
  std::uint32_t axes = 0;        // axis[0..axes) are valid
  std::array<AxisTraceValues, max_loop_axes> axis{};
};

}  // namespace pihyst::runtime
