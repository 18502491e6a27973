#include "pihyst/runtime/stats_json.hpp"

#include <cmath>

namespace pihyst::runtime {

nlohmann::json loop_stats_json(const LoopStats& s) {
  nlohmann::json events = nlohmann::json::array();
  for (std::size_t i = 0; i < s.recorded_fault_events(); ++i) {
    const FaultEvent& e = s.fault_events[i];
    events.push_back({{"code", fault_code_name(e.code)}, {"sample", e.sample}, {"t_s", static_cast<double>(e.sample) * s.period_s}});
    if (s.axes.size() > 1) events.back()["axis"] = e.axis < 0 ? nlohmann::json(nullptr) : nlohmann::json(e.axis);
  }
  nlohmann::json j = {{"samples", s.samples},
          {"tracking_samples", s.tracking_samples},
          {"overruns", s.overruns},
          {"skipped_periods", s.skipped_periods},
          {"rmse_um", s.rmse_um},
          {"max_error_um", s.max_error_um},
          {"trace_dropped", s.trace_dropped},
          {"faults", s.faults},
          {"fault_events", events},
          {"slew_limited_samples", s.slew_limited},
          {"clamped_samples", s.clamped},
          {"weights_held_samples", s.weights_held},
          {"rate_beyond_range_samples", s.rate_beyond_range},
          {"final_state", loop_state_name(s.final_state)},
          {"stop", {{"end", stop_end_name(s.stop_end)}, {"s", static_cast<double>(s.stop_samples) * s.period_s}}},
          {"control",
           {{"mode", control_mode_name(s.control.mode)},
            {"inject", control_inject_name(s.control.inject)},
            {"feedback_output", s.control.feedback_output},
            {"integrator", s.control.integrator},
            {"ilc_enabled", s.control.ilc_enabled},
            {"ilc_iterations", s.control.ilc_iterations},
            {"ilc_period_rms_um", s.control.ilc_period_rms_um},
            {"ilc_state", control::ilc_state_name(s.control.ilc_state)},
            {"ilc_holds", s.control.ilc_holds}}},
          {"catch_up", {{"count", s.catch_up_samples}, {"max_us", s.catch_up_max_us}}}};
  // The value held on /dev/cpu_dma_latency; null when off or refused (then the warning says why).
  j["cpu_dma_latency_us"] = s.cpu_dma_latency_us >= 0 ? nlohmann::json(s.cpu_dma_latency_us) : nlohmann::json(nullptr);
  // Step trajectories: the hold drift per hold (null: too short or not reached) and its largest magnitude.
  if (s.holds > 0) {
    nlohmann::json d = nlohmann::json::array();
    double worst = 0;
    for (std::size_t i = 0; i < s.holds && i < s.hold_drift_um.size(); ++i) {
      const double v = s.hold_drift_um[i];
      d.push_back(std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v));
      if (std::fabs(v) > worst) worst = std::fabs(v);
    }
    j["hold_drift_um"] = d;
    j["hold_drift_max_um"] = worst;
  }
  if (!s.cpu_dma_latency_warning.empty()) j["cpu_dma_latency_warning"] = s.cpu_dma_latency_warning;
  // More than one axis: each axis's statistics (the top-level ones are axis 0's).
  if (s.axes.size() > 1) {
    nlohmann::json axes = nlohmann::json::array();
    for (std::size_t i = 0; i < s.axes.size(); ++i) {
      const AxisStats& a = s.axes[i];
      axes.push_back({{"axis", i},
                      {"tracking_samples", a.tracking_samples},
                      {"rmse_um", a.rmse_um},
                      {"max_error_um", a.max_error_um},
                      {"slew_limited_samples", a.slew_limited},
                      {"clamped_samples", a.clamped},
                      {"weights_held_samples", a.weights_held},
                      {"rate_beyond_range_samples", a.rate_beyond_range},
                      {"ilc_iterations", a.control.ilc_iterations},
                      {"ilc_period_rms_um", a.control.ilc_period_rms_um},
                      {"ilc_state", control::ilc_state_name(a.control.ilc_state)}});
    }
    j["axes"] = axes;
  }
  return j;
}

}  // namespace pihyst::runtime
