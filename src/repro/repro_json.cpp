#include "pihyst/repro/repro_json.hpp"

#include <cmath>
#include <vector>

#include "pihyst/io/preview_json.hpp"
#include "pihyst/paper.hpp"
#include "pihyst/runtime/stats_json.hpp"

namespace pihyst::repro {

using nlohmann::json;

json eq9_json(const std::string& figure, const Eq9Result& r) {
  json j;
  j["figure"] = figure;
  j["weights"] = std::vector<double>(paper::sec2_weights.begin(), paper::sec2_weights.end());
  j["thresholds"] = std::vector<double>(paper::sec2_thresholds.begin(), paper::sec2_thresholds.end());
  j["cumulative_sums"] = r.cumulative_sums;
  if (figure == "eq9") {
    j["w_inverse"] = r.w_inverse;
    j["r_inverse"] = r.r_inverse;
  }
  j["max_roundtrip_error"] = r.max_roundtrip_error;
  j["samples"] = r.x.size();
  j["path"] = "0->10->0->10->0, step 1e-3";
  return j;
}

json fig11_json(const Fig11Result& r) {
  json j;
  j["figure"] = "fig11";
  j["rms_with_mapping"] = r.rms_with_mapping;
  j["max_with_mapping"] = r.max_with_mapping;
  j["rms_without_mapping"] = r.rms_without_mapping;
  j["max_without_mapping"] = r.max_without_mapping;
  j["x_range_without_mapping"] = {r.x_min_without_mapping, r.x_max_without_mapping};
  j["samples"] = r.x_path.size();
  j["units"] = "um";
  j["path"] = "0->10->0->10->0->10->0 V, step 1e-3";
  return j;
}

json nonperiodic_json(std::uint64_t seed, const NonperiodicResult& r) {
  auto err = [](const MethodError& e) { return json{{"rms", e.rms}, {"max", e.max}}; };
  json j;
  j["figure"] = "nonperiodic";
  j["seed"] = seed;
  j["samples"] = r.z_desired.size();
  j["units"] = "um";
  j["classical"] = err(r.classical);
  j["singularity_free"] = err(r.singularity_free);
  j["singularity_free"]["loop"] = {r.loop_bottom, r.loop_top};
  j["preview"] = err(r.preview);
  j["preview"].update(io::preview_json(r.preview_status));
  j["rms_ratio_classical_to_preview"] = r.classical.rms / r.preview.rms;
  return j;
}

namespace {

// Table II of the paper (measured on the P-885.50 stack): rms and max error, µm.
struct PaperRow {
  const char* motion;
  double rms_without, max_without, rms_with, max_with;
};
constexpr PaperRow paper_rows[] = {
    {"triangle", 0.2580, 0.5478, 0.1544, 0.4222},
    {"nonperiodic", 0.2267, 0.4959, 0.1328, 0.3473},
    {"sines", NAN, NAN, 0.14436, NAN},
};

json number_or_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

}  // namespace

json feedback_json(std::uint64_t seed, const FeedbackStudy& st) {
  json rows = json::array();
  for (const auto& r : st.rows) {
    json j = {{"motion", r.motion},
              {"config", r.config},
              {"window_s", {r.window_start_s, r.window_end_s}},
              {"rms_measured_um", r.rms_measured_um},
              {"rms_true_um", r.rms_true_um},
              {"max_true_um", r.max_true_um},
              {"sensor_floor_um", r.sensor_floor_um}};
    if (r.ilc_periods > 0) {
      j["ilc_periods"] = r.ilc_periods;
      j["ilc_holds"] = r.ilc_holds;
    }
    if (r.motion == "step-disturbance") {
      j["settle_step_s"] = r.settle_step_s >= 0 ? json(r.settle_step_s) : json(nullptr);
      j["settle_disturbance_s"] = r.settle_disturbance_s >= 0 ? json(r.settle_disturbance_s) : json(nullptr);
    }
    rows.push_back(j);
  }
  json out = {{"figure", "feedback"},
              {"seed", seed},
              {"units", "um"},
              {"plant",
               {{"natural_frequency_hz", st.plant.natural_frequency_hz},
                {"damping_ratio", st.plant.damping_ratio},
                {"sensor_delay_samples", st.plant.sensor_delay_samples},
                {"creep", st.plant.creep.enabled}}},
              {"controllers",
               {{"ff+pid", {{"kp", st.ff_pid.pid.kp}, {"ki", st.ff_pid.pid.ki}}},
                {"learning",
                 {{"kp", st.ff_pid_learning.pid.kp},
                  {"ki", st.ff_pid_learning.pid.ki},
                  {"ilc_gain", st.ilc.gain},
                  {"ilc_lead_samples", st.ilc.lead_samples},
                  {"ilc_q_taps", st.ilc.q_taps},
                  {"ilc_q_cutoff_hz", st.ilc.q_cutoff_hz}}}}},
              {"sensor_floor_um", st.sensor_floor_um},
              {"settle_band_um", st.settle_band_um},
              {"z_range_um", {st.z_low_um, st.z_high_um}},
              {"rows", rows}};
  return out;
}

json scan_speed_json(std::uint64_t seed, const ScanSpeedStudy& st) {
  json rows = json::array();
  for (const auto& r : st.rows) {
    json j = {{"motion", r.motion},
              {"config", r.config},
              {"ilc_periods", r.ilc_periods},
              {"window_s", {r.window_start_s, r.window_end_s}},
              {"rms_measured_um", number_or_null(r.rms_measured_um)},
              {"rms_true_um", number_or_null(r.rms_true_um)},
              {"max_true_um", number_or_null(r.max_true_um)},
              {"sensor_floor_um", number_or_null(r.sensor_floor_um)}};
    if (r.ilc_periods > 0) j["ilc_holds"] = r.ilc_holds;
    rows.push_back(j);
  }
  const ScanSpeedDynamics& d = st.dynamics;
  const runtime::IlcConfig& ilc = st.learning.ilc;
  return {{"figure", "scan-speed"},
          {"seed", seed},
          {"units", "um"},
          {"plant",
           {{"natural_frequency_hz", st.plant.natural_frequency_hz},
            {"damping_ratio", st.plant.damping_ratio},
            {"sensor_delay_samples", st.plant.sensor_delay_samples},
            {"max_rate_v_per_s", st.plant.max_rate_v_per_s},
            {"creep", st.plant.creep.enabled}}},
          {"model_max_rate", number_or_null(st.model.rate.max_rate)},
          {"dynamics",
           {{"natural_frequency_hz", d.natural_frequency_hz},
            {"damping_ratio", d.damping_ratio},
            {"delay_samples", d.delay_samples},
            {"natural_frequency_se_hz", d.natural_frequency_se_hz},
            {"rms_residual_um", d.rms_residual_um},
            {"rms_dynamic_um", d.rms_dynamic_um}}},
          {"controllers",
           {{"ff+pid", {{"kp", st.ff_pid.pid.kp}, {"ki", st.ff_pid.pid.ki}}},
            {"ff+pid+ilc",
             {{"kp", st.learning.pid.kp},
              {"ki", st.learning.pid.ki},
              {"ilc_gain", ilc.gain},
              {"ilc_lead_samples", ilc.lead_samples},
              {"ilc_q_taps", ilc.q_taps},
              {"ilc_q_cutoff_hz", ilc.q_cutoff_hz},
              {"ilc_plant_resonance_hz", ilc.plant_resonance_hz},
              {"ilc_plant_damping", ilc.plant_damping}}}}},
          {"z_range_um", {st.z_low_um, st.z_high_um}},
          {"rows", rows}};
}

json table2_json(const Table2Options& opt, const Table2Result& r) {
  json j;
  j["figure"] = "table2";
  j["seed"] = opt.seed;
  j["units"] = "um";
  j["error"] = "desired - measured (interferometer noise and quantisation included); true_rmse_um: against the true displacement";
  j["identification"] = {
      {"records_input_triangle_hz", opt.identification_hz},
      {"record_rates_um_per_s", r.record_rates},
      {"play_thresholds", r.model.play_thresholds},
      {"dz_thresholds", r.model.dz_thresholds},
      {"dead_zones", opt.dead_zones},
      {"fit_rms", r.fit_rms_um},
      {"fit_max", r.fit_max_um},
      {"fastest_record_fit_rms", r.fast_fit_rms_um},
      {"sign_pattern_slowest", r.sign_pattern_slow},
      {"sign_pattern_fastest", r.sign_pattern_fast},
      {"sign_change_rate_um_per_s", number_or_null(r.sign_change_rate)},
      {"motion_range", {r.z_low_um, r.z_high_um}},
  };
  json rows = json::array();
  for (const Table2Row& row : r.rows) {
    json jr = runtime::loop_stats_json(row.loop);  // the keys of ffctl's summary
    jr["motion"] = row.motion;
    jr["method"] = row.method;
    jr["true_rmse_um"] = row.true_rms_um;
    rows.push_back(jr);
  }
  j["rows"] = rows;
  json red, paper;
  for (const PaperRow& p : paper_rows) {
    red[p.motion] = number_or_null(r.reduction(p.motion));
    paper[p.motion] = {{"rms_without", number_or_null(p.rms_without)},
                       {"max_without", number_or_null(p.max_without)},
                       {"rms_with", p.rms_with},
                       {"max_with", number_or_null(p.max_with)},
                       {"reduction", number_or_null((p.rms_with - p.rms_without) / p.rms_without)}};
  }
  j["reduction_with_mapping"] = red;
  j["paper"] = paper;
  return j;
}

json xy_json(std::uint64_t seed, const XyStudy& st) {
  const auto matrix = [](const std::vector<double>& k) {
    const auto a = static_cast<std::size_t>(std::llround(std::sqrt(static_cast<double>(k.size()))));
    json m = json::array();
    for (std::size_t i = 0; i < a; ++i) {
      json row = json::array();
      for (std::size_t j = 0; j < a; ++j) row.push_back(k[i * a + j]);
      m.push_back(row);
    }
    return m;
  };
  json rows = json::array();
  for (const XyRow& r : st.rows) {
    json j = {{"config", r.config},
              {"axis", r.axis},
              {"motion", r.motion},
              {"window_s", {r.window_start_s, r.window_end_s}},
              {"rms_true_um", number_or_null(r.rms_true_um)},
              {"rms_measured_um", number_or_null(r.rms_measured_um)},
              {"max_true_um", r.max_true_um},
              {"sensor_floor_um", number_or_null(r.sensor_floor_um)}};
    if (r.ilc_periods > 0) j["ilc_periods"] = r.ilc_periods;
    rows.push_back(j);
  }
  json off = json::array();
  for (std::size_t i = 0; i < 2; ++i)
    for (std::size_t j = 0; j < 2; ++j)
      if (i != j) off.push_back(std::fabs(st.coupling_identified[i * 2 + j] - st.coupling_true[i * 2 + j]));
  return {{"figure", "xy"},
          {"seed", seed},
          {"units", "um"},
          {"axes", {"x", "y"}},
          {"plant",
           {{"natural_frequency_hz", st.plant[0].natural_frequency_hz},
            {"damping_ratio", st.plant[0].damping_ratio},
            {"sensor_delay_samples", st.plant[0].sensor_delay_samples},
            {"creep", st.plant[0].creep.enabled}}},
          {"raster",
           {{"line_rate_hz", st.line_rate_hz},
            {"lines", st.lines},
            {"frame_samples", st.frame_samples},
            {"z_range_um", {st.z_min_um, st.z_max_um}}}},
          {"coupling_true", matrix(st.coupling_true)},
          {"coupling_identified", matrix(st.coupling_identified)},
          {"coupling_off_diagonal_error", off},
          {"coupling_condition_number", st.coupling_condition_number},
          {"fit_rms_um", st.fit_rms_um},
          {"rows", rows}};
}

}  // namespace pihyst::repro
