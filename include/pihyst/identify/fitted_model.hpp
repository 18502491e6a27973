#pragma once
// What a fit returns: the fitted model, its report, the forward model it predicts with,
// and the checks and figures every fit ends with (finish).
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "pihyst/classical_inverse.hpp"
#include "pihyst/conditioning.hpp"
#include "pihyst/text/error_text.hpp"
#include "pihyst/identify/fit_error.hpp"
#include "pihyst/identify/records.hpp"
#include "pihyst/text/number_text.hpp"
#include "pihyst/owned_model.hpp"
#include "pihyst/rate_model.hpp"

namespace pihyst::identify {

struct FitReport {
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
  std::vector<std::string> warnings;  // e.g. a creep time constant longer than every record
  // creep fits: where the creep weights came from (math.md §8.5), "holds" or "joint", and
  // the holds the records have (count, usable seconds)
  std::string creep_source;
  std::size_t creep_holds = 0;
  double creep_hold_seconds = 0;
};

// The fitted parameters (OwnedModel: play, forward dead zone on the y axis, input range;
// play_initial stays empty: fits start from the virgin state) and what the fit adds.
struct FittedModel : OwnedModel<double> {
  std::vector<double> rate_slopes;                                // empty unless rate fit
  std::vector<double> dz_inverse_thresholds, dz_inverse_weights;  // d', ws' (z axis)
  FitReport report;
};

// z predicted by a fitted model on a record's input (from the virgin state): the forward
// model Gamma_v of math.md §5 (rate_model.hpp) at the record's velocity, which for a
// rate-independent fit (no slopes) is eq (5). Throws FitError (result) if the model is
// not a valid model.
inline std::vector<double> predict(const FittedModel& m, const Record& rec) {
  RateModelParams<double> p;
  p.model = m.params();
  p.rate_slopes = m.rate_slopes;
  p.rate.source = RateSource::external;
  if (m.has_creep()) p.creep = m.creep_params(detail::record_period(rec));  // at rest at the first input
  RateDependentPiModel<double> gamma;
  if (Error e = gamma.configure(p))
    throw FitError(FitError::Kind::result, "the fitted model is not a valid model: " + text::to_string(e), e.field, e.index,
                   e.value);
  const double v = std::isfinite(rec.velocity) ? rec.velocity : 0.0;
  std::vector<double> z(rec.x.size());
  for (std::size_t i = 0; i < rec.x.size(); ++i) z[i] = gamma.step(rec.x[i], v);
  return z;
}

namespace detail {

inline std::string sign_string(const Conditioning<double>& c) {
  std::string s;
  for (auto v : c.sign) s += v == SlopeSign::negative ? '-' : v == SlopeSign::zero ? '0' : '+';
  return s;
}

// Every fit ends here: the forward dead zone from ws' (eq (9), when not fitted
// directly), the conditioning, the sign-change velocity of a rate law, and the
// displacement error of the model simulated on the records. Throws FitError (result)
// when the result is not a usable model.
inline void finish(FittedModel& m, const std::vector<Record>& recs) {
  FitReport& rep = m.report;
  const std::size_t mz = m.dz_inverse_weights.size();
  double s = 0;
  for (std::size_t j = 0; j < mz; ++j) {
    s += m.dz_inverse_weights[j];
    if (!(s > 0))
      throw FitError(FitError::Kind::result,
                     "the fitted inverse dead zone is not invertible: cumulative weight " + std::to_string(j) + " = " +
                         text::number_text(s) + " <= 0 (use fewer dead zones, or a constrained fit)",
                     "dz_inverse_weights", j, s);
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
    // S_k(v) = S_k(0) + v sum_{j<=k} beta_j (the affine law, math.md §5, summed) is 0 at -a / b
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
    for (std::size_t i = r.fit_from; i < z.size(); ++i) {
      if (!r.counts(i)) continue;
      const double e = z[i] - r.z[i];
      se += e * e;
      me = std::max(me, std::fabs(e));
      ++n;
    }
  }
  rep.rms_error = std::sqrt(se / static_cast<double>(std::max<std::size_t>(n, 1)));
  rep.max_error = me;
  if (!std::isfinite(rep.rms_error))
    throw FitError(FitError::Kind::result, "the fitted model predicts non-finite displacements", "rms_error", no_index,
                   rep.rms_error);
}

// The promise of the constrained fits: the classical inverse (eq 9) accepts the result.
inline void require_invertible(const FittedModel& m, const char* fit_name) {
  ClassicalInverse<double> inv;
  if (Error e = inv.configure(m.params()))
    throw FitError(FitError::Kind::result,
                   std::string(fit_name) + " produced a model the classical inverse refuses: " + text::to_string(e) + " [" +
                       m.report.solver + "]",
                   e.field, e.index, e.value);
}

}  // namespace detail
}  // namespace pihyst::identify
