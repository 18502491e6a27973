#include "pihyst/tools/validate.hpp"

#include <algorithm>
#include <cmath>
#include <optional>

#include "pihyst/offline/trajectory_tools.hpp"
#include "pihyst/play_operator.hpp"
#include "pihyst/text/number_text.hpp"
#include "pihyst/text/sample_period.hpp"
#include "pihyst/tools/run_period.hpp"
#include "pihyst/tools/simulate.hpp"

namespace pihyst::tools {
namespace {

// rms of the residual of the least-squares line z = a + b x over [from, n).
double straight_line_rms(const std::vector<double>& x, const std::vector<double>& z, std::size_t from) {
  const std::size_t n = x.size() - from;
  if (n == 0) return 0;
  double mx = 0, mz = 0;
  for (std::size_t i = from; i < x.size(); ++i) mx += x[i], mz += z[i];
  mx /= static_cast<double>(n);
  mz /= static_cast<double>(n);
  double sxx = 0, sxz = 0;
  for (std::size_t i = from; i < x.size(); ++i) sxx += (x[i] - mx) * (x[i] - mx), sxz += (x[i] - mx) * (z[i] - mz);
  const double b = sxx > 0 ? sxz / sxx : 0.0;
  double se = 0;
  for (std::size_t i = from; i < x.size(); ++i) {
    const double e = mz + b * (x[i] - mx) - z[i];
    se += e * e;
  }
  return std::sqrt(se / static_cast<double>(n));
}

// The plays' states after the history "from the zero state to a turning point u, then
// monotonically to x0" (eq (2) at each end: a monotone segment ends where a jump ends).
std::vector<double> states_after_turn(const std::vector<double>& r, double u, double x0) {
  std::vector<double> y(r.size());
  for (std::size_t k = 0; k < r.size(); ++k) y[k] = play(x0, r[k], play(u, r[k], 0.0));
  return y;
}

double rms_from(const std::vector<double>& a, const std::vector<double>& b, std::size_t from) {
  double se = 0;
  for (std::size_t i = from; i < a.size(); ++i) se += (a[i] - b[i]) * (a[i] - b[i]);
  return std::sqrt(se / static_cast<double>(std::max<std::size_t>(a.size() - from, 1)));
}

}  // namespace

Validation validate_model(const io::ModelFile& model, const std::vector<ValidationRecord>& recs, double skip_start) {
  if (recs.empty()) throw io::InputError("validate: no records", "records");
  if (!std::isnan(skip_start) && !(std::isfinite(skip_start) && skip_start >= 0))
    throw io::InputError("--skip-start " + text::number_text(skip_start) + " must be finite and >= 0 (s)", "--skip-start",
                         no_index, skip_start);
  const double r_max = model.play_thresholds.empty() ? 0.0 : model.play_thresholds.back();
  Validation out;
  double se_all = 0, se_line_all = 0, sum_all = 0;
  for (const ValidationRecord& r : recs) {
    if (r.x.empty()) throw io::InputError(r.source + ": the record is empty (no samples)", "x");
    if (r.z.size() != r.x.size() || (!r.t.empty() && r.t.size() != r.x.size()))
      throw io::InputError(r.source + ": columns of different lengths (t " + std::to_string(r.t.size()) + ", x " +
                               std::to_string(r.x.size()) + ", z " + std::to_string(r.z.size()) + ")",
                           "z", no_index, static_cast<double>(r.z.size()));
    // the run's period (the rate law's and creep's), reconciled with the time column's
    std::optional<double> t_period;
    if (needs_run_period(model)) {
      if (r.t.size() < 2)
        throw io::InputError(r.source + ": the model's " + (model.rate_dependent() ? "rate law" : "creep") +
                                 " needs the record's time column t", "t");
      const text::UniformPeriod u = text::uniform_period(r.t);
      if (!u.uniform())
        throw io::InputError(r.source + (u.bad < r.lines.size() ? " line " + std::to_string(r.lines[u.bad])
                                                                 : " sample " + std::to_string(u.bad)) +
                                 ", " + text::nonuniform_step_text(u, "the model"),
                             "t", u.bad, u.bad_step);
      t_period = u.period;
    }
    const double period = run_sample_period(model, t_period, std::nullopt, r.source);
    RecordValidation v;
    v.source = r.source;
    v.samples = r.x.size();
    v.z_model = simulate_model(model, r.x.data(), r.x.size(), r.source, r.lines, period);
    if (skip_start > 0 && r.t.size() != r.x.size())
      throw io::InputError(r.source + ": --skip-start needs the time column t", "t");
    const offline::RecordStart rs = offline::record_start(r.t, r.x, r_max, skip_start);
    v.fit_from = rs.fit_from;
    v.rule = rs.rule;
    if (v.rule == "never wiped" && model.play_initial.empty()) {
      // The input never forgets the start, so the start's unknown play states weigh on
      // every sample: estimated, as the one turning point u of the history "zero state
      // -> u -> x0" that fits the record best (33 u over the input range; u <= x0 is
      // the first loading curve, the default).
      double best = rms_from(v.z_model, r.z, 0);
      for (int k = 0; k <= 32; ++k) {
        const double u = model.input_min + (model.input_max - model.input_min) * k / 32.0;
        if (u <= r.x[0]) continue;
        io::ModelFile m = model;
        m.play_initial = states_after_turn(model.play_thresholds, u, r.x[0]);
        std::vector<double> z = simulate_model(m, r.x.data(), r.x.size(), r.source, r.lines, period);
        const double e = rms_from(z, r.z, 0);
        if (e < best) {
          best = e;
          v.z_model = std::move(z);
          v.initial_turning_point = u;
        }
      }
      v.rule = "initial state estimated";
    }
    if (v.fit_from >= r.x.size())
      throw io::InputError(r.source + ": --skip-start " + text::number_text(skip_start) + " s leaves none of its " +
                               std::to_string(r.x.size()) + " samples to validate",
                           "--skip-start", no_index, skip_start);
    v.skipped_s = r.t.size() == r.x.size() ? r.t[v.fit_from] - r.t[0] : 0.0;
    double se = 0, sum = 0;
    for (std::size_t i = v.fit_from; i < r.x.size(); ++i) {
      const double e = v.z_model[i] - r.z[i];
      se += e * e;
      sum += e;
      v.max_error = std::max(v.max_error, std::fabs(e));
    }
    const std::size_t n = r.x.size() - v.fit_from;
    v.rms_error = std::sqrt(se / static_cast<double>(n));
    v.mean_error = sum / static_cast<double>(n);
    v.straight_line_rms_error = straight_line_rms(r.x, r.z, v.fit_from);
    if (!std::isfinite(v.rms_error))
      throw io::InputError(r.source + ": the model predicts non-finite displacements on this record", "z");
    se_all += se;
    sum_all += sum;
    se_line_all += v.straight_line_rms_error * v.straight_line_rms_error * static_cast<double>(n);
    out.samples += n;
    out.max_error = std::max(out.max_error, v.max_error);
    out.records.push_back(std::move(v));
  }
  out.rms_error = std::sqrt(se_all / static_cast<double>(out.samples));
  out.mean_error = sum_all / static_cast<double>(out.samples);
  out.straight_line_rms_error = std::sqrt(se_line_all / static_cast<double>(out.samples));
  return out;
}

nlohmann::json validation_json(const Validation& v) {
  using nlohmann::json;
  json j;
  j["samples"] = v.samples;
  j["rms_error"] = v.rms_error;
  j["max_error"] = v.max_error;
  j["mean_error"] = v.mean_error;
  j["straight_line_rms_error"] = v.straight_line_rms_error;
  j["units"] = "um";
  json recs = json::array();
  for (const RecordValidation& r : v.records)
    recs.push_back({{"record", r.source},
                    {"samples", r.samples},
                    {"fit_from", r.fit_from},
                    {"skipped_s", r.skipped_s},
                    {"rule", r.rule},
                    {"rms_error", r.rms_error},
                    {"max_error", r.max_error},
                    {"mean_error", r.mean_error},
                    {"initial_turning_point", std::isnan(r.initial_turning_point) ? json(nullptr) : json(r.initial_turning_point)},
                    {"straight_line_rms_error", r.straight_line_rms_error}});
  j["records"] = recs;
  return j;
}

}  // namespace pihyst::tools
