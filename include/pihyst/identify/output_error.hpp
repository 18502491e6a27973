#pragma once
// Output error: the displacement error of the simulated model itself is minimised, from
// the equation-error solution (constrained unless Constraints::none).
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <exception>
#include <string>
#include <vector>

#include <nlopt.hpp>

#include "pihyst/classical_inverse.hpp"
#include "pihyst/dead_zone.hpp"
#include "pihyst/identify/constrained.hpp"
#include "pihyst/identify/equation_error.hpp"
#include "pihyst/identify/fit_error.hpp"
#include "pihyst/identify/fitted_model.hpp"
#include "pihyst/identify/least_squares.hpp"
#include "pihyst/identify/options.hpp"
#include "pihyst/identify/records.hpp"
#include "pihyst/play_operator.hpp"

namespace pihyst::identify {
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
      if (!rec.counts(i)) continue;  // the start-up (or held out): the plays run, its error does not count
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
// Throws FitError.
inline FittedModel fit_output_error(const std::vector<Record>& recs, const FitOptions& o) {
  if (o.creep.enabled())
    throw FitError(FitError::Kind::options, "the output-error fit has no creep stage; fit creep with ls or constrained",
                   "creep", no_index, static_cast<double>(o.creep.thresholds.size()));
  FittedModel m = o.constraints == Constraints::none ? fit_equation_error(recs, o) : fit_constrained(recs, o);
  const std::string start_solver = m.report.solver;
  m.report.method = "output-error";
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
      // forward cumulative slope within [1/ratio, ratio] x ws_0 (FitOptions::dead_zone_slope_ratio)
      lb[n + j - 1] = m.dz_weights[0] / o.dead_zone_slope_ratio;
      ub[n + j - 1] = m.dz_weights[0] * o.dead_zone_slope_ratio;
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
  if (!ok)
    throw FitError(FitError::Kind::result, "output-error refinement: the solver failed: " + fail + " [" + m.report.solver + "]",
                   "solver");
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
  detail::finish(out, recs);
  if (o.constraints != Constraints::none) detail::require_invertible(out, "output-error fit");
  if (o.progress) o.progress(1.0);
  return out;
}

}  // namespace pihyst::identify
