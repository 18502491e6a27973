#pragma once
// The loop's statistics as JSON: the one spelling of their keys, for ffctl's
// --summary json (ffctl.hpp's summary_json) and pihyst repro table2's rows.
#include <nlohmann/json.hpp>

#include "pihyst/runtime/loop.hpp"

namespace pihyst::runtime {

// samples, tracking_samples, overruns, skipped_periods, rmse_um, max_error_um,
// trace_dropped, faults, fault_events [{code, sample, t_s}], slew_limited_samples,
// clamped_samples, weights_held_samples, rate_beyond_range_samples, final_state; with more than one axis, axes [{axis,
// tracking_samples, rmse_um, max_error_um, *_samples, ilc_*}] (the top-level ones are axis 0's).
nlohmann::json loop_stats_json(const LoopStats& s);

}  // namespace pihyst::runtime
