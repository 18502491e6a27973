#pragma once
// Equation-error least squares, eq (6), under constraints: eq (10)-(11) (Kuhnen) or
// only what the inverse needs (S_k >= eps), with an invertible dead zone (NLopt LD_SLSQP
// on the QR factor; the constraints are bounds after a change of variables, so they hold
// exactly). The result is a model the classical inverse (eq 9) accepts. With creep
// (math.md §8) its weights are kept >= 0 (Kuhnen's constraint) in both constrained
// modes; the play variables are those of H itself (a play's column also carries the creep
// it shadows, equation_error.hpp), so S_k >= eps holds for the H the compensator inverts.
#include <cmath>
#include <cstddef>
#include <vector>

#include <Eigen/Dense>

#include "pihyst/identify/equation_error.hpp"
#include "pihyst/identify/fit_error.hpp"
#include "pihyst/identify/fitted_model.hpp"
#include "pihyst/identify/least_squares.hpp"
#include "pihyst/identify/options.hpp"
#include "pihyst/identify/records.hpp"
#include "pihyst/text/number_text.hpp"

namespace pihyst::identify {

// Throws FitError.
inline FittedModel fit_constrained(const std::vector<Record>& recs, const FitOptions& o) {
  FittedModel m;
  m.report.method = "constrained";
  // creep from the holds (math.md §8.5): known here, so only H and the dead zone are bounded
  const detail::HoldCreep held = detail::creep_from_holds_or_none(recs, o, {}, m.report);
  const detail::Regression reg =
      detail::regress(recs, o, {}, 0.8, m.report, held.ok ? &held.u : nullptr);
  const std::size_t n = o.play_thresholds.size(), mz = o.dz_output_thresholds.size();
  const auto p = static_cast<Eigen::Index>(held.ok ? reg.g.creep_offset() : reg.g.size());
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
  // creep: phi = u; the play a creep threshold shadows carries sum of its u (theta_k = w_k + ...)
  const std::size_t c0 = reg.g.creep_offset(), nc = held.ok ? 0 : reg.g.creep_columns();
  if (held.ok) {  // theta_k = w_k + sum of the known u of the creep thresholds it shadows
    const std::size_t nt = o.creep.averaged ? 1 : o.creep.time_constants.size();
    for (std::size_t j = 0; j < o.creep.thresholds.size(); ++j)
      for (std::size_t t = 0; t < nt; ++t)
        t0(static_cast<Eigen::Index>(reg.g.creep_play[j])) += held.u(static_cast<Eigen::Index>(j * nt + t));
  }
  if (nc > 0) {
    const std::size_t nt = o.creep.averaged ? 1 : o.creep.time_constants.size();
    for (std::size_t j = 0; j < o.creep.thresholds.size(); ++j) {
      const std::size_t k = reg.g.creep_play[j];
      if (k >= n) continue;
      for (std::size_t t = 0; t < nt; ++t) tm(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(c0 + j * nt + t)) = 1.0;
    }
  }
  const std::vector<double> w_ls(reg.ls.x.data(), reg.ls.x.data() + ni);
  const double eps = detail::auto_epsilon(o, w_ls);
  std::vector<double> lb(static_cast<std::size_t>(p), -HUGE_VAL), ub(static_cast<std::size_t>(p), HUGE_VAL);
  if (o.constraints == Constraints::kuhnen) {
    lb[0] = eps;
    for (std::size_t k = 1; k < n; ++k) lb[k] = 0.0;
  } else if (o.constraints == Constraints::invertibility) {
    for (std::size_t k = 0; k < n; ++k) lb[k] = eps;
  }
  if (o.constraints != Constraints::none) {
    for (std::size_t j = 1; j < mz; ++j) {
      // the inverse cumulative slope, so the forward one (its reciprocal) too, within
      // [1/ratio, ratio] x its first (FitOptions::dead_zone_slope_ratio)
      lb[n + j - 1] = s0 / o.dead_zone_slope_ratio;
      ub[n + j - 1] = s0 * o.dead_zone_slope_ratio;
    }
    for (std::size_t q = 0; q < nc; ++q) lb[c0 + q] = 0.0;  // creep weights >= 0
  }
  // start: the unconstrained solution in the new variables
  const Eigen::VectorXd phi0 = nc > 0 ? Eigen::VectorXd(tm.partialPivLu().solve(reg.ls.x - t0))
                                      : Eigen::VectorXd(tm.triangularView<Eigen::Lower>().solve(reg.ls.x - t0));
  std::vector<double> phi(phi0.data(), phi0.data() + p);
  const SolverOutcome so = solve_bounded_ls(r * tm, c - r * t0, lb, ub, phi, o.max_evaluations);
  m.report.solver = so.message + " (epsilon " + text::number_text(eps) + ")";
  if (!so.ok)
    throw FitError(FitError::Kind::result, "constrained fit: the solver failed: " + so.message, "solver", no_index,
                   static_cast<double>(so.status));
  Eigen::VectorXd theta = tm * Eigen::Map<const Eigen::VectorXd>(phi.data(), p) + t0;
  if (held.ok) {
    Eigen::VectorXd full(static_cast<Eigen::Index>(reg.g.size()));
    full << theta, held.u;
    theta = full;
  }
  detail::unpack(m, theta, o, false);
  detail::equation_residual(m, recs, reg.g, {}, theta, s0);
  detail::finish(m, recs);
  if (o.constraints != Constraints::none) detail::require_invertible(m, "constrained fit");
  if (o.progress) o.progress(1.0);
  return m;
}

}  // namespace pihyst::identify
