#include "pihyst/identify_tool/identify_model.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "pihyst/identify/fit.hpp"
#include "pihyst/identify/layout.hpp"
#include "pihyst/text/input_range_text.hpp"
#include "pihyst/text/echo_text.hpp"
#include "pihyst/text/number_text.hpp"

namespace pihyst::identify_tool {
namespace {

namespace id = pihyst::identify;

id::FitMethod parse_fit_method(const std::string& m) {
  if (m == "constrained") return id::FitMethod::constrained;
  if (m == "output-error") return id::FitMethod::output_error;
  if (m == "rate") return id::FitMethod::rate;
  return id::FitMethod::equation_error;
}

id::Constraints parse_constraints(const std::string& c) {
  if (c == "kuhnen") return id::Constraints::kuhnen;
  if (c == "none") return id::Constraints::none;
  return id::Constraints::invertibility;
}

void one_of(const std::string& option, const std::string& v, std::initializer_list<const char*> choices) {
  std::string list;
  for (const char* c : choices) {
    if (v == c) return;
    list += (list.empty() ? "" : ", ") + std::string(c);
  }
  throw io::InputError(option + ": '" + text::echo_text(v) + "' is not one of " + list, option);
}

}  // namespace

void check_identify_settings(const IdentifySettings& o) {
  // (the tool's command line checks these too; other callers get the same refusals)
  one_of("--method", o.method, {"ls", "constrained", "output-error", "rate"});
  one_of("--layout", o.layout, {"one-sided", "uniform"});
  one_of("--constraints", o.constraints, {"invertibility", "kuhnen", "none"});
  one_of("--rate-signal", o.rate_signal, {"output", "input"});
  if (o.thresholds.empty() && (o.plays < 1 || o.plays > 200))
    throw io::InputError("--plays: " + std::to_string(o.plays) + " is outside [1, 200]", "--plays", no_index,
                     static_cast<double>(o.plays));
  if (o.dz_thresholds.empty() && (o.dead_zones < 1 || o.dead_zones > 50))
    throw io::InputError("--dead-zones: " + std::to_string(o.dead_zones) + " is outside [1, 50]", "--dead-zones", no_index,
                     static_cast<double>(o.dead_zones));
  if (o.max_evaluations < 1 || o.max_evaluations > 1000000)
    throw io::InputError("--max-evaluations: " + std::to_string(o.max_evaluations) + " is outside [1, 1000000]",
                     "--max-evaluations", no_index, o.max_evaluations);
  // Options that say the same thing twice must agree (no silent override).
  if (o.plays_given && !o.thresholds.empty() && o.thresholds.size() != o.plays)
    throw io::InputError("--plays " + std::to_string(o.plays) + " disagrees with the " +
                         std::to_string(o.thresholds.size()) + " --thresholds given (give one or the other)",
                     "--plays", no_index, static_cast<double>(o.plays));
  if (o.dead_zones_given && !o.dz_thresholds.empty() && o.dz_thresholds.size() != o.dead_zones)
    throw io::InputError("--dead-zones " + std::to_string(o.dead_zones) + " disagrees with the " +
                         std::to_string(o.dz_thresholds.size()) + " --dz-thresholds given (give one or the other)",
                     "--dead-zones", no_index, static_cast<double>(o.dead_zones));
  if (!(o.input_min < o.input_max))
    throw io::InputError("--input-min " + text::number_text(o.input_min) + " must be below --input-max " +
                         text::number_text(o.input_max),
                     "--input-min", no_index, o.input_min);
  one_of("--creep-weights", o.creep_weights, {"per-tau", "averaged"});
  one_of("--creep-source", o.creep_source, {"joint", "holds"});
  if (!(std::isfinite(o.creep_hold_settle) && o.creep_hold_settle >= 0))
    throw io::InputError("--creep-hold-settle " + text::number_text(o.creep_hold_settle) + " must be finite and >= 0 (s)",
                     "--creep-hold-settle", no_index, o.creep_hold_settle);
  if (o.creep > 200)
    throw io::InputError("--creep: " + std::to_string(o.creep) + " is outside [0, 200]", "--creep", no_index,
                     static_cast<double>(o.creep));
  if (o.creep == 0 && o.creep_source == "holds")
    throw io::InputError("--creep-source holds needs --creep N (the number of creep thresholds)", "--creep-source");
  if (o.creep == 0 && !o.creep_time_constants.empty())
    throw io::InputError("--creep-time-constants needs --creep N (the number of creep thresholds)", "--creep-time-constants");
  if (o.creep > 0 && o.method == "output-error")
    throw io::InputError("--creep " + std::to_string(o.creep) +
                         ": the output-error fit has no creep stage; use --method ls, constrained or rate",
                     "--creep", no_index, static_cast<double>(o.creep));
  for (std::size_t i = 0; i < o.creep_time_constants.size(); ++i)
    if (!(std::isfinite(o.creep_time_constants[i]) && o.creep_time_constants[i] > 0))
      throw io::InputError("--creep-time-constants: tau[" + std::to_string(i) + "] = " + text::number_text(o.creep_time_constants[i]) +
                           " must be finite and > 0 (s)",
                       "--creep-time-constants", i, o.creep_time_constants[i]);
  if (!(std::isfinite(o.creep_ridge) && o.creep_ridge >= 0))
    throw io::InputError("--creep-ridge " + text::number_text(o.creep_ridge) + " must be finite and >= 0", "--creep-ridge", no_index,
                     o.creep_ridge);
  for (double v : {o.dead_zone_weight, o.input_min, o.input_max})
    if (!std::isfinite(v)) throw io::InputError("identify: options must be finite numbers, got " + text::number_text(v), "", no_index, v);
  for (const auto* list : {&o.thresholds, &o.dz_thresholds})
    for (std::size_t i = 0; i < list->size(); ++i)
      if (!std::isfinite((*list)[i]))
        throw io::InputError(std::string(list == &o.thresholds ? "--thresholds" : "--dz-thresholds") + " " +
                             text::number_text((*list)[i]) + " is not a finite number",
                         list == &o.thresholds ? "--thresholds" : "--dz-thresholds", i, (*list)[i]);
}

identify::Record identify_record(const std::string& source, std::vector<double> t, std::vector<double> x,
                                 std::vector<double> z, std::vector<std::size_t> lines, const IdentifySettings& o) {
  auto where = [&](std::size_t i) {
    return i < lines.size() ? source + " line " + std::to_string(lines[i]) : source + " sample " + std::to_string(i);
  };
  if (z.size() != x.size() || (!t.empty() && t.size() != x.size()))
    throw io::InputError(source + ": columns of different lengths (t " + std::to_string(t.size()) + ", x " +
                         std::to_string(x.size()) + ", z " + std::to_string(z.size()) + ")",
                     "z", no_index, static_cast<double>(z.size()));
  for (std::size_t i = 0; i < x.size(); ++i)
    if (!(x[i] >= o.input_min && x[i] <= o.input_max))
      throw io::InputError(text::outside_input_range_text(where(i), x[i], o.input_min, o.input_max) + " (--input-min/--input-max)",
                       "x", i, x[i]);
  for (std::size_t i = 0; i < z.size(); ++i)
    if (!std::isfinite(z[i])) throw io::InputError(where(i) + ", column z: " + text::number_text(z[i]) + " is not a finite number", "z", i, z[i]);
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (!std::isfinite(t[i])) throw io::InputError(where(i) + ", column t: " + text::number_text(t[i]) + " is not a finite number", "t", i, t[i]);
    if (i > 0 && !(t[i] > t[i - 1]))
      throw io::InputError(where(i) + ", column t: " + text::number_text_apart(t[i], t[i - 1]) + " is not after the previous t = " +
                           text::number_text_apart(t[i - 1], t[i]) + " (time must increase)",
                       "t", i, t[i]);
  }
  id::Record r;
  r.source = source;
  r.t = std::move(t);
  r.x = std::move(x);
  r.z = std::move(z);
  r.lines = std::move(lines);
  return r;
}

IdentifiedModel identify_model(const std::vector<identify::Record>& recs, const IdentifySettings& o,
                               const std::string& data, const std::string& model_source) {
  check_identify_settings(o);
  const id::FitMethod method = parse_fit_method(o.method);
  double z_max = -HUGE_VAL;
  for (const id::Record& r : recs)
    for (double z : r.z) z_max = std::max(z_max, z);
  if (method == id::FitMethod::rate)
    for (const id::Record& r : recs)
      if (r.t.size() != r.x.size())
        throw io::InputError("identify (" + data + "): " + r.source + ": --method rate needs the time column t", "t");

  id::FitOptions fo;
  fo.input_min = o.input_min;
  fo.input_max = o.input_max;
  try {
    fo.play_thresholds = o.thresholds.empty()
                             ? id::play_thresholds(o.layout == "uniform" ? id::Layout::uniform : id::Layout::one_sided,
                                                   o.plays, o.input_min, o.input_max)
                             : o.thresholds;
    fo.dz_output_thresholds =
        o.dz_thresholds.empty() ? id::dead_zone_output_thresholds(o.dead_zones, z_max) : o.dz_thresholds;
  } catch (const id::FitError& e) {
    throw io::InputError(std::string("identify: ") + e.what() + " (data: " + data + ")", e.field(), e.index(), e.value());
  }
  if (o.creep > 0) {
    try {
      fo.creep.thresholds = o.creep == fo.play_thresholds.size()
                                ? fo.play_thresholds
                                : id::play_thresholds(o.layout == "uniform" ? id::Layout::uniform : id::Layout::one_sided,
                                                      o.creep, o.input_min, o.input_max);
    } catch (const id::FitError& e) {
      throw io::InputError(std::string("identify: --creep: ") + e.what(), e.field(), e.index(), e.value());
    }
    fo.creep.time_constants = o.creep_time_constants.empty() ? std::vector<double>{1e-3, 1e-2, 1e-1, 1.0, 10.0}
                                                             : o.creep_time_constants;
    fo.creep.averaged = o.creep_weights == "averaged";
    fo.creep.ridge = o.creep_ridge;
    fo.creep.hold_settle_s = o.creep_hold_settle;
    fo.creep.source = o.creep_source == "holds" ? id::CreepFitOptions::Source::holds : id::CreepFitOptions::Source::joint;
    for (const id::Record& r : recs) {  // creep's coefficients need one sample period (named by line)
      if (r.t.size() != r.x.size())
        throw io::InputError("identify (" + data + "): " + r.source + ": --creep needs the time column t", "t");
      const text::UniformPeriod u = text::uniform_period(r.t);
      if (!u.uniform())
        throw io::InputError(r.source + (u.bad < r.lines.size() ? " line " + std::to_string(r.lines[u.bad]) : " sample " + std::to_string(u.bad)) +
                             ", column t: the step " + text::number_text(u.bad_step) + " s differs from the mean sample period " +
                             text::number_text(u.period) + " s by more than 1 % (--creep needs a uniform time column)",
                         "t", u.bad, u.bad_step);
    }
  }
  fo.dead_zone_first_weight = o.dead_zone_weight;
  fo.constraints = parse_constraints(o.constraints);
  fo.free_thresholds = o.free_thresholds;
  fo.max_evaluations = o.max_evaluations;
  fo.rate_signal = o.rate_signal == "input" ? id::RateSignal::input : id::RateSignal::output;
  fo.progress = o.progress;

  IdentifiedModel out;
  id::FittedModel& m = out.fit;
  try {
    m = id::fit(method, recs, fo);
  } catch (const id::FitError& e) {
    // the data's or the options' fault: bad input, like every bad input; a failed solve: not
    const std::string msg = "identify (" + data + "): " + e.what();
    if (e.kind() == id::FitError::Kind::result) throw std::runtime_error(msg);
    throw io::InputError(msg, e.field(), e.index(), e.value());
  }

  io::ModelFile& mf = out.model;
  mf.name = o.name;
  mf.description = "identified by pihyst identify --method " + o.method + " from " + data;
  static_cast<OwnedModel<double>&>(mf) = m;  // play, dead zone, input range
  if (method == id::FitMethod::rate) {
    mf.rate_slopes = m.rate_slopes;
    const auto& t0 = recs.front().t;
    std::vector<double> dt;
    for (std::size_t i = 1; i < t0.size(); ++i) dt.push_back(t0[i] - t0[i - 1]);
    std::nth_element(dt.begin(), dt.begin() + static_cast<std::ptrdiff_t>(dt.size() / 2), dt.end());
    mf.rate.sample_period = dt[dt.size() / 2];
    mf.rate.source = o.rate_signal == "input" ? RateSource::input : RateSource::desired_output;
  }
  (void)io::parse_model(io::to_toml(mf), model_source);  // the file must load back (validation of the result)
  return out;
}

nlohmann::json identify_json(const IdentifiedModel& im, const IdentifySettings& o, std::size_t records) {
  using nlohmann::json;
  const id::FittedModel& m = im.fit;
  json j;
  j["samples"] = m.report.samples;
  j["records"] = records;
  j["rms_error"] = m.report.rms_error;
  j["max_error"] = m.report.max_error;
  j["well_conditioned"] = m.report.well_conditioned;
  j["method"] = o.method;
  j["sign_pattern"] = m.report.sign_pattern;
  j["cumulative_sums"] = m.report.cumulative;
  j["equation_error_rms"] = m.report.equation_rms;
  j["condition_number"] = m.report.condition_number;
  j["parameters"] = m.report.parameters;
  j["solver"] = m.report.solver;
  j["play_thresholds"] = m.play_thresholds;
  j["play_weights"] = m.play_weights;
  if (o.method == "rate") {
    j["rate_slopes"] = m.rate_slopes;
    j["record_velocities"] = m.report.record_velocities;
    j["sign_change_velocity"] = std::isnan(m.report.sign_change_velocity) ? json(nullptr)
                                                                           : json(m.report.sign_change_velocity);
  }
  if (m.has_creep()) {
    j["creep_thresholds"] = m.creep_thresholds;
    j["creep_time_constants"] = m.creep_time_constants;
    j["creep_weights"] = m.creep_weights;
    j["creep_weight_form"] = o.creep_weights;
    j["creep_source"] = m.report.creep_source;
    j["creep_holds"] = m.report.creep_holds;
    j["creep_hold_seconds"] = m.report.creep_hold_seconds;
  }
  j["warnings"] = m.report.warnings;
  j["dead_zone_thresholds"] = m.dz_thresholds;
  j["dead_zone_weights"] = m.dz_weights;
  j["units"] = "um";
  return j;
}

}  // namespace pihyst::identify_tool
