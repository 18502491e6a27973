#include "pihyst/identify_tool/identify_model.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <stdexcept>

#include "pihyst/identify/creep_holds.hpp"
#include "pihyst/identify/fit.hpp"
#include "pihyst/identify/layout.hpp"
#include "pihyst/compensator.hpp"
#include "pihyst/offline/trajectory_tools.hpp"
#include "pihyst/text/error_text.hpp"
#include "pihyst/text/sample_period.hpp"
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

void one_of(const std::string& option, const std::string& v, const std::vector<std::string>& choices) {
  std::string list;
  for (const std::string& c : choices) {
    if (v == c) return;
    list += (list.empty() ? "" : ", ") + c;
  }
  throw io::InputError(option + ": '" + text::echo_text(v) + "' is not one of " + list, option);
}

}  // namespace

void check_identify_settings(const IdentifySettings& o) {
  // (the tool's command line checks these too; other callers get the same refusals)
  using C = IdentifyChoices;
  one_of("--method", o.method, C::method);
  one_of("--layout", o.layout, C::layout);
  one_of("--constraints", o.constraints, C::constraints);
  one_of("--rate-signal", o.rate_signal, C::rate_signal);
  if (o.thresholds.empty() && (o.plays < 1 || o.plays > C::max_plays))
    throw io::InputError("--plays: " + std::to_string(o.plays) + " is outside [1, " + std::to_string(C::max_plays) + "]",
                         "--plays", no_index, static_cast<double>(o.plays));
  if (o.dz_thresholds.empty() && (o.dead_zones < 1 || o.dead_zones > C::max_dead_zones))
    throw io::InputError("--dead-zones: " + std::to_string(o.dead_zones) + " is outside [1, " +
                             std::to_string(C::max_dead_zones) + "]",
                         "--dead-zones", no_index, static_cast<double>(o.dead_zones));
  if (o.max_evaluations < 1 || o.max_evaluations > C::max_evaluations)
    throw io::InputError("--max-evaluations: " + std::to_string(o.max_evaluations) + " is outside [1, " +
                             std::to_string(C::max_evaluations) + "]",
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
  if (!std::isnan(o.input_min) && !std::isnan(o.input_max) && !(o.input_min < o.input_max))
    throw io::InputError("--input-min " + text::number_text(o.input_min) + " must be below --input-max " +
                         text::number_text(o.input_max),
                     "--input-min", no_index, o.input_min);
  if (!std::isnan(o.skip_start) && !(std::isfinite(o.skip_start) && o.skip_start >= 0))
    throw io::InputError("--skip-start " + text::number_text(o.skip_start) + " must be finite and >= 0 (s)", "--skip-start",
                         no_index, o.skip_start);
  if (!std::isnan(o.z_offset) && !(std::isfinite(o.z_offset) && std::fabs(o.z_offset) <= io::max_output_offset))
    throw io::InputError("--z-offset " + text::number_text(o.z_offset) + " must be a finite number within +-" +
                             text::number_text(io::max_output_offset) + " (um)",
                         "--z-offset", no_index, o.z_offset);
  one_of("--creep-weights", o.creep_weights, C::creep_weights);
  one_of("--creep-source", o.creep_source, C::creep_source);
  if (!(std::isfinite(o.creep_hold_settle) && o.creep_hold_settle >= 0))
    throw io::InputError("--creep-hold-settle " + text::number_text(o.creep_hold_settle) + " must be finite and >= 0 (s)",
                     "--creep-hold-settle", no_index, o.creep_hold_settle);
  if (o.creep > C::max_creep)
    throw io::InputError("--creep: " + std::to_string(o.creep) + " is outside [0, " + std::to_string(C::max_creep) + "]",
                         "--creep", no_index, static_cast<double>(o.creep));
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
  for (double v : {o.dead_zone_weight, std::isnan(o.input_min) ? 0.0 : o.input_min, std::isnan(o.input_max) ? 0.0 : o.input_max})
    if (!std::isfinite(v)) throw io::InputError("identify: options must be finite numbers, got " + text::number_text(v), "", no_index, v);
  if (o.auto_structure) {
    // --auto chooses these itself: giving one too would say two things at once
    const auto given = [](const char* option) {
      throw io::InputError(std::string("--auto chooses ") + option + " itself; leave " + option + " out (or leave out --auto)",
                           option);
    };
    if (o.plays_given) given("--plays");
    if (o.dead_zones_given) given("--dead-zones");
    if (!o.thresholds.empty()) given("--thresholds");
    if (!o.dz_thresholds.empty()) given("--dz-thresholds");
    if (o.creep > 0) given("--creep");
    if (o.creep_source != "joint") given("--creep-source");
    if (o.layout != "one-sided") given("--layout");
    if (o.method != "ls" && o.method != "constrained")
      throw io::InputError("--auto: --method " + o.method + " is not searched (--auto fits with ls or constrained)", "--method");
  }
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
  // (a range left to the records is checked once all are read, in identify_model)
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (!std::isfinite(x[i]))
      throw io::InputError(where(i) + ", column x: " + text::number_text(x[i]) + " is not a finite number", "x", i, x[i]);
    const bool low = x[i] < o.input_min, high = x[i] > o.input_max;  // false against NaN: not given
    if (!low && !high) continue;
    if (!std::isnan(o.input_min) && !std::isnan(o.input_max))
      throw io::InputError(text::outside_input_range_text(where(i), x[i], o.input_min, o.input_max) + " (--input-min/--input-max)",
                           "x", i, x[i]);
    throw io::InputError(where(i) + ", column x: " + text::number_text(x[i]) + " V is " +
                             (low ? "below --input-min " + text::number_text(o.input_min)
                                  : "above --input-max " + text::number_text(o.input_max)) +
                             " V",
                         "x", i, x[i]);
  }
  for (std::size_t i = 0; i < z.size(); ++i)
    if (!std::isfinite(z[i])) throw io::InputError(where(i) + ", column z: " + text::number_text(z[i]) + " is not a finite number", "z", i, z[i]);
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (!std::isfinite(t[i])) throw io::InputError(where(i) + ", column t: " + text::number_text(t[i]) + " is not a finite number", "t", i, t[i]);
    if (i > 0 && !(t[i] > t[i - 1]))
      throw io::InputError(where(i) + ", " + text::time_not_after_text(t[i], t[i - 1]), "t", i, t[i]);
  }
  id::Record r;
  r.source = source;
  r.t = std::move(t);
  r.x = std::move(x);
  r.z = std::move(z);
  r.lines = std::move(lines);
  return r;
}

namespace {

double largest_threshold(const std::vector<double>& r) { return r.empty() ? 0.0 : r.back(); }

}  // namespace

std::vector<OffsetCandidate> offset_candidates(const std::vector<identify::Record>& recs, const IdentifySettings& o) {
  if (!std::isnan(o.z_offset)) return {{o.z_offset, "given"}};
  // The sensor's reading at the plays' zero state: none (a record referenced to 0), the
  // first reading of a record that starts at x = 0 (it starts there), or the lowest
  // reading (the major loop's bottom stands in for a record that starts elsewhere); the
  // fit decides between them. A candidate within 1 % of the span of 0 is noise on 0.
  std::vector<OffsetCandidate> out = {{0.0, "none"}};
  if (recs.empty() || recs.front().x.empty()) return out;
  double zlo = HUGE_VAL, zhi = -HUGE_VAL;
  for (const id::Record& r : recs)
    for (double z : r.z) zlo = std::min(zlo, z), zhi = std::max(zhi, z);
  const double noise = 0.01 * (zhi - zlo);
  const id::Record& first = recs.front();
  if (first.x[0] == 0.0 && std::fabs(first.z[0]) > noise) out.push_back({first.z[0], "first sample"});
  if (std::fabs(zlo) > noise && (out.size() == 1 || zlo != out.back().offset)) out.push_back({zlo, "lowest reading"});
  return out;
}

std::vector<identify::Record> prepared_records(const std::vector<identify::Record>& recs, const IdentifySettings& o,
                                               IdentifiedModel& c) {
  if (recs.empty()) throw io::InputError("identify: no records", "records");
  // The input range: as given, else the records' own.
  double xlo = HUGE_VAL, xhi = -HUGE_VAL, zlo = HUGE_VAL, zhi = -HUGE_VAL;
  for (const id::Record& r : recs) {
    if (r.x.empty()) throw io::InputError(r.source + ": the record is empty (no samples)", "x");
    for (double x : r.x) xlo = std::min(xlo, x), xhi = std::max(xhi, x);
    for (double z : r.z) zlo = std::min(zlo, z), zhi = std::max(zhi, z);
  }
  c.input_range_from_records = std::isnan(o.input_min) || std::isnan(o.input_max);
  c.input_min = std::isnan(o.input_min) ? xlo : o.input_min;
  c.input_max = std::isnan(o.input_max) ? xhi : o.input_max;
  if (!(c.input_min < c.input_max))
    throw io::InputError("identify: the input range [" + text::number_text(c.input_min) + ", " + text::number_text(c.input_max) +
                             "] V is empty" + (c.input_range_from_records ? " (the records' x never moves; give --input-min and --input-max)" : ""),
                         "x", no_index, c.input_min);
  // (the sensor offset c.z_offset is the caller's: offset_candidates)
  // The start of each record: none skipped, the given seconds, or until the largest play
  // forgets its initial state (the plays start at the model's zero state: right for a
  // record that starts there at rest, unknown for one that starts mid-range).
  const double r_max = o.thresholds.empty()
                           ? (o.layout == "uniform" ? (c.input_max - c.input_min) / 2.0 * (1.0 - 1.0 / static_cast<double>(std::max<std::size_t>(o.plays, 1)))
                                                    : c.input_max / 2.0)
                           : largest_threshold(o.thresholds);
  std::vector<id::Record> out = recs;
  c.starts.clear();
  for (id::Record& r : out) {
    for (double& z : r.z) z -= c.z_offset;
    RecordStart st;
    st.source = r.source;
    if (o.skip_start > 0 && r.t.size() != r.x.size())
      throw io::InputError(r.source + ": --skip-start needs the time column t", "t");
    const offline::RecordStart rs = offline::record_start(r.t, r.x, r_max, o.skip_start);
    st.fit_from = rs.fit_from;
    st.rule = rs.rule;
    if (o.start_unknown && st.rule == "virgin")
      if (const std::size_t i = offline::memory_wiped_at(r.x, r_max); i < r.x.size()) {
        st.fit_from = i;
        st.rule = "memory wiped";
      }
    if (st.rule == "never wiped")
      c.warnings.push_back(r.source + ": starts at x = " + text::number_text(r.x[0]) +
                           " V, not at the plays' zero state, and its input never spans 2 r_n = " +
                           text::number_text(2 * r_max) + " V, so the plays' initial states stay assumed (virgin); "
                           "give --skip-start or start the record at x = 0");
    if (st.fit_from >= r.x.size())
      throw io::InputError(r.source + ": --skip-start " + text::number_text(o.skip_start) + " s leaves none of its " +
                               std::to_string(r.x.size()) + " samples to fit",
                           "--skip-start", no_index, o.skip_start);
    st.skipped_s = r.t.size() == r.x.size() ? r.t[st.fit_from] - r.t[0] : 0.0;
    r.fit_from = st.fit_from;
    c.starts.push_back(st);
  }
  return out;
}

namespace {

// One fit with `dead_zones` dead zones (or the explicit --dz-thresholds) on records
// already prepared; the model file, loaded back.
void fit_once(const std::vector<identify::Record>& recs, const IdentifySettings& o, std::size_t dead_zones,
              const std::string& data, const std::string& model_source, IdentifiedModel& out) {
  const id::FitMethod method = parse_fit_method(o.method);
  double z_max = -HUGE_VAL;
  for (const id::Record& r : recs)
    for (double z : r.z) z_max = std::max(z_max, z);
  if (method == id::FitMethod::rate)
    for (const id::Record& r : recs)
      if (r.t.size() != r.x.size())
        throw io::InputError("identify (" + data + "): " + r.source + ": --method rate needs the time column t", "t");

  id::FitOptions fo;
  fo.input_min = out.input_min;
  fo.input_max = out.input_max;
  try {
    fo.play_thresholds = o.thresholds.empty()
                             ? id::play_thresholds(o.layout == "uniform" ? id::Layout::uniform : id::Layout::one_sided,
                                                   o.plays, fo.input_min, fo.input_max)
                             : o.thresholds;
    fo.dz_output_thresholds =
        o.dz_thresholds.empty() ? id::dead_zone_output_thresholds(dead_zones, z_max) : o.dz_thresholds;
  } catch (const id::FitError& e) {
    throw io::InputError(std::string("identify: ") + e.what() + " (data: " + data + ")", e.field(), e.index(), e.value());
  }
  if (o.creep > 0) {
    try {
      fo.creep.thresholds = o.creep == fo.play_thresholds.size()
                                ? fo.play_thresholds
                                : id::play_thresholds(o.layout == "uniform" ? id::Layout::uniform : id::Layout::one_sided,
                                                      o.creep, fo.input_min, fo.input_max);
    } catch (const id::FitError& e) {
      throw io::InputError(std::string("identify: --creep: ") + e.what(), e.field(), e.index(), e.value());
    }
    double period = 0;
    for (const id::Record& r : recs) {  // creep's coefficients need one sample period (named by line)
      if (r.t.size() != r.x.size())
        throw io::InputError("identify (" + data + "): " + r.source + ": --creep needs the time column t", "t");
      const text::UniformPeriod u = text::uniform_period(r.t);
      if (!u.uniform())
        throw io::InputError(r.source + (u.bad < r.lines.size() ? " line " + std::to_string(r.lines[u.bad]) : " sample " + std::to_string(u.bad)) +
                                 ", " + text::nonuniform_step_text(u, "--creep"),
                             "t", u.bad, u.bad_step);
      period = std::max(period, u.period);
    }
    if (o.creep_time_constants.empty()) {
      // One per decade from 1 ms to 10 s, less those a record cannot resolve: a time
      // constant under 5 sample periods decays within a few samples (it is the
      // actuator's dynamics or noise, not creep).
      for (double tau : default_creep_time_constants)
        if (tau >= 5.0 * period) fo.creep.time_constants.push_back(tau);
      if (fo.creep.time_constants.size() < 5)
        out.warnings.push_back("--creep: the default time constants below 5 sample periods (" + text::number_text(5.0 * period) +
                               " s) were left out");
      if (fo.creep.time_constants.empty()) fo.creep.time_constants.push_back(10.0);
    } else {
      fo.creep.time_constants = o.creep_time_constants;
    }
    fo.creep.averaged = o.creep_weights == "averaged";
    fo.creep.ridge = o.creep_ridge;
    fo.creep.hold_settle_s = o.creep_hold_settle;
    fo.creep.source = o.creep_source == "holds" ? id::CreepFitOptions::Source::holds : id::CreepFitOptions::Source::joint;
  }
  fo.dead_zone_first_weight = o.dead_zone_weight;
  fo.constraints = parse_constraints(o.constraints);
  fo.free_thresholds = o.free_thresholds;
  fo.max_evaluations = o.max_evaluations;
  fo.rate_signal = o.rate_signal == "input" ? id::RateSignal::input : id::RateSignal::output;
  fo.progress = o.progress;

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
  mf = io::ModelFile{};
  mf.name = o.name;
  mf.description = "identified by pihyst identify --method " + o.method + " from " + data;
  static_cast<OwnedModel<double>&>(mf) = m;  // play, dead zone, input range
  mf.output_offset = out.z_offset;
  if (method == id::FitMethod::rate) {
    mf.rate_slopes = m.rate_slopes;
    const auto& t0 = recs.front().t;
    std::vector<double> dt;
    for (std::size_t i = 1; i < t0.size(); ++i) dt.push_back(t0[i] - t0[i - 1]);
    std::nth_element(dt.begin(), dt.begin() + static_cast<std::ptrdiff_t>(dt.size() / 2), dt.end());
    mf.rate.sample_period = dt[dt.size() / 2];
    mf.rate.source = o.rate_signal == "input" ? RateSource::input : RateSource::desired_output;
    // The law's range is the records' (math.md §5.7): beyond the fastest record's rate the
    // weights are held at that rate's, not extrapolated.
    const auto& v = m.report.record_velocities;
    if (!v.empty()) mf.rate.max_rate = *std::max_element(v.begin(), v.end());
  }
  out.dead_zones = mf.dz_thresholds.size();
  (void)io::parse_model(io::to_toml(mf), model_source);  // the file must load back (validation of the result)
}

// Why every compensator would refuse the model ("" if one of the classical and the
// singularity-free takes it; a dead zone that is not invertible, eq (5), both refuse).
std::string compensator_refusal(const io::ModelFile& mf) {
  std::string why;
  for (Method method : {Method::singularity_free, Method::classical}) {
    Compensator<double> comp;
    const Error e = comp.configure(mf.rate_params(1.0), mf.compensator_options(method));
    if (!e) return "";
    if (why.empty()) why = text::to_string(e);
  }
  return why;
}

// The fit with the dead zones asked for, or fewer where those are not invertible.
void fit_invertible(const std::vector<identify::Record>& recs, const IdentifySettings& o, const std::string& data,
                    const std::string& model_source, IdentifiedModel& out) {
  // An identification never returns a model the compensator refuses: a fitted dead zone
  // that is not invertible (its cumulative weights must stay > 0, eq (5)) is fitted again
  // with one dead zone fewer, down to none, and the report says so.
  std::size_t dz = o.dead_zones;
  std::vector<std::string> dropped;
  for (;;) {
    std::string why;
    try {
      fit_once(recs, o, dz, data, model_source, out);
      why = out.model.rate_dependent() ? "" : compensator_refusal(out.model);
    } catch (const std::runtime_error& e) {  // a fit that ends in a dead zone it cannot invert
      if (!o.dz_thresholds.empty() || dz <= 1 || std::string(e.what()).find("dead zone") == std::string::npos) throw;
      why = e.what();
    }
    if (why.empty()) break;
    if (!o.dz_thresholds.empty() || dz <= 1)
      throw std::runtime_error("identify (" + data + "): the fitted model is one no compensator accepts: " + why +
                               (dropped.empty() ? "" : " (after " + dropped.back() + ")") +
                               "; try other --plays/--dead-zones or --method constrained");
    dropped.push_back("with " + std::to_string(dz) + " dead zones the fitted model is not invertible (" + why + ")");
    --dz;
  }
  for (const std::string& d : dropped)
    out.warnings.push_back(d + "; refitted with " + std::to_string(out.dead_zones) + " dead zones");
}

}  // namespace

namespace {

// The records' holds (creep_holds.hpp's rule, from `settle` s after each hold's start) and
// the noise floor seen there: the rms of the reading's sample-to-sample change / sqrt 2.
struct HoldNoise {
  double floor = 0, longest_s = 0, period = 0;
  std::size_t holds = 0;
};

HoldNoise hold_noise(const std::vector<id::Record>& recs, double settle, double input_span) {
  HoldNoise h;
  std::vector<double> periods;
  for (const id::Record& r : recs) {
    if (r.t.size() != r.x.size() || r.t.size() < 2) return h;
    periods.push_back(text::uniform_period(r.t).period);
  }
  id::CreepFitOptions c;
  c.hold_settle_s = settle;
  c.hold_tolerance = 1e-6 * input_span;
  double noise = 0;
  std::size_t nd = 0;
  id::detail::for_each_hold(recs, periods, c, [&](std::size_t ri, std::size_t first, std::size_t end) {
    ++h.holds;
    h.longest_s = std::max(h.longest_s, static_cast<double>(end - first) * periods[ri]);
    h.period = periods[ri];
    for (std::size_t i = first + 1; i < end; ++i) {
      const double d = recs[ri].z[i] - recs[ri].z[i - 1];
      noise += d * d;
      ++nd;
    }
  });
  if (nd > 0) h.floor = std::sqrt(noise / static_cast<double>(nd) / 2.0);
  return h;
}

}  // namespace

double compensated_step_offset(const io::ModelFile& compensate, const identify::FittedModel& reference, double level,
                               double hold_s, double period, double settle) {
  Compensator<double> comp;
  if (comp.configure(compensate.rate_params(period), compensate.compensator_options(Method::singularity_free))) return NAN;
  const auto rest = static_cast<std::size_t>(std::ceil(0.05 / period)), hold = static_cast<std::size_t>(std::ceil(hold_s / period));
  id::Record r;
  for (std::size_t i = 0; i < rest + hold; ++i) {
    StepInput<double> in;
    in.z = i < rest ? 0.0 : level;
    const StepResult<double> out = comp.step(in);
    r.t.push_back(static_cast<double>(i) * period);
    r.x.push_back(out.x);
    r.z.push_back(in.z);
  }
  const std::vector<double> z = id::predict(reference, r);
  double sum = 0;
  std::size_t n = 0;
  for (std::size_t i = rest + static_cast<std::size_t>(std::ceil(settle / period)); i < z.size(); ++i, ++n) sum += z[i] - level;
  return n ? sum / static_cast<double>(n) : NAN;
}

std::string hold_offset_warning(const IdentifiedModel& fitted, const std::vector<identify::Record>& raw, const IdentifySettings& o,
                                const std::string& data) {
  const id::FittedModel& m = fitted.fit;
  if (!m.has_creep() || m.report.creep_source != "joint") return "";
  IdentifiedModel scratch;
  scratch.z_offset = fitted.z_offset;
  const std::vector<id::Record> recs = prepared_records(raw, o, scratch);
  const HoldNoise h = hold_noise(recs, o.creep_hold_settle, m.input_max - m.input_min);
  if (h.holds == 0 || !(h.floor > 0)) return "";
  const std::string advice = ": a compensated step may hold off; try --creep-source holds with more plays (e.g. --plays 48 "
                             "--creep 48 --creep-source holds) or --auto";
  // The model's own error over the records' holds.
  double se = 0;
  std::size_t n = 0;
  {
    std::vector<std::vector<double>> predicted(recs.size());
    id::CreepFitOptions c;
    c.hold_settle_s = o.creep_hold_settle;
    c.hold_tolerance = 1e-6 * (m.input_max - m.input_min);
    std::vector<double> periods;
    for (const id::Record& r : recs) periods.push_back(text::uniform_period(r.t).period);
    id::detail::for_each_hold(recs, periods, c, [&](std::size_t ri, std::size_t first, std::size_t end) {
      if (predicted[ri].empty()) predicted[ri] = id::predict(m, recs[ri]);
      for (std::size_t i = first; i < end; ++i, ++n) se += (predicted[ri][i] - recs[ri].z[i]) * (predicted[ri][i] - recs[ri].z[i]);
    });
  }
  const double rms = n ? std::sqrt(se / static_cast<double>(n)) : 0.0;
  if (rms > hold_offset_factor * h.floor)
    return "the creep fitted jointly (--creep-source joint) leaves the records' holds " + text::number_text(rms) +
           " um rms off, above " + text::number_text(hold_offset_factor) + "x the noise floor seen there (" +
           text::number_text(h.floor) + " um)" + advice;
  // The joint creep fits the records' holds yet can hold a compensated step off (math.md
  // §8.6: fast creep on ramps patches H's layout): its compensator's input for a step to 60 %
  // of the records' top, held as long as their longest hold, run through a model with 48
  // plays and the creep from the holds (which cannot do that) fitted to the same records.
  IdentifySettings ref = o;
  ref.plays = 48;
  ref.plays_given = true;
  ref.thresholds.clear();
  ref.creep = 48;
  ref.creep_source = "holds";
  ref.creep_time_constants.clear();
  ref.z_offset = fitted.z_offset;
  ref.progress = nullptr;
  ref.auto_structure = false;
  double z_top = 0;
  for (const id::Record& r : recs)
    for (double z : r.z) z_top = std::max(z_top, z);
  try {
    const IdentifiedModel reference = identify_model(raw, ref, data);
    const double offset = compensated_step_offset(fitted.model, reference.fit, 0.6 * z_top, std::max(h.longest_s, 0.5), h.period,
                                                  o.creep_hold_settle);
    if (std::fabs(offset) > hold_offset_factor * h.floor)
      return "the creep fitted jointly (--creep-source joint): a step to " + text::number_text(0.6 * z_top) + " um held " +
             text::number_text(std::max(h.longest_s, 0.5)) + " s through its compensator holds " + text::number_text(offset) +
             " um off (mean from " + text::number_text(o.creep_hold_settle) +
             " s on) as a 48-play model with the creep from the records' holds predicts it, above " +
             text::number_text(hold_offset_factor) + "x the noise floor seen in the holds (" + text::number_text(h.floor) + " um)" +
             advice;
  } catch (const std::exception&) {  // no reference to compare with: nothing to say
  }
  return "";
}

// --dynamics (math.md §7.4): the fitted model's output for each record's input against the
// record's z (less the offset), from the record's fit start on.
static void fit_model_dynamics(const std::vector<identify::Record>& raw, const std::string& data, IdentifiedModel& im) {
  std::vector<double> dt;
  for (const id::Record& r : raw) {
    if (r.t.size() != r.x.size())
      throw io::InputError("identify --dynamics (" + data + "): " + r.source + " has no time column t (the dynamics need the sample period)",
                           "t");
    for (std::size_t i = 1; i < r.t.size(); ++i) dt.push_back(r.t[i] - r.t[i - 1]);
  }
  if (dt.empty()) throw io::InputError("identify --dynamics (" + data + "): no samples", "t");
  std::vector<double> sorted = dt;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
  const double T = sorted[sorted.size() / 2];
  for (std::size_t i = 0; i < dt.size(); ++i)
    if (std::fabs(dt[i] - T) > 0.01 * T)
      throw io::InputError("identify --dynamics (" + data + "): the time column is not uniform (a step of " +
                               text::number_text(dt[i]) + " s against the median " + text::number_text(T) +
                               " s); the dynamics need one sample period",
                           "t", i, dt[i]);
  std::vector<id::DynamicsRecord> recs;
  for (std::size_t r = 0; r < raw.size(); ++r) {
    id::Record rec = raw[r];
    if (r < im.fit.report.record_velocities.size()) rec.velocity = im.fit.report.record_velocities[r];
    id::DynamicsRecord d;
    d.source = rec.source;
    d.z_static = id::predict(im.fit, rec);
    for (double z : rec.z) d.z.push_back(z - im.z_offset);
    d.fit_from = r < im.starts.size() ? im.starts[r].fit_from : 0;
    recs.push_back(std::move(d));
  }
  id::DynamicsOptions opt;
  opt.sample_period = T;
  try {
    im.dynamics = id::fit_dynamics(recs, opt);
  } catch (const id::FitError& e) {
    const std::string msg = "identify --dynamics (" + data + "): " + e.what();
    if (e.kind() == id::FitError::Kind::result) throw std::runtime_error(msg);
    throw io::InputError(msg, e.field(), e.index(), e.value());
  }
  im.dynamics_sample_period = T;
}

IdentifiedModel identify_model(const std::vector<identify::Record>& raw, const IdentifySettings& o,
                               const std::string& data, const std::string& model_source) {
  check_identify_settings(o);
  if (o.auto_structure) return identify_auto(raw, o, data, model_source);
  // One fit per candidate sensor offset; the one that fits the records best is kept (a
  // candidate the layout cannot take, e.g. no positive displacement for the dead zones,
  // drops out with its reason).
  const std::vector<OffsetCandidate> candidates = offset_candidates(raw, o);
  IdentifiedModel best;
  bool have = false;
  std::vector<std::string> tried;
  std::exception_ptr first_error;
  for (const OffsetCandidate& c : candidates) {
    IdentifiedModel out;
    out.z_offset = c.offset;
    out.z_offset_rule = c.rule;
    try {
      const std::vector<id::Record> recs = prepared_records(raw, o, out);
      fit_invertible(recs, o, data, model_source, out);
    } catch (const io::InputError& e) {
      if (candidates.size() == 1 || c.rule == "given") throw;
      if (!first_error) first_error = std::current_exception();
      tried.push_back(c.rule + " (" + text::number_text(c.offset) + " um): " + e.what());
      continue;
    } catch (const std::runtime_error& e) {
      if (candidates.size() == 1) throw;
      if (!first_error) first_error = std::current_exception();
      tried.push_back(c.rule + " (" + text::number_text(c.offset) + " um): " + e.what());
      continue;
    }
    tried.push_back(c.rule + " (" + text::number_text(c.offset) + " um): rms " + text::number_text(out.fit.report.rms_error) + " um");
    if (!have || out.fit.report.rms_error < best.fit.report.rms_error) {
      best = std::move(out);
      have = true;
    }
  }
  if (!have) std::rethrow_exception(first_error);
  best.offsets_tried = tried;
  if (o.creep > 0 && o.creep_source == "joint" && !o.no_hold_check) {
    const std::string w = hold_offset_warning(best, raw, o, data);
    if (!w.empty()) best.warnings.push_back(w);
  }
  for (const std::string& w : best.fit.report.warnings) best.warnings.push_back(w);
  if (!best.fit.report.well_conditioned)
    best.warnings.push_back("the fitted play weights are ill-conditioned (sign pattern " + best.fit.report.sign_pattern +
                            "): the classical inverse refuses this model; the singularity-free one takes it");
  std::vector<std::string> once;  // (a refit with fewer dead zones says the same things again)
  for (std::string& w : best.warnings)
    if (std::find(once.begin(), once.end(), w) == once.end()) once.push_back(std::move(w));
  best.warnings = std::move(once);
  if (o.dynamics) fit_model_dynamics(raw, data, best);
  return best;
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
  j["warnings"] = im.warnings;
  j["input_range"] = {{"min", im.input_min}, {"max", im.input_max}, {"from", im.input_range_from_records ? "records" : "options"}};
  j["output_offset"] = im.z_offset;
  j["output_offset_from"] = im.z_offset_rule;
  j["output_offsets_tried"] = im.offsets_tried;
  json starts = json::array();
  for (const RecordStart& st : im.starts)
    starts.push_back({{"record", st.source}, {"fit_from", st.fit_from}, {"skipped_s", st.skipped_s}, {"rule", st.rule}});
  j["record_starts"] = starts;
  if (im.dynamics) {
    const id::DynamicsFit& d = *im.dynamics;
    j["dynamics"] = {{"natural_frequency_hz", d.natural_frequency_hz},
                     {"damping_ratio", d.damping_ratio},
                     {"delay_samples", d.delay_samples},
                     {"delay_s", d.delay_s},
                     {"natural_frequency_se_hz", d.natural_frequency_se_hz},
                     {"damping_ratio_se", d.damping_ratio_se},
                     {"rms_residual_um", d.rms_residual_um},
                     {"rms_static_um", d.rms_static_um},
                     {"rms_dynamic_um", d.rms_dynamic_um},
                     {"samples", d.samples},
                     {"sample_period_s", im.dynamics_sample_period}};
  }
  j["dead_zones"] = im.dead_zones;
  j["dead_zone_thresholds"] = m.dz_thresholds;
  j["dead_zone_weights"] = m.dz_weights;
  if (im.search) {
    const StructureSearch& ss = *im.search;
    json cands = json::array();
    for (const StructureCandidate& c : ss.candidates) {
      json cj = {{"stage", c.stage},
                 {"plays", c.plays},
                 {"dead_zones", c.dead_zones},
                 {"dead_zones_fitted", c.dead_zones_fitted},
                 {"layout", c.layout},
                 {"creep", c.creep},
                 {"creep_source", c.creep > 0 ? json(c.creep_source) : json(nullptr)},
                 {"start", c.start},
                 {"parameters", c.parameters},
                 {"train_rms_um", std::isfinite(c.train_rms_um) ? json(c.train_rms_um) : json(nullptr)},
                 {"validation_rms_um", std::isfinite(c.validation_rms_um) ? json(c.validation_rms_um) : json(nullptr)},
                 {"usable", c.usable},
                 {"well_conditioned", c.well_conditioned}};
      if (!c.reason.empty()) cj["reason"] = c.reason;
      cands.push_back(cj);
    }
    j["candidates"] = cands;
    j["chosen"] = ss.chosen;
    j["default"] = ss.default_at;
    j["chosen_because"] = ss.chosen_because;
    j["start_handling"] = {{"chosen", ss.start_handling}, {"because", ss.start_because}, {"validation_from", ss.validation_from}};
    json blocks = json::array();
    for (const auto& rb : ss.validation_blocks) {
      json b = json::array();
      for (const auto& [from, to] : rb) b.push_back({from, to});
      blocks.push_back(b);
    }
    j["validation"] = {{"held_out_blocks", blocks},
                       {"train_samples", ss.train_samples},
                       {"validation_samples", ss.validation_samples},
                       {"records_have_holds", ss.records_have_holds}};
  }
  j["units"] = "um";
  return j;
}

}  // namespace pihyst::identify_tool
