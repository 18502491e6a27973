#pragma once
// Equation error, eq (6) (Kuhnen), by unconstrained least squares (Eigen QR).
//
// With the inverse dead zone y = ws'^T S_d'[z] on the displacement axis, the error
// E(t) = w^T H_r[x](t) - ws'^T S_d'[z(t)]  is linear in the play weights w and the
// inverse dead-zone weights ws'. It is homogeneous (w = 0, ws' = 0 gives E = 0), and the
// data cannot tell Gamma from the rescaled model (a w, ws / a, a d), which has the same
// input-output map. NORMALISATION: the forward dead-zone weight ws_0 is fixed to
// FitOptions::dead_zone_first_weight (default 1), i.e. ws'_0 = 1 / ws_0, so the
// regression is
//     sum_k w_k p_k(t) - sum_{j>=1} ws'_j S_d'_j[z(t)] = ws'_0 z(t).
// The thresholds d' of the inverse dead zone are given on the displacement axis (they
// do not depend on the scale); the forward (ws, d) follow from eq (9).
// Every record starts from the virgin state (plays at 0, as after the actuator was
// discharged), and is sampled densely enough that the plays see every input sample.
// With record velocities (rate.hpp) the weights are affine in the velocity, math.md §5:
// the regressors are p_k and v p_k, the unknowns alpha_k and beta_k, the dead zone shared.
// With creep (math.md §8) the regressors gain the creep states c_ji (one column per
// (threshold, tau), or per threshold averaged over the tau), from rest at each record's
// first input, after the dead-zone columns. A creep state shadows the play of its
// threshold (c_(r,tau) -> p_r at rest), so where r_j is a play threshold the column is
// the creep's transient c_ji - p_j and that play's coefficient absorbs sum_i u_ji (undone
// in unpack): the same least-squares problem, far better conditioned. A small ridge on the
// column-scaled creep weights (CreepFitOptions::ridge) keeps many taus well posed.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "pihyst/dead_zone.hpp"
#include "pihyst/identify/fit_error.hpp"
#include "pihyst/identify/fitted_model.hpp"
#include "pihyst/identify/least_squares.hpp"
#include "pihyst/identify/options.hpp"
#include "pihyst/identify/records.hpp"
#include "pihyst/creep.hpp"
#include "pihyst/identify/creep_holds.hpp"
#include "pihyst/text/number_text.hpp"
#include "pihyst/play_operator.hpp"

namespace pihyst::identify {
namespace detail {

inline std::string parameter_name(std::size_t idx, std::size_t n, bool rate, std::size_t mz = 0) {
  const std::size_t plays = rate ? 2 * n : n;
  if (idx < n) return "play weight " + std::to_string(idx) + (rate ? " (alpha)" : "");
  if (idx < plays) return "play weight " + std::to_string(idx - n) + " rate slope (beta)";
  if (mz == 0 || idx < plays + mz - 1) return "dead-zone weight " + std::to_string(idx - plays + 1);
  return "creep weight " + std::to_string(idx - plays - mz + 1);
}

// Rank deficiency is the data's: FitError (data, field "excitation", index the parameter).
[[noreturn]] inline void rank_deficient(const LsSolution& s, const FitOptions& o, bool rate) {
  const std::size_t n = o.play_thresholds.size();
  if (s.zero_column != std::numeric_limits<std::size_t>::max()) {
    const std::size_t plays = rate ? 2 * n : n, mz = o.dz_output_thresholds.size();
    std::string why = s.zero_column < plays ? "the play never leaves 0 (or every record has velocity 0)"
                      : s.zero_column < plays + mz - 1
                          ? "the displacement never exceeds that dead-zone threshold d' = " +
                                text::number_text(o.dz_output_thresholds[s.zero_column - plays + 1])
                          : std::string("that creep operator never moves");
    throw FitError(FitError::Kind::data,
                   "rank-deficient excitation: the regressor of " + parameter_name(s.zero_column, n, rate, mz) + " is zero (" +
                       why + ")",
                   "excitation", s.zero_column, 0.0);
  }
  throw FitError(FitError::Kind::data,
                 "rank-deficient excitation: rank " + std::to_string(s.rank) + " of " +
                     std::to_string(s.column_norms.size()) + " (condition number " + text::number_text(s.condition_number) +
                     " of the column-scaled regression, tolerance " + text::number_text(o.rank_tolerance) +
                     "); the least-determined parameter is " + parameter_name(s.weakest, n, rate, o.dz_output_thresholds.size()) +
                     ": the input must reach every threshold and reverse with varied amplitudes",
                 "excitation", s.weakest, s.condition_number);
}

// Regressor of one sample: play states (times v too for rate fits), then -S_d'_j[z], j >= 1,
// then the creep columns.
struct Regressor {
  std::vector<double> r, d;
  bool rate = false;
  CreepFitOptions creep{};
  std::vector<std::size_t> creep_play;  // per creep threshold: the play of the same r, or npos
  std::vector<double> periods;          // per record (creep only)
  std::size_t creep_columns() const {
    if (!creep.enabled()) return 0;
    return creep.averaged ? creep.thresholds.size() : creep.thresholds.size() * creep.time_constants.size();
  }
  std::size_t size() const { return (rate ? 2 : 1) * r.size() + d.size() - 1 + creep_columns(); }
  std::size_t creep_offset() const { return size() - creep_columns(); }
};

// Each creep threshold's play (an equal threshold, relative 1e-12), or npos.
inline std::vector<std::size_t> match_creep_plays(const std::vector<double>& cr, const std::vector<double>& r) {
  std::vector<std::size_t> out(cr.size(), std::numeric_limits<std::size_t>::max());
  for (std::size_t j = 0; j < cr.size(); ++j)
    for (std::size_t k = 0; k < r.size(); ++k)
      if (std::fabs(cr[j] - r[k]) <= 1e-12 * std::fmax(1.0, std::fabs(r[k]))) out[j] = k;
  return out;
}

template <class F>
void for_each_row(const std::vector<Record>& recs, const Regressor& g, const std::vector<double>& velocities, F&& f,
                  const std::function<void(double)>& progress, std::size_t total, double base, double span) {
  const std::size_t n = g.r.size();
  std::vector<double> a(g.size());
  PlayBank<double> bank;  // H_r, eq (1), from the virgin state
  if (bank.configure(g.r)) return;  // the layout was validated before
  const std::size_t nr = g.creep.thresholds.size(), nt = g.creep.time_constants.size();
  const std::vector<double> unit(nr * nt, 1.0);
  std::size_t done = 0;
  for (std::size_t ri = 0; ri < recs.size(); ++ri) {
    const Record& rec = recs[ri];
    const double v = velocities.empty() ? 0.0 : velocities[ri];
    bank.reset();
    CreepBank<double> creep;  // the states c_ji (math.md §8.1), at rest at the first input
    if (g.creep.enabled()) {
      if (creep.configure({g.creep.thresholds, g.creep.time_constants, unit, g.periods[ri]})) return;  // validated before
      if (!rec.x.empty()) creep.relax(rec.x[0]);
    }
    for (std::size_t i = 0; i < rec.x.size(); ++i) {
      bank.update(rec.x[i]);
      const Span<const double> p = bank.state();
      std::size_t c = 0;
      for (std::size_t k = 0; k < n; ++k) a[c++] = p[k];
      if (g.rate)
        for (std::size_t k = 0; k < n; ++k) a[c++] = v * p[k];
      for (std::size_t j = 1; j < g.d.size(); ++j) a[c++] = -dead_zone(rec.z[i], g.d[j]);
      if (g.creep.enabled()) {
        const Span<const double> cs = creep.state();  // before x_i: K_i depends on x up to i - 1
        for (std::size_t j = 0; j < nr; ++j) {
          const double shadow = g.creep_play[j] < n ? p[g.creep_play[j]] : 0.0;
          if (g.creep.averaged) {
            double s = 0;
            for (std::size_t t = 0; t < nt; ++t) s += cs[j * nt + t] - shadow;
            a[c++] = s / static_cast<double>(nt);
          } else {
            for (std::size_t t = 0; t < nt; ++t) a[c++] = cs[j * nt + t] - shadow;
          }
        }
        creep.advance(rec.x[i]);
      }
      if (rec.counts(i)) f(a.data(), rec.z[i], ri, i);
      if (progress && (++done % 65536 == 0))
        progress(base + span * static_cast<double>(done) / static_cast<double>(total));
    }
  }
}

// The eq (6) residual of parameters theta over the records (report only).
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

// Unpacks theta = (w | alpha, beta | ws'_1.. | creep) into the model; a play that
// shadows creep columns gives back what it absorbed (w_k = theta_k - sum of their u).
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
  m.creep_thresholds.clear();
  m.creep_time_constants.clear();
  m.creep_weights.clear();
  if (o.creep.enabled()) {
    const std::size_t nr = o.creep.thresholds.size(), nt = o.creep.time_constants.size();
    const std::size_t cols = o.creep.averaged ? nr : nr * nt, c0 = off + mz - 1;
    m.creep_thresholds = o.creep.thresholds;
    m.creep_time_constants = o.creep.time_constants;
    for (std::size_t c = 0; c < cols; ++c) m.creep_weights.push_back(theta(static_cast<Eigen::Index>(c0 + c)));
    const auto shadow = match_creep_plays(o.creep.thresholds, o.play_thresholds);
    for (std::size_t j = 0; j < nr; ++j) {
      if (shadow[j] >= n) continue;
      double s = 0;
      if (o.creep.averaged) {
        s = m.creep_weights[j];
      } else {
        for (std::size_t t = 0; t < nt; ++t) s += m.creep_weights[j * nt + t];
      }
      m.play_weights[shadow[j]] -= s;
    }
  }
  m.dz_thresholds.clear();
  m.dz_weights.clear();
  m.input_min = o.input_min;
  m.input_max = o.input_max;
}

// The ridge on the creep weights: rows sqrt(ridge) |a_c| e_c (b = 0) folded into the
// factor, i.e. ridge times the squared creep weights of the column-scaled problem.
inline Eigen::MatrixXd add_creep_ridge(const Eigen::MatrixXd& raug, std::size_t first, std::size_t count, double ridge) {
  if (count == 0 || !(ridge > 0)) return raug;
  const Eigen::Index q = raug.rows(), p = q - 1;
  Eigen::MatrixXd stacked = Eigen::MatrixXd::Zero(q + static_cast<Eigen::Index>(count), q);
  stacked.topRows(q) = raug;
  for (std::size_t c = 0; c < count; ++c) {
    const auto col = static_cast<Eigen::Index>(first + c);
    stacked(q + static_cast<Eigen::Index>(c), col) = std::sqrt(ridge) * raug.col(col).head(p).norm();
  }
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(stacked);
  return qr.matrixQR().topRows(q).triangularView<Eigen::Upper>();
}

struct Regression {
  Eigen::MatrixXd raug;
  LsSolution ls;
  Regressor g;
  std::vector<double> velocities;
  std::size_t total = 0;
};

// The eq (6) regression over the records (streaming QR), checked options and records
// first; `velocities` (one per record, or empty) makes it the rate regression. With
// `fixed_creep` (the creep weights, known) the creep's share moves to the right-hand side
// and only H and the dead zone are unknowns. Fills the report's sizes and conditioning,
// then throws FitError (data) on rank deficiency.
inline Regression regress(const std::vector<Record>& recs, const FitOptions& o, const std::vector<double>& velocities,
                          double progress_span, FitReport& rep, const Eigen::VectorXd* fixed_creep = nullptr) {
  Regression out;
  out.g.r = o.play_thresholds;
  out.g.d = o.dz_output_thresholds;
  out.g.rate = !velocities.empty();
  out.velocities = velocities;
  check_options(o);
  out.g.creep = o.creep;
  out.g.creep_play = match_creep_plays(o.creep.thresholds, o.play_thresholds);
  out.total = check_records(recs, o.input_min, o.input_max, out.g.size());
  if (o.creep.enabled()) {
    double longest = 0;
    std::size_t which = 0;
    for (std::size_t i = 0; i < recs.size(); ++i) {
      out.g.periods.push_back(record_period(recs[i]));
      const double len = recs[i].t.back() - recs[i].t.front();
      if (len > longest) {
        longest = len;
        which = i;
      }
    }
    const double tau = *std::max_element(o.creep.time_constants.begin(), o.creep.time_constants.end());
    const std::size_t ti = static_cast<std::size_t>(
        std::max_element(o.creep.time_constants.begin(), o.creep.time_constants.end()) - o.creep.time_constants.begin());
    const std::string what = "creep time constant " + text::number_text(tau) + " s (creep.time_constants[" +
                             std::to_string(ti) + "]) and the longest record, " + recs[which].source + ", " +
                             text::number_text(longest) + " s long";
    // a record shorter than tau / 100 sees that operator move by less than 1 %: refused
    if (tau > 100 * longest)
      throw FitError(FitError::Kind::data, what + ": the records are too short to see the creep (need at least tau / 100)",
                     "creep.time_constants", ti, tau);
    if (tau > longest) rep.warnings.push_back(what + ": that creep weight is extrapolated beyond the records");
  }
  const std::size_t c0 = out.g.creep_offset(), nc = out.g.creep_columns();
  QrAccumulator acc(fixed_creep ? c0 : out.g.size());
  const double rhs = 1.0 / o.dead_zone_first_weight;
  for_each_row(
      recs, out.g, out.velocities,
      [&](const double* a, double z, std::size_t, std::size_t) {
        double known = 0;
        if (fixed_creep)
          for (std::size_t c = 0; c < nc; ++c) known += a[c0 + c] * (*fixed_creep)(static_cast<Eigen::Index>(c));
        acc.add(a, rhs * z - known);
      },
      o.progress, out.total, 0.0, progress_span);
  if (o.creep.enabled() && rep.creep_source.empty()) rep.creep_source = "joint";
  out.raug = fixed_creep ? acc.factor() : add_creep_ridge(acc.factor(), c0, nc, o.creep.ridge);
  out.ls = solve_unconstrained(out.raug, o.rank_tolerance);
  rep.samples = out.total;
  rep.parameters = out.g.size();
  rep.condition_number = out.ls.condition_number;
  rep.rank = out.ls.rank;
  rep.record_velocities = out.velocities;
  if (!out.ls.ok) rank_deficient(out.ls, o, out.g.rate);
  return out;
}

struct HoldCreep {
  Eigen::VectorXd u;  // the creep weights in the regression's column order
  bool ok = false;    // false: no creep, or the creep is fitted jointly with H
};

// The creep weights from the records' holds when CreepFitOptions::source says so (math.md
// §8.5), noting the holds in the report: H and the dead zone without creep, then the creep
// from the holds through that dead zone, in proportion to that fit's play weights. Throws
// FitError when the holds cannot give them.
inline HoldCreep creep_from_holds_or_none(const std::vector<Record>& recs, const FitOptions& o,
                                          const std::vector<double>& velocities, FitReport& rep) {
  HoldCreep out;
  if (!o.creep.enabled() || o.creep.source != CreepFitOptions::Source::holds) return out;
  const auto shadow = match_creep_plays(o.creep.thresholds, o.play_thresholds);
  if (!std::all_of(shadow.begin(), shadow.end(), [&](std::size_t k) { return k < o.play_thresholds.size(); }))
    throw FitError(FitError::Kind::options,
                   "creep source 'holds' takes the creep in proportion to the plays: the creep thresholds must be "
                   "the plays' (--creep N with N = --plays)",
                   "creep.source");
  CreepFitOptions c = o.creep;
  if (std::isnan(c.hold_tolerance)) c.hold_tolerance = 1e-6 * (o.input_max - o.input_min);
  std::vector<double> periods;
  for (const Record& r : recs) periods.push_back(r.t.size() >= 2 ? record_period(r) : 1.0);
  const HoldScan s = scan_holds(recs, periods, c);
  rep.creep_source = "holds";
  rep.creep_holds = s.holds;
  rep.creep_hold_seconds = s.seconds;
  if (s.holds == 0)
    throw FitError(FitError::Kind::data,
                   "creep source 'holds': the records hold their input nowhere for " + text::number_text(c.hold_settle_s) +
                       " + " + text::number_text(c.hold_min_s) + " s after a change (within " + text::number_text(c.hold_tolerance) +
                       " V)",
                   "creep.source");
  FitOptions plain = o;
  plain.creep = {};
  FitReport scratch;
  const Regression first = regress(recs, plain, velocities, 0.3, scratch);
  // the inverse dead zone y = ws'^T S_d'[z] of that fit (d'_0 = 0, ws'_0 the normalisation)
  std::vector<double> ws{1.0 / o.dead_zone_first_weight};
  const std::size_t off = (first.g.rate ? 2 : 1) * o.play_thresholds.size();
  for (std::size_t j = 1; j < o.dz_output_thresholds.size(); ++j)
    ws.push_back(first.ls.x(static_cast<Eigen::Index>(off + j - 1)));
  DeadZoneSet<double> y;
  if (y.configure(o.dz_output_thresholds, ws))
    throw FitError(FitError::Kind::result, "the fit without creep gave a dead zone that is not finite", "dead_zone");
  std::vector<double> profile;  // each creep threshold's play weight
  for (std::size_t k : shadow) profile.push_back(first.ls.x(static_cast<Eigen::Index>(k)));
  const HoldFit hf = fit_creep_from_holds(recs, periods, c, y, profile);
  if (!hf.ok)
    throw FitError(FitError::Kind::data, "the creep fit on the records' holds failed (no creep to see in them)",
                   "creep.source");
  out.u = hf.u;
  out.ok = true;
  return out;
}

// fit_equation_error, at the records' velocities when `velocities` is not empty.
inline FittedModel fit_equation_error(const std::vector<Record>& recs, const FitOptions& o,
                                      const std::vector<double>& velocities, const char* method) {
  FittedModel m;
  m.report.method = method;
  m.report.solver = "Eigen blocked Householder QR + SVD of the column-scaled factor";
  const double rhs = 1.0 / o.dead_zone_first_weight;
  const HoldCreep held = creep_from_holds_or_none(recs, o, velocities, m.report);
  if (held.ok) {
    const Regression reg = regress(recs, o, velocities, 0.5, m.report, &held.u);
    Eigen::VectorXd theta(static_cast<Eigen::Index>(reg.g.size()));
    theta << reg.ls.x, held.u;
    m.report.parameters = reg.g.size();
    unpack(m, theta, o, reg.g.rate);
    equation_residual(m, recs, reg.g, reg.velocities, theta, rhs);
  } else {
    const Regression reg = regress(recs, o, velocities, 0.8, m.report);
    unpack(m, reg.ls.x, o, reg.g.rate);
    equation_residual(m, recs, reg.g, reg.velocities, reg.ls.x, rhs);
  }
  finish(m, recs);
  if (o.progress) o.progress(1.0);
  return m;
}

}  // namespace detail

// Equation-error least squares, eq (6), unconstrained. Throws FitError.
inline FittedModel fit_equation_error(const std::vector<Record>& recs, const FitOptions& o) {
  return detail::fit_equation_error(recs, o, {}, "ls");
}

}  // namespace pihyst::identify
