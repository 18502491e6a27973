#pragma once
// The linear dynamics between the hysteresis and the sensor (math.md §7.4): a second-order
// resonance (natural frequency f0, damping ratio zeta) driven by the quasi-static
// displacement through a zero-order hold, and a delay of d whole samples,
//   e_k = y_(k-1) - s_k,  [y_k - s_k; y'_k] = Phi(f0, zeta, T) [e_k; y'_(k-1)],  z_k = y_(k-d),
// s the identified static model's output for the records' inputs, z the measured
// displacement, Phi = exp(A T), A = [0 1; -w0^2 -2 zeta w0] (the simulated plant's
// transition, sim_plant.hpp). Fitted by least squares on z - y: a grid over (f0, zeta, d),
// then NLopt's BOBYQA on (ln f0, zeta) at the best d. Off-line: allocates, throws FitError.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <nlopt.hpp>
#include <unsupported/Eigen/MatrixFunctions>

#include "pihyst/identify/fit_error.hpp"
#include "pihyst/text/number_text.hpp"

namespace pihyst::identify {

// One record: the static model's output s (its coordinates) and the measured z for the
// same samples; the error counts from fit_from on.
struct DynamicsRecord {
  std::string source;
  std::vector<double> z_static, z;
  std::size_t fit_from = 0;
};

struct DynamicsOptions {
  double sample_period = 1e-4;         // s, the records' (uniform) step
  std::size_t max_delay_samples = 8;   // d in [0, max]
  double min_frequency_hz = 20.0;      // the search's lowest f0; the highest is Nyquist
  // The records excite the resonance when the fit determines f0 to this relative standard
  // error (from the curvature of the squared error) and the dynamics move the output by
  // more than min_dynamic_to_residual times the fit's residual.
  double max_relative_se = 0.05;
  double min_dynamic_to_residual = 1.0;
  int max_evaluations = 400;
};

struct DynamicsFit {
  double natural_frequency_hz = 0, damping_ratio = 0;
  std::size_t delay_samples = 0;
  double delay_s = 0;
  double natural_frequency_se_hz = 0, damping_ratio_se = 0;  // standard errors (curvature)
  double rms_residual_um = 0;  // z - the fitted model
  double rms_static_um = 0;    // z - s delayed by d (the static model alone)
  double rms_dynamic_um = 0;   // the fitted model - s delayed by d: what the resonance does
  std::size_t samples = 0;
  int evaluations = 0;
};

namespace detail {

// Phi = exp(A T) of the resonance (math.md §7.4), row-major.
inline Eigen::Matrix2d resonance_transition(double f0_hz, double zeta, double period_s) {
  const double w = 2 * 3.14159265358979323846 * f0_hz;
  Eigen::Matrix2d a;
  a << 0.0, 1.0, -w * w, -2 * zeta * w;
  return (a * period_s).exp();
}

}  // namespace detail

// y of math.md §7.4 for a static output s (before the delay), from rest at s_0.
inline std::vector<double> resonance_response(const std::vector<double>& s, double f0_hz, double zeta, double period_s) {
  const Eigen::Matrix2d phi = detail::resonance_transition(f0_hz, zeta, period_s);
  std::vector<double> y(s.size());
  double prev = s.empty() ? 0.0 : s[0], vel = 0.0;
  for (std::size_t k = 0; k < s.size(); ++k) {
    const double e = prev - s[k];
    const double e1 = phi(0, 0) * e + phi(0, 1) * vel;
    vel = phi(1, 0) * e + phi(1, 1) * vel;
    prev = s[k] + e1;
    y[k] = prev;
  }
  return y;
}

// Fits f0, zeta and d (math.md §7.4). Refuses (FitError, data) records too short or not
// finite, records too slow to excite the resonance (with the numbers), and a resonance at
// or above Nyquist (the fit runs to the search's upper end).
inline DynamicsFit fit_dynamics(const std::vector<DynamicsRecord>& recs, const DynamicsOptions& o) {
  using text::number_text;
  if (!(std::isfinite(o.sample_period) && o.sample_period > 0))
    throw FitError(FitError::Kind::options, "dynamics: the sample period must be a finite number > 0 (s)", "sample_period",
                   no_index, o.sample_period);
  const double nyquist = 0.5 / o.sample_period;
  if (!(std::isfinite(o.min_frequency_hz) && o.min_frequency_hz > 0 && o.min_frequency_hz < 0.5 * nyquist))
    throw FitError(FitError::Kind::options, "dynamics: the lowest frequency searched must be in (0, Nyquist / 2)",
                   "min_frequency_hz", no_index, o.min_frequency_hz);
  std::size_t n = 0;
  for (std::size_t r = 0; r < recs.size(); ++r) {
    const DynamicsRecord& d = recs[r];
    if (d.z.size() != d.z_static.size())
      throw FitError(FitError::Kind::data, d.source + ": the static output and z differ in length", "z", r);
    for (std::size_t k = 0; k < d.z.size(); ++k)
      if (!std::isfinite(d.z[k]) || !std::isfinite(d.z_static[k]))
        throw FitError(FitError::Kind::data, d.source + ": a non-finite value at sample " + std::to_string(k), "z", k, d.z[k]);
    const std::size_t from = std::max(d.fit_from, o.max_delay_samples);
    if (d.z.size() > from) n += d.z.size() - from;
  }
  if (n < 100)
    throw FitError(FitError::Kind::data,
                   "dynamics: " + std::to_string(n) + " samples to fit (after each record's start and the longest delay); "
                   "at least 100 needed",
                   "samples", no_index, static_cast<double>(n));

  int evals = 0;
  // squared error of every delay for one (f0, zeta): y once, each d compares z_k with y_(k-d)
  auto sse_all = [&](double f0, double zeta, std::vector<double>& out) {
    ++evals;
    out.assign(o.max_delay_samples + 1, 0.0);
    for (const DynamicsRecord& d : recs) {
      const std::vector<double> y = resonance_response(d.z_static, f0, zeta, o.sample_period);
      const std::size_t from = std::max(d.fit_from, o.max_delay_samples);
      for (std::size_t k = from; k < d.z.size(); ++k)
        for (std::size_t j = 0; j <= o.max_delay_samples; ++j) {
          const double e = d.z[k] - y[k - j];
          out[j] += e * e;
        }
    }
  };
  auto sse_at = [&](double f0, double zeta, std::size_t delay) {
    ++evals;
    double s = 0;
    for (const DynamicsRecord& d : recs) {
      const std::vector<double> y = resonance_response(d.z_static, f0, zeta, o.sample_period);
      const std::size_t from = std::max(d.fit_from, o.max_delay_samples);
      for (std::size_t k = from; k < d.z.size(); ++k) {
        const double e = d.z[k] - y[k - delay];
        s += e * e;
      }
    }
    return s;
  };

  // 1. the grid
  const double f_hi = 0.999 * nyquist, lf_lo = std::log(o.min_frequency_hz), lf_hi = std::log(f_hi);
  const double zetas[] = {0.01, 0.02, 0.05, 0.1, 0.2, 0.4, 0.7, 1.0, 1.5};
  const int nf = 48;
  double best = std::numeric_limits<double>::infinity(), best_lf = lf_hi, best_z = 0.1;
  std::size_t best_d = 0;
  std::vector<double> s;
  for (int i = 0; i < nf; ++i) {
    const double lf = lf_lo + (lf_hi - lf_lo) * i / (nf - 1);
    for (double z : zetas) {
      sse_all(std::exp(lf), z, s);
      for (std::size_t j = 0; j < s.size(); ++j)
        if (s[j] < best) {
          best = s[j];
          best_lf = lf;
          best_z = z;
          best_d = j;
        }
    }
  }
  // 2. refine (ln f0, zeta) at the best delay and its neighbours
  const double z_lo = 0.002, z_hi = 2.0;
  DynamicsFit fit;
  double best_refined = std::numeric_limits<double>::infinity();
  for (std::size_t d = best_d > 0 ? best_d - 1 : 0; d <= std::min(best_d + 1, o.max_delay_samples); ++d) {
    nlopt::opt opt(nlopt::LN_BOBYQA, 2);
    opt.set_lower_bounds({lf_lo, z_lo});
    opt.set_upper_bounds({lf_hi, z_hi});
    opt.set_xtol_rel(1e-8);
    opt.set_maxeval(o.max_evaluations);
    struct Ctx {
      decltype(sse_at)* f;
      std::size_t d;
    } ctx{&sse_at, d};
    opt.set_min_objective(
        [](const std::vector<double>& x, std::vector<double>&, void* data) {
          auto* c = static_cast<Ctx*>(data);
          return (*c->f)(std::exp(x[0]), x[1], c->d);
        },
        &ctx);
    std::vector<double> x{best_lf, std::clamp(best_z, z_lo, z_hi)};
    double v = 0;
    try {
      (void)opt.optimize(x, v);
    } catch (const nlopt::roundoff_limited&) {
      v = sse_at(std::exp(x[0]), x[1], d);
    } catch (const std::exception& e) {
      throw FitError(FitError::Kind::result, std::string("dynamics: the solver failed: ") + e.what(), "solver");
    }
    if (v < best_refined) {
      best_refined = v;
      fit.natural_frequency_hz = std::exp(x[0]);
      fit.damping_ratio = x[1];
      fit.delay_samples = d;
    }
  }
  fit.delay_s = static_cast<double>(fit.delay_samples) * o.sample_period;
  fit.samples = n;

  // 3. what the fit explains: residual, the static model alone, the resonance's share
  double ss_res = 0, ss_static = 0, ss_dyn = 0;
  for (const DynamicsRecord& d : recs) {
    const std::vector<double> y = resonance_response(d.z_static, fit.natural_frequency_hz, fit.damping_ratio, o.sample_period);
    const std::size_t from = std::max(d.fit_from, o.max_delay_samples);
    for (std::size_t k = from; k < d.z.size(); ++k) {
      const std::size_t j = k - fit.delay_samples;
      ss_res += (d.z[k] - y[j]) * (d.z[k] - y[j]);
      ss_static += (d.z[k] - d.z_static[j]) * (d.z[k] - d.z_static[j]);
      ss_dyn += (y[j] - d.z_static[j]) * (y[j] - d.z_static[j]);
    }
  }
  const double nn = static_cast<double>(n);
  fit.rms_residual_um = std::sqrt(ss_res / nn);
  fit.rms_static_um = std::sqrt(ss_static / nn);
  fit.rms_dynamic_um = std::sqrt(ss_dyn / nn);

  // 4. standard errors from the curvature of the squared error in (ln f0, zeta):
  // cov = 2 sigma^2 H^-1, sigma^2 = SSE / (n - 3)
  const double lf = std::log(fit.natural_frequency_hz), zt = fit.damping_ratio;
  const std::size_t d = fit.delay_samples;
  const double h0 = 1e-3, h1 = std::max(1e-4, 1e-2 * zt);
  auto F = [&](double a, double b) { return sse_at(std::exp(a), std::clamp(b, 1e-6, 10.0), d); };
  const double f00 = best_refined;
  const double fpp = F(lf + h0, zt), fmm = F(lf - h0, zt), gpp = F(lf, zt + h1), gmm = F(lf, zt - h1);
  const double fp_g = F(lf + h0, zt + h1), fp_gm = F(lf + h0, zt - h1), fm_g = F(lf - h0, zt + h1), fm_gm = F(lf - h0, zt - h1);
  Eigen::Matrix2d hess;
  hess(0, 0) = (fpp - 2 * f00 + fmm) / (h0 * h0);
  hess(1, 1) = (gpp - 2 * f00 + gmm) / (h1 * h1);
  hess(0, 1) = hess(1, 0) = (fp_g - fp_gm - fm_g + fm_gm) / (4 * h0 * h1);
  const double sigma2 = ss_res / std::max(1.0, nn - 3);
  const Eigen::Matrix2d cov = 2 * sigma2 * hess.inverse();
  const double rel_se_f = cov(0, 0) > 0 && std::isfinite(cov(0, 0)) ? std::sqrt(cov(0, 0)) : std::numeric_limits<double>::infinity();
  fit.natural_frequency_se_hz = rel_se_f * fit.natural_frequency_hz;
  fit.damping_ratio_se = cov(1, 1) > 0 && std::isfinite(cov(1, 1)) ? std::sqrt(cov(1, 1)) : std::numeric_limits<double>::infinity();
  fit.evaluations = evals;

  // 5. refusals: records that do not excite a resonance first (a fit on slow records also
  // runs to Nyquist: a delay explains them), then a resonance at Nyquist
  const bool at_nyquist = fit.natural_frequency_hz >= 0.99 * f_hi;
  const bool excited = rel_se_f <= o.max_relative_se && fit.rms_dynamic_um > o.min_dynamic_to_residual * fit.rms_residual_um;
  if (!excited)
    throw FitError(FitError::Kind::data,
                   "dynamics: the records are too slow to excite the resonance: the fitted resonance (" +
                       number_text(fit.natural_frequency_hz) + " Hz, zeta " + number_text(fit.damping_ratio) +
                       (at_nyquist ? ", at the search's end, Nyquist" : "") + ") moves the output by " +
                       number_text(fit.rms_dynamic_um) + " um rms against the fit's residual " +
                       number_text(fit.rms_residual_um) + " um, and its frequency is known only to " +
                       number_text(100 * rel_se_f) + " % (at most " + number_text(100 * o.max_relative_se) +
                       " % needed); record motion with content near the resonance (steps or a chirp)",
                   "excitation", no_index, rel_se_f);
  if (at_nyquist)
    throw FitError(FitError::Kind::data,
                   "dynamics: the fitted resonance (" + number_text(fit.natural_frequency_hz) + " Hz) is at Nyquist (" +
                       number_text(nyquist) + " Hz at a sample period of " + number_text(o.sample_period) +
                       " s): a resonance at or above Nyquist cannot be identified or learnt from these samples; "
                       "record at a higher rate",
                   "natural_frequency_hz", no_index, fit.natural_frequency_hz);
  return fit;
}

}  // namespace pihyst::identify
