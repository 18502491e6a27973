#pragma once
// The bits of a trace sample's flags (TraceSample::flags, the LCM trace), by name.
#include <cstddef>
#include <cstdint>
#include <iterator>

namespace pihyst::runtime {

// Bits of TraceSample::flags.
enum TraceFlag : std::uint32_t {
  trace_tracking = 1u << 0,         // running, and the previous sample was too
  trace_disarmed = 1u << 1,
  trace_faulted = 1u << 2,
  trace_stopping = 1u << 3,
  trace_fault_event = 1u << 4,      // a fault was raised at this sample
  trace_clamped_low = 1u << 5,      // compensator or safety clamp
  trace_clamped_high = 1u << 6,
  trace_slew_limited = 1u << 7,
  trace_no_reading = 1u << 8,       // no valid fresh reading this sample
  trace_late_reading = 1u << 9,
  trace_saturated_reading = 1u << 10,
  trace_setpoint_rejected = 1u << 11,
  trace_overrun = 1u << 12,         // the previous sample finished after this one's deadline
  trace_output_disabled = 1u << 13, // amplifier disabled (D/A untrustworthy)
  trace_trajectory_switch = 1u << 14,
  trace_weights_held = 1u << 15,    // rate law gave non-invertible weights; last ones kept
  trace_periods_skipped = 1u << 16, // OverrunPolicy::skip skipped periods before this sample
  trace_reading_lags = 1u << 17,    // the reading answers an older command: not tracking
  trace_stop_cut = 1u << 18,        // the stop ramp was cut short (max_stop_s or a second request)
  trace_rate_beyond_range = 1u << 19,  // the rate was beyond the rate law's range: weights at max_rate
};

// The flags by name, bit i at index i (`ffctl --list-trace-flags`; docs/ffctl.md is checked against it).
struct TraceFlagName {
  TraceFlag flag;
  const char* name;
};
inline constexpr TraceFlagName trace_flag_names[] = {
    {trace_tracking, "tracking"},
    {trace_disarmed, "disarmed"},
    {trace_faulted, "faulted"},
    {trace_stopping, "stopping"},
    {trace_fault_event, "fault_event"},
    {trace_clamped_low, "clamped_low"},
    {trace_clamped_high, "clamped_high"},
    {trace_slew_limited, "slew_limited"},
    {trace_no_reading, "no_reading"},
    {trace_late_reading, "late_reading"},
    {trace_saturated_reading, "saturated_reading"},
    {trace_setpoint_rejected, "setpoint_rejected"},
    {trace_overrun, "overrun"},
    {trace_output_disabled, "output_disabled"},
    {trace_trajectory_switch, "trajectory_switch"},
    {trace_weights_held, "weights_held"},
    {trace_periods_skipped, "periods_skipped"},
    {trace_reading_lags, "reading_lags"},
    {trace_stop_cut, "stop_cut"},
    {trace_rate_beyond_range, "rate_beyond_range"},
};
constexpr bool trace_flag_names_in_bit_order() {
  for (std::size_t i = 0; i < std::size(trace_flag_names); ++i)
    if (trace_flag_names[i].flag != (1u << i)) return false;
  return true;
}
static_assert(trace_flag_names_in_bit_order(), "trace_flag_names: one entry per bit, in bit order");
static_assert(std::size(trace_flag_names) == 20, "a new TraceFlag needs its name in trace_flag_names");

}  // namespace pihyst::runtime
