#pragma once
// Identification of Gamma = dead zone o PI (and its rate-dependent form) from measured
// records (x in volts, z in µm). Not real-time: allocates, and reports failures in
// FitReport::error.
//
// Equation error, eq (6) (Kuhnen): with the inverse dead zone y = ws'^T S_d'[z] on the
// displacement axis, the error  E(t) = w^T H_r[x](t) - ws'^T S_d'[z(t)]  is linear in
// the play weights w and the inverse dead-zone weights ws'. It is homogeneous (w = 0,
// ws' = 0 gives E = 0), and the data cannot tell Gamma from the rescaled model
// (a w, ws / a, a d), which has the same input-output map. NORMALISATION: the forward
// dead-zone weight ws_0 is fixed to FitOptions::dead_zone_first_weight (default 1), i.e.
// ws'_0 = 1 / ws_0, so the regression is
//     sum_k w_k p_k(t) - sum_{j>=1} ws'_j S_d'_j[z(t)] = ws'_0 z(t).
// The thresholds d' of the inverse dead zone are given on the displacement axis (they
// do not depend on the scale); the forward (ws, d) follow from eq (9).
// Every record starts from the virgin state (plays at 0, as after the actuator was
// discharged), and is sampled densely enough that the plays see every input sample.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <nlopt.hpp>

#include "pihyst/classical_inverse.hpp"
#include "pihyst/conditioning.hpp"
#include "pihyst/dead_zone.hpp"
#include "pihyst/error_text.hpp"
#include "pihyst/owned_model.hpp"
#include "pihyst/identify/layout.hpp"
#include "pihyst/identify/least_squares.hpp"
#include "pihyst/input_range_text.hpp"
#include "pihyst/model.hpp"
#include "pihyst/number_text.hpp"
#include "pihyst/play_operator.hpp"
#include "pihyst/rate_model.hpp"

namespace pihyst::identify {

// One measured record. `lines` (optional, same length) names the source line of each
// sample in messages; `velocity` is the rate the record was taken at (rate fits; NaN =
// estimate it from the data, see record_velocity).
struct Record {
  std::string source = "record";
  std::vector<double> x, z;
  std::vector<std::size_t> lines;
  double velocity = std::numeric_limits<double>::quiet_NaN();
};

enum class Constraints {
  none,           // unconstrained: ill-conditioned plants keep their negative slopes
  kuhnen,         // eq (10)-(11): w_0 >= eps, w_k >= 0 (sufficient for invertibility)
  invertibility,  // only what the inverse needs: S_k = sum_{j<=k} w_j >= eps
};
// In both constrained modes the dead zone's cumulative slopes stay in [1e-3, 1e3] times
// its first one, forward and inverse (they are reciprocal): the dead zone is invertible.

enum class FitMethod { equation_error, constrained, output_error, rate };

inline const char* fit_method_name(FitMethod m) {
  switch (m) {
    case FitMethod::equation_error: return "ls";
    case FitMethod::constrained: return "constrained";
    case FitMethod::output_error: return "output-error";
    case FitMethod::rate: return "rate";
  }
  return "?";
}

enum class RateSignal { output, input };  // which record column the velocity is taken from

struct FitOptions {
  std::vector<double> play_thresholds;       // r: r_0 = 0 < r_1 < ... (volts)
  std::vector<double> dz_output_thresholds;  // d' (µm): d'_0 = 0 < d'_1 < ... ; size M
  double dead_zone_first_weight = 1.0;       // the normalisation: forward ws_0
  Constraints constraints = Constraints::invertibility;  // constrained / output-error fits
  double epsilon = std::numeric_limits<double>::quiet_NaN();  // NaN: 1e-3 max|S_k| of the LS fit
  double rank_tolerance = 1e-10;  // sigma_min / sigma_max of the column-scaled regression
  bool free_thresholds = false;   // output error: also fit r_1.. and d_1.. (kept increasing)
  int max_evaluations = 3000;     // NLopt
  RateSignal rate_signal = RateSignal::output;  // rate fits: velocity of z (default) or of x
  double input_min = 0.0, input_max = 10.0;
  std::function<void(double)> progress;  // called with the fraction done (0..1), may be empty
};

struct FitReport {
  bool ok = false;
  std::string error;      // why the fit failed (empty when ok)
  bool bad_data = false;  // the failure is the data's (NaN, too few samples, rank deficiency, ...)
  std::string method;  // ls | constrained | output-error | rate
  std::size_t samples = 0;
  std::size_t parameters = 0;
  double rms_error = 0, max_error = 0;            // displacement: model simulated on the records (µm)
  double equation_rms = 0, equation_max = 0;      // eq (6) residual of the fitted weights (y axis)
  double condition_number = 0;                    // of the column-scaled eq (6) regression
  std::size_t rank = 0;
  std::vector<double> cumulative;  // S_k of the fitted play weights (at velocity 0 for rate fits)
  std::string sign_pattern;        // e.g. "-++++++" (sign of each S_k: -, 0, +)
  bool well_conditioned = false;
  std::string solver;  // what the solver(s) reported
  std::vector<double> record_velocities;  // rate fits
  // rate fits: the lowest velocity > 0 at which some S_k(v) = S_k(0) + v sum_{j<=k} beta_j
  // changes sign (the conditioning changes there; NaN if it never does)
  double sign_change_velocity = std::numeric_limits<double>::quiet_NaN();
};

// The fitted parameters (OwnedModel: play, forward dead zone on the y axis, input range;
// play_initial stays empty: fits start from the virgin state) and what the fit adds.
struct FittedModel : OwnedModel<double> {
  std::vector<double> rate_slopes;                                // empty unless rate fit
  std::vector<double> dz_inverse_thresholds, dz_inverse_weights;  // d', ws' (z axis)
  FitReport report;
};

namespace detail {

inline std::string sample_ref(const Record& r, std::size_t i) {
  return r.source + (i < r.lines.size() ? " line " + std::to_string(r.lines[i]) : " sample " + std::to_string(i));
}

inline std::string check_records(const std::vector<Record>& recs, const FitOptions& o, std::size_t parameters,
                                 std::size_t& total) {
  if (recs.empty()) return "no records";
  total = 0;
  for (const Record& r : recs) {
    if (r.x.size() != r.z.size())
      return r.source + ": x has " + std::to_string(r.x.size()) + " samples, z has " + std::to_string(r.z.size());
    for (std::size_t i = 0; i < r.x.size(); ++i) {
      if (!std::isfinite(r.x[i])) return sample_ref(r, i) + ", column x: " + number_text(r.x[i]) + " is not a finite number";
      if (!std::isfinite(r.z[i])) return sample_ref(r, i) + ", column z: " + number_text(r.z[i]) + " is not a finite number";
      if (r.x[i] < o.input_min || r.x[i] > o.input_max)
        return outside_input_range_text(sample_ref(r, i), r.x[i], o.input_min, o.input_max);
    }
    total += r.x.size();
  }
  if (total < 2 * parameters)
    return "too few samples: " + std::to_string(total) + " for " + std::to_string(parameters) +
           " parameters (need at least " + std::to_string(2 * parameters) + ")";
  return {};
}

inline std::string check_layout(const FitOptions& o) {
  ModelParams<double> p;
  p.play_thresholds = o.play_thresholds;
  p.play_weights = o.play_thresholds;  // only the thresholds are checked here
  p.dz_thresholds = o.dz_output_thresholds;
  p.dz_weights = o.dz_output_thresholds;
  p.input_min = o.input_min;
  p.input_max = o.input_max;
  if (Error e = validate_model(p)) return "layout: " + to_string(e);
  if (!(std::isfinite(o.dead_zone_first_weight) && o.dead_zone_first_weight > 0))
    return "normalisation: dead_zone_first_weight must be finite and > 0 (got " + number_text(o.dead_zone_first_weight) + ")";
  return {};
}

inline std::string parameter_name(std::size_t idx, std::size_t n, bool rate) {
  const std::size_t plays = rate ? 2 * n : n;
  if (idx < n) return "play weight " + std::to_string(idx) + (rate ? " (alpha)" : "");
  if (idx < plays) return "play weight " + std::to_string(idx - n) + " rate slope (beta)";
  return "dead-zone weight " + std::to_string(idx - plays + 1);
}

inline std::string rank_message(const LsSolution& s, const FitOptions& o, bool rate) {
  const std::size_t n = o.play_thresholds.size();
  if (s.zero_column != std::numeric_limits<std::size_t>::max()) {
    const std::size_t plays = rate ? 2 * n : n;
    std::string why = s.zero_column < plays ? "the play never leaves 0 (or every record has velocity 0)"
                                            : "the displacement never exceeds that dead-zone threshold d' = " +
                                                  number_text(o.dz_output_thresholds[s.zero_column - plays + 1]);
    return "rank-deficient excitation: the regressor of " + parameter_name(s.zero_column, n, rate) + " is zero (" +
           why + ")";
  }
  return "rank-deficient excitation: rank " + std::to_string(s.rank) + " of " + std::to_string(s.column_norms.size()) +
         " (condition number " + number_text(s.condition_number) + " of the column-scaled regression, tolerance " +
         number_text(o.rank_tolerance) + "); the least-determined parameter is " + parameter_name(s.weakest, n, rate) +
         ": the input must reach every threshold and reverse with varied amplitudes";
}

// Regressor of one sample: play states (times v too for rate fits), then -S_d'_j[z], j >= 1.
struct Regressor {
  std::vector<double> r, d;
  bool rate = false;
  std::size_t size() const { return (rate ? 2 : 1) * r.size() + d.size() - 1; }
};

template <class F>
void for_each_row(const std::vector<Record>& recs, const Regressor& g, const std::vector<double>& velocities, F&& f,
                  const std::function<void(double)>& progress, std::size_t total, double base, double span) {
  const std::size_t n = g.r.size();
  std::vector<double> a(g.size());
  PlayBank<double> bank;  // H_r, eq (1), from the virgin state
  if (bank.configure(g.r)) return;  // the layout was validated before
  std::size_t done = 0;
  for (std::size_t ri = 0; ri < recs.size(); ++ri) {
    const Record& rec = recs[ri];
    const double v = velocities.empty() ? 0.0 : velocities[ri];
    bank.reset();
    for (std::size_t i = 0; i < rec.x.size(); ++i) {
      bank.update(rec.x[i]);
      const Span<const double> p = bank.state();
      std::size_t c = 0;
      for (std::size_t k = 0; k < n; ++k) a[c++] = p[k];
      if (g.rate)
        for (std::size_t k = 0; k < n; ++k) a[c++] = v * p[k];
      for (std::size_t j = 1; j < g.d.size(); ++j) a[c++] = -dead_zone(rec.z[i], g.d[j]);
      f(a.data(), rec.z[i], ri, i);
      if (progress && (++done % 65536 == 0))
        progress(base + span * static_cast<double>(done) / static_cast<double>(total));
    }
  }
}

inline std::string sign_string(const Conditioning<double>& c) {
  std::string s;
  for (auto v : c.sign) s += v == SlopeSign::negative ? '-' : v == SlopeSign::zero ? '0' : '+';
  return s;
}

}  // namespace detail

// The velocity of a record: mean |d signal/dt| over the record, from the total variation
// between turning points that reverse by more than 2 % of the range (so sensor noise
// does not count), divided by the duration `t.back() - t.front()`.
inline double record_velocity(const std::vector<double>& t, const std::vector<double>& s) {
  if (t.size() < 2 || s.size() != t.size()) return std::numeric_limits<double>::quiet_NaN();
  const auto [lo, hi] = std::minmax_element(s.begin(), s.end());
  const double band = 0.02 * (*hi - *lo);
  double variation = 0, anchor = s[0], extreme = s[0];
  int dir = 0;
  for (double v : s) {
    if (dir == 0) {
      if (v > anchor + band) {
        dir = 1;
        extreme = v;
      } else if (v < anchor - band) {
        dir = -1;
        extreme = v;
      }
    } else if (dir > 0) {
      if (v > extreme) {
        extreme = v;
      } else if (v < extreme - band) {
        variation += extreme - anchor;
        anchor = extreme;
        extreme = v;
        dir = -1;
      }
    } else {
      if (v < extreme) {
        extreme = v;
      } else if (v > extreme + band) {
        variation += anchor - extreme;
        anchor = extreme;
        extreme = v;
        dir = 1;
      }
    }
  }
  variation += std::fabs(extreme - anchor);
  return variation / (t.back() - t.front());
}

// z predicted by a fitted model on a record's input (from the virgin state): the forward
// model Gamma_v of math.md §5 (rate_model.hpp) at the record's velocity, which for a
// rate-independent fit (no slopes) is eq (5). Non-finite values if the model is invalid.
inline std::vector<double> predict(const FittedModel& m, const Record& rec) {
  RateModelParams<double> p;
  p.model = m.params();
  p.rate_slopes = m.rate_slopes;
  p.rate.source = RateSource::external;
  RateDependentPiModel<double> gamma;
  std::vector<double> z(rec.x.size(), std::numeric_limits<double>::quiet_NaN());
  if (gamma.configure(p)) return z;
  const double v = std::isfinite(rec.velocity) ? rec.velocity : 0.0;
  for (std::size_t i = 0; i < rec.x.size(); ++i) z[i] = gamma.step(rec.x[i], v);
  return z;
}

namespace detail {

// Fills the displacement error, conditioning and the forward dead zone from ws'.
inline bool finish(FittedModel& m, const std::vector<Record>& recs) {
  FitReport& rep = m.report;
  const std::size_t mz = m.dz_inverse_weights.size();
  double s = 0;
  for (std::size_t j = 0; j < mz; ++j) {
    s += m.dz_inverse_weights[j];
    if (!(s > 0)) {
      rep.error = "the fitted inverse dead zone is not invertible: cumulative weight " + std::to_string(j) + " = " +
                  number_text(s) + " <= 0 (use fewer dead zones, or a constrained fit)";
      return false;
    }
  }
  if (m.dz_thresholds.empty()) {
    m.dz_thresholds.assign(mz, 0.0);
    m.dz_weights.assign(mz, 0.0);
    inverse_weights<double>(m.dz_inverse_weights, m.dz_inverse_thresholds, m.dz_weights, m.dz_thresholds);
  }
  Conditioning<double> cond;
  cond.prepare(m.play_weights.size());
  analyse_conditioning<double>(m.play_weights, default_zero_tolerance<double>(), cond);
  rep.cumulative.assign(cond.cumulative.begin(), cond.cumulative.end());
  rep.sign_pattern = sign_string(cond);
  rep.well_conditioned = cond.well_conditioned();
  if (!m.rate_slopes.empty()) {
    double a = 0, b = 0;
    for (std::size_t k = 0; k < m.play_weights.size(); ++k) {
      a += m.play_weights[k];
      b += m.rate_slopes[k];
      if (b != 0 && -a / b > 0 && !(rep.sign_change_velocity <= -a / b)) rep.sign_change_velocity = -a / b;
    }
  }
  double se = 0, me = 0;
  std::size_t n = 0;
  for (const Record& r : recs) {
    const auto z = predict(m, r);
    for (std::size_t i = 0; i < z.size(); ++i) {
      const double e = z[i] - r.z[i];
      se += e * e;
      me = std::max(me, std::fabs(e));
      ++n;
    }
  }
  rep.rms_error = std::sqrt(se / static_cast<double>(std::max<std::size_t>(n, 1)));
  rep.max_error = me;
  if (!std::isfinite(rep.rms_error)) {
    rep.error = "the fitted model predicts non-finite displacements";
    return false;
  }
  rep.ok = true;
  return true;
}

inline void equation_residual(FittedModel& m, const std::vector<Record>& recs, const Regressor& g,
                              const std::vector<double>& vel, const Eigen::VectorXd& theta, double rhs_scale) {
  double se = 0, me = 0;
  std::size_t n = 0;
  const auto p = static_cast<std::size_t>(theta.size());
  for_each_row(
      recs, g, vel,
      [&](const double* a, double z, std::size_t, std::size_t) {
        double e = -rhs_scale * z;
        for (std::size_t j = 0; j < p; ++j) e += a[j] * theta(static_cast<Eigen::Index>(j));
        se += e * e;
        me = std::max(me, std::fabs(e));
        ++n;
      },
      {}, 1, 0, 0);
  m.report.equation_rms = std::sqrt(se / static_cast<double>(std::max<std::size_t>(n, 1)));
  m.report.equation_max = me;
}

// Unpacks theta = (w | alpha, beta | ws'_1..) into the model.
inline void unpack(FittedModel& m, const Eigen::VectorXd& theta, const FitOptions& o, bool rate) {
  const std::size_t n = o.play_thresholds.size(), mz = o.dz_output_thresholds.size();
  m.play_thresholds = o.play_thresholds;
  m.play_weights.assign(n, 0.0);
  for (std::size_t k = 0; k < n; ++k) m.play_weights[k] = theta(static_cast<Eigen::Index>(k));
  if (rate) {
    m.rate_slopes.assign(n, 0.0);
    for (std::size_t k = 0; k < n; ++k) m.rate_slopes[k] = theta(static_cast<Eigen::Index>(n + k));
  }
  const std::size_t off = rate ? 2 * n : n;
  m.dz_inverse_thresholds = o.dz_output_thresholds;
  m.dz_inverse_weights.assign(mz, 0.0);
  m.dz_inverse_weights[0] = 1.0 / o.dead_zone_first_weight;
  for (std::size_t j = 1; j < mz; ++j) m.dz_inverse_weights[j] = theta(static_cast<Eigen::Index>(off + j - 1));
  m.dz_thresholds.clear();
  m.dz_weights.clear();
  m.input_min = o.input_min;
  m.input_max = o.input_max;
}

struct Regression {
  Eigen::MatrixXd raug;
  LsSolution ls;
  Regressor g;
  std::vector<double> velocities;
  std::size_t total = 0;
  std::string error;
};

inline Regression regress(const std::vector<Record>& recs, const FitOptions& o, bool rate, double progress_span) {
  Regression out;
  out.g.r = o.play_thresholds;
  out.g.d = o.dz_output_thresholds;
  out.g.rate = rate;
  if (std::string e = check_layout(o); !e.empty()) {
    out.error = e;
    return out;
  }
  if (std::string e = check_records(recs, o, out.g.size(), out.total); !e.empty()) {
    out.error = e;
    return out;
  }
  if (rate) {
    for (const Record& r : recs) {
      if (!std::isfinite(r.velocity) || r.velocity < 0) {
        out.error = r.source + ": the record's velocity is unknown (" + number_text(r.velocity) + ")";
        return out;
      }
      out.velocities.push_back(r.velocity);
    }
    auto [lo, hi] = std::minmax_element(out.velocities.begin(), out.velocities.end());
    if (recs.size() < 2 || !(*hi > *lo * (1 + 1e-9) + 1e-300)) {
      out.error = "a rate fit needs records at two or more different velocities (three or more recommended)";
      return out;
    }
  }
  QrAccumulator acc(out.g.size());
  const double rhs = 1.0 / o.dead_zone_first_weight;
  for_each_row(
      recs, out.g, out.velocities, [&](const double* a, double z, std::size_t, std::size_t) { acc.add(a, rhs * z); },
      o.progress, out.total, 0.0, progress_span);
  out.raug = acc.factor();
  out.ls = solve_unconstrained(out.raug, o.rank_tolerance);
  if (!out.ls.ok) out.error = rank_message(out.ls, o, rate);
  return out;
}

inline void report_ls(FitReport& rep, const Regression& reg) {
  rep.samples = reg.total;
  rep.parameters = reg.g.size();
  rep.condition_number = reg.ls.condition_number;
  rep.rank = reg.ls.rank;
  rep.record_velocities = reg.velocities;
}

inline double auto_epsilon(const FitOptions& o, const std::vector<double>& w) {
  if (std::isfinite(o.epsilon) && o.epsilon > 0) return o.epsilon;
  double s = 0, mx = 0;
  for (double v : w) {
    s += v;
    mx = std::max(mx, std::fabs(s));
  }
  return 1e-3 * (mx > 0 ? mx : 1.0);
}

}  // namespace detail

// Equation-error least squares, eq (6), unconstrained (Eigen QR). With `rate`, the
// weights are affine in the record velocity: the regressors are p_k and v p_k and
// the unknowns alpha_k, beta_k (w_k(v) = alpha_k + beta_k v), the dead zone shared.
inline FittedModel fit_equation_error(const std::vector<Record>& recs, const FitOptions& o, bool rate = false) {
  FittedModel m;
  m.report.method = rate ? "rate" : "ls";
  detail::Regression reg = detail::regress(recs, o, rate, 0.8);
  detail::report_ls(m.report, reg);
  m.report.solver = "Eigen blocked Householder QR + SVD of the column-scaled factor";
  if (!reg.error.empty()) {
    m.report.error = reg.error;
    m.report.bad_data = true;
    return m;
  }
  detail::unpack(m, reg.ls.x, o, rate);
  detail::equation_residual(m, recs, reg.g, reg.velocities, reg.ls.x, 1.0 / o.dead_zone_first_weight);
  detail::finish(m, recs);
  if (o.progress) o.progress(1.0);
  return m;
}

// Equation-error least squares under constraints (NLopt LD_SLSQP on the QR factor; the
// constraints are bounds after a change of variables, so they hold exactly).
inline FittedModel fit_constrained(const std::vector<Record>& recs, const FitOptions& o) {
  FittedModel m;
  m.report.method = "constrained";
  detail::Regression reg = detail::regress(recs, o, false, 0.8);
  detail::report_ls(m.report, reg);
  if (!reg.error.empty()) {
    m.report.error = reg.error;
    m.report.bad_data = true;
    return m;
  }
  const std::size_t n = o.play_thresholds.size(), mz = o.dz_output_thresholds.size();
  const auto p = static_cast<Eigen::Index>(reg.g.size());
  const Eigen::MatrixXd r = reg.raug.topLeftCorner(p, p);
  const Eigen::VectorXd c = reg.raug.col(p).head(p);
  // theta = T phi + t0. Plays: phi = w (kuhnen) or S (invertibility). Dead zone:
  // phi_j = S'_j = ws'_0 + ws'_1 + ... + ws'_j (j >= 1), ws'_0 fixed.
  Eigen::MatrixXd tm = Eigen::MatrixXd::Identity(p, p);
  Eigen::VectorXd t0 = Eigen::VectorXd::Zero(p);
  const bool cum_plays = o.constraints == Constraints::invertibility;
  const auto ni = static_cast<Eigen::Index>(n);
  if (cum_plays)
    for (Eigen::Index k = 1; k < ni; ++k) tm(k, k - 1) = -1.0;
  const double s0 = 1.0 / o.dead_zone_first_weight;
  for (Eigen::Index j = 1; j < static_cast<Eigen::Index>(mz); ++j) {
    const Eigen::Index i = ni + j - 1;
    if (j > 1) tm(i, i - 1) = -1.0;
  }
  if (mz > 1) t0(ni) = -s0;
  const std::vector<double> w_ls(reg.ls.x.data(), reg.ls.x.data() + ni);
  const double eps = detail::auto_epsilon(o, w_ls);
  const double eps_dz = 1e-3 * s0;
  std::vector<double> lb(static_cast<std::size_t>(p), -HUGE_VAL), ub(static_cast<std::size_t>(p), HUGE_VAL);
  if (o.constraints == Constraints::kuhnen) {
    lb[0] = eps;
    for (std::size_t k = 1; k < n; ++k) lb[k] = 0.0;
  } else if (o.constraints == Constraints::invertibility) {
    for (std::size_t k = 0; k < n; ++k) lb[k] = eps;
  }
  if (o.constraints != Constraints::none)
    for (std::size_t j = 1; j < mz; ++j) {
      lb[n + j - 1] = eps_dz;      // inverse cumulative slope >= 1e-3 ws'_0
      ub[n + j - 1] = 1e6 * eps_dz;  // so the forward one (its reciprocal) >= 1e-3 ws_0
    }
  // start: the unconstrained solution in the new variables
  const Eigen::VectorXd phi0 = tm.triangularView<Eigen::Lower>().solve(reg.ls.x - t0);
  std::vector<double> phi(phi0.data(), phi0.data() + p);
  const SolverOutcome so = solve_bounded_ls(r * tm, c - r * t0, lb, ub, phi, o.max_evaluations);
  m.report.solver = so.message + " (epsilon " + number_text(eps) + ")";
  if (!so.ok) {
    m.report.error = "constrained fit: the solver failed: " + so.message;
    return m;
  }
  const Eigen::VectorXd theta = tm * Eigen::Map<const Eigen::VectorXd>(phi.data(), p) + t0;
  detail::unpack(m, theta, o, false);
  detail::equation_residual(m, recs, reg.g, {}, theta, s0);
  detail::finish(m, recs);
  if (m.report.ok && o.constraints != Constraints::none) {
    // The promise of the constrained fit: the result is invertible.
    ClassicalInverse<double> inv;
    if (Error e = inv.configure(m.params())) {
      m.report.ok = false;
      m.report.error = "constrained fit produced a model the classical inverse refuses: " + to_string(e);
    }
  }
  if (o.progress) o.progress(1.0);
  return m;
}

namespace detail {

struct OeContext {
  const std::vector<Record>* recs;
  const FittedModel* start;
  std::size_t n, mz, total;
  bool cum_plays, cum_dz, free_r;
  const std::vector<double>* scale;
  std::size_t evals = 0;
  double z2 = 1;
};

// Decodes phi (unscaled) into w, ws, r, d:
// phi = [plays (w or S): n][dz (ws_j or cumulative cs_j), j >= 1: mz-1][r gaps: n-1][d gaps: mz-1].
inline void decode(const OeContext& c, const double* ph, std::vector<double>& w, std::vector<double>& ws,
                   std::vector<double>& r, std::vector<double>& d) {
  w.resize(c.n);
  ws.resize(c.mz);
  r = c.start->play_thresholds;
  d = c.start->dz_thresholds;
  for (std::size_t k = 0; k < c.n; ++k) w[k] = c.cum_plays ? ph[k] - (k ? ph[k - 1] : 0.0) : ph[k];
  ws[0] = c.start->dz_weights[0];
  for (std::size_t j = 1; j < c.mz; ++j) {
    const double prev = j == 1 ? ws[0] : ph[c.n + j - 2];
    ws[j] = c.cum_dz ? ph[c.n + j - 1] - prev : ph[c.n + j - 1];
  }
  if (c.free_r) {
    const std::size_t o1 = c.n + c.mz - 1, o2 = o1 + c.n - 1;
    for (std::size_t k = 1; k < c.n; ++k) r[k] = r[k - 1] + ph[o1 + k - 1];
    for (std::size_t j = 1; j < c.mz; ++j) d[j] = d[j - 1] + ph[o2 + j - 1];
  }
}

// The sum of squared displacement errors of Gamma (eq (1), (3), (5): play() and
// dead_zone()) over the records, with its exact gradient by forward sensitivities:
// dp_k/dr_k is -1 on the rising branch (p = x - r), +1 on the falling one (p = x + r),
// and carried over while the play holds.
inline double output_error_objective(unsigned nvars, const double* xs, double* grad, void* data) {
  auto* c = static_cast<OeContext*>(data);
  ++c->evals;
  std::vector<double> ph(nvars);
  for (unsigned i = 0; i < nvars; ++i) ph[i] = xs[i] * (*c->scale)[i];
  std::vector<double> w, ws, r, d;
  decode(*c, ph.data(), w, ws, r, d);
  const std::size_t n = c->n, mz = c->mz;
  const std::size_t o1 = n + mz - 1, o2 = o1 + n - 1;
  std::vector<double> gw(n, 0.0), gws(mz, 0.0), gr(n, 0.0), gd(mz, 0.0);
  std::vector<double> p(n), dp(n);
  double sse = 0;
  for (const Record& rec : *c->recs) {
    std::fill(p.begin(), p.end(), 0.0);
    std::fill(dp.begin(), dp.end(), 0.0);
    for (std::size_t i = 0; i < rec.x.size(); ++i) {
      const double x = rec.x[i];
      double y = 0;
      for (std::size_t k = 0; k < n; ++k) {
        const double next = play(x, r[k], p[k]);
        if (next == x - r[k]) {
          dp[k] = -1.0;
        } else if (next != p[k]) {
          dp[k] = 1.0;
        }
        p[k] = next;
        y += w[k] * p[k];
      }
      double z = 0, dzdy = 0;
      for (std::size_t j = 0; j < mz; ++j) {
        z += ws[j] * dead_zone(y, d[j]);
        if (j == 0 || d[j] <= 0 || y > d[j]) dzdy += ws[j];
      }
      const double e = z - rec.z[i];
      sse += e * e;
      if (grad) {
        const double g2 = 2.0 * e;
        for (std::size_t k = 0; k < n; ++k) {
          gw[k] += g2 * dzdy * p[k];
          gr[k] += g2 * dzdy * w[k] * dp[k];
        }
        for (std::size_t j = 1; j < mz; ++j) {
          const bool on = y > d[j];
          gws[j] += g2 * (on ? y - d[j] : 0.0);
          gd[j] += g2 * (on ? -ws[j] : 0.0);
        }
      }
    }
  }
  if (grad) {
    std::vector<double> g(nvars, 0.0);
    for (std::size_t k = 0; k < n; ++k) g[k] = c->cum_plays ? gw[k] - (k + 1 < n ? gw[k + 1] : 0.0) : gw[k];
    for (std::size_t j = 1; j < mz; ++j) g[n + j - 1] = c->cum_dz ? gws[j] - (j + 1 < mz ? gws[j + 1] : 0.0) : gws[j];
    if (c->free_r) {
      double acc = 0;
      for (std::size_t k = n; k-- > 1;) {
        acc += gr[k];
        g[o1 + k - 1] = acc;
      }
      acc = 0;
      for (std::size_t j = mz; j-- > 1;) {
        acc += gd[j];
        g[o2 + j - 1] = acc;
      }
    }
    for (unsigned i = 0; i < nvars; ++i) grad[i] = g[i] * (*c->scale)[i] / c->z2;
  }
  return sse / c->z2;
}

}  // namespace detail

// Output-error refinement: minimise the displacement error itself (NLopt LD_SLSQP, exact
// gradients by forward sensitivities), from the equation-error solution (constrained
// when o.constraints != none). With o.free_thresholds, also r_1.. and d_1.. move, as
// positive gaps (kept strictly increasing: every gap >= 1e-3 of its starting value).
inline FittedModel fit_output_error(const std::vector<Record>& recs, const FitOptions& o) {
  FittedModel m = o.constraints == Constraints::none ? fit_equation_error(recs, o) : fit_constrained(recs, o);
  const std::string start_solver = m.report.solver;
  m.report.method = "output-error";
  if (!m.report.ok) return m;
  const std::size_t n = m.play_weights.size(), mz = m.dz_weights.size();
  const bool cum_plays = o.constraints == Constraints::invertibility;
  const bool cum_dz = o.constraints != Constraints::none;
  const bool free_r = o.free_thresholds;
  // phi = [plays (w or S): n][dz (ws_j or cumulative cs_j), j >= 1: mz-1][r gaps: n-1][d gaps: mz-1]
  const std::size_t nv = n + (mz - 1) + (free_r ? (n - 1) + (mz - 1) : 0);
  std::vector<double> phi(nv), lb(nv, -HUGE_VAL), ub(nv, HUGE_VAL), scale(nv, 1.0);
  {
    double s = 0;
    for (std::size_t k = 0; k < n; ++k) {
      s += m.play_weights[k];
      phi[k] = cum_plays ? s : m.play_weights[k];
    }
    double cs = m.dz_weights[0];
    for (std::size_t j = 1; j < mz; ++j) {
      cs += m.dz_weights[j];
      phi[n + j - 1] = cum_dz ? cs : m.dz_weights[j];
    }
    if (free_r) {
      for (std::size_t k = 1; k < n; ++k) {
        const double gap = m.play_thresholds[k] - m.play_thresholds[k - 1];
        phi[n + mz - 1 + k - 1] = gap;
        lb[n + mz - 1 + k - 1] = 1e-3 * gap;
      }
      for (std::size_t j = 1; j < mz; ++j) {
        const double gap = m.dz_thresholds[j] - m.dz_thresholds[j - 1];
        phi[n + mz - 1 + n - 1 + j - 1] = gap;
        lb[n + mz - 1 + n - 1 + j - 1] = 1e-3 * gap;
      }
    }
  }
  const double eps = detail::auto_epsilon(o, m.play_weights);
  if (o.constraints == Constraints::kuhnen) {
    lb[0] = eps;
    for (std::size_t k = 1; k < n; ++k) lb[k] = 0.0;
  } else if (cum_plays) {
    for (std::size_t k = 0; k < n; ++k) lb[k] = eps;
  }
  if (cum_dz)
    for (std::size_t j = 1; j < mz; ++j) {
      lb[n + j - 1] = 1e-3 * m.dz_weights[0];  // forward cumulative slope >= 1e-3 ws_0
      ub[n + j - 1] = 1e3 * m.dz_weights[0];   // inverse one >= 1e-3 ws'_0
    }
  for (std::size_t i = 0; i < nv; ++i) scale[i] = std::max(std::fabs(phi[i]), 1e-3);

  detail::OeContext ctx{&recs, &m, n, mz, m.report.samples, cum_plays, cum_dz, free_r, &scale};
  double zz = 0;
  for (const Record& r : recs)
    for (double z : r.z) zz += z * z;
  ctx.z2 = std::max(zz, 1e-300);

  nlopt::opt opt(nlopt::LD_SLSQP, static_cast<unsigned>(nv));
  std::vector<double> xs(nv), lbs(nv), ubs(nv);
  for (std::size_t i = 0; i < nv; ++i) {
    xs[i] = phi[i] / scale[i];
    lbs[i] = std::isfinite(lb[i]) ? lb[i] / scale[i] : -HUGE_VAL;
    ubs[i] = std::isfinite(ub[i]) ? ub[i] / scale[i] : HUGE_VAL;
    xs[i] = std::min(std::max(xs[i], lbs[i]), ubs[i]);
  }
  opt.set_lower_bounds(lbs);
  opt.set_upper_bounds(ubs);
  opt.set_min_objective(detail::output_error_objective, &ctx);
  opt.set_ftol_rel(1e-12);
  opt.set_xtol_rel(1e-10);
  opt.set_maxeval(o.max_evaluations);
  nlopt::result res = nlopt::FAILURE;
  double fmin = 0;
  bool ok = true;
  std::string fail;
  try {
    res = opt.optimize(xs, fmin);
  } catch (const nlopt::roundoff_limited&) {
    res = nlopt::ROUNDOFF_LIMITED;
  } catch (const std::exception& e) {
    ok = false;
    fail = e.what();
  }
  m.report.solver = start_solver + "; then NLopt LD_SLSQP (output error): " +
                    (ok ? std::string(nlopt_result_name(res)) : "failed: " + fail) + " after " +
                    std::to_string(ctx.evals) + " evaluations";
  if (!ok) {
    m.report.ok = false;
    m.report.error = "output-error refinement: the solver failed: " + fail;
    return m;
  }
  for (std::size_t i = 0; i < nv; ++i) phi[i] = std::min(std::max(xs[i] * scale[i], lb[i]), ub[i]);
  std::vector<double> w, ws, r, d;
  detail::decode(ctx, phi.data(), w, ws, r, d);
  FittedModel out = m;
  out.play_weights = w;
  out.play_thresholds = r;
  out.dz_weights = ws;
  out.dz_thresholds = d;
  // the inverse dead zone that matches (eq 9)
  out.dz_inverse_weights.assign(mz, 0.0);
  out.dz_inverse_thresholds.assign(mz, 0.0);
  inverse_weights<double>(out.dz_weights, out.dz_thresholds, out.dz_inverse_weights, out.dz_inverse_thresholds);
  out.report.ok = false;
  detail::finish(out, recs);
  if (out.report.ok && o.constraints != Constraints::none) {
    ClassicalInverse<double> inv;
    if (Error e = inv.configure(out.params())) {
      out.report.ok = false;
      out.report.error = "output-error fit produced a model the classical inverse refuses: " + to_string(e);
    }
  }
  if (o.progress) o.progress(1.0);
  return out;
}

// The affine rate law from records at several velocities (triangle waves): each
// record's velocity is Record::velocity, or estimated with record_velocity from `t`
// (pass the time columns in `times`, same order as recs; the signal is z or x by
// o.rate_signal). One equation-error regression with unknowns alpha_k, beta_k and the
// shared inverse dead zone, equivalent to fitting rate-independent weights per velocity
// and regressing each weight on the velocity when the dead zone is the same.
inline FittedModel fit_rate(std::vector<Record> recs, const FitOptions& o,
                            const std::vector<std::vector<double>>& times = {}) {
  for (std::size_t i = 0; i < recs.size(); ++i)
    if (!std::isfinite(recs[i].velocity) && i < times.size())
      recs[i].velocity = record_velocity(times[i], o.rate_signal == RateSignal::output ? recs[i].z : recs[i].x);
  return fit_equation_error(recs, o, true);
}

inline FittedModel fit(FitMethod method, const std::vector<Record>& recs, const FitOptions& o,
                       const std::vector<std::vector<double>>& times = {}) {
  switch (method) {
    case FitMethod::equation_error: return fit_equation_error(recs, o);
    case FitMethod::constrained: return fit_constrained(recs, o);
    case FitMethod::output_error: return fit_output_error(recs, o);
    case FitMethod::rate: return fit_rate(recs, o, times);
  }
  return {};
}

}  // namespace pihyst::identify
