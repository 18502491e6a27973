#pragma once
// Rate-dependent fits: the affine weight law of math.md §5, w_k(v) = alpha_k + beta_k v
// (weight_law.hpp), from records taken at several velocities (e.g. triangle waves, the
// weights constant within each record). One equation-error regression, eq (6), with the
// unknowns alpha_k, beta_k and a shared inverse dead zone: equivalent to fitting
// rate-independent weights per velocity and regressing each weight on the velocity when
// the dead zone is the same.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include "pihyst/identify/equation_error.hpp"
#include "pihyst/identify/fit_error.hpp"
#include "pihyst/identify/fitted_model.hpp"
#include "pihyst/identify/options.hpp"
#include "pihyst/identify/records.hpp"
#include "pihyst/text/number_text.hpp"

namespace pihyst::identify {

// Each record's velocity is Record::velocity, or estimated by record_velocity from its
// time column t and the signal o.rate_signal (z or x). Throws FitError.
inline FittedModel fit_rate(std::vector<Record> recs, const FitOptions& o) {
  detail::check_options(o);
  detail::check_records(recs, o.input_min, o.input_max, 2 * o.play_thresholds.size() + o.dz_output_thresholds.size() - 1);
  std::vector<double> velocities;
  for (std::size_t i = 0; i < recs.size(); ++i) {
    Record& r = recs[i];
    if (!std::isfinite(r.velocity)) r.velocity = record_velocity(r, o.rate_signal);
    if (!std::isfinite(r.velocity) || r.velocity < 0)
      throw FitError(FitError::Kind::data,
                     r.source + ": the record's velocity is unknown (" + text::number_text(r.velocity) +
                         "; give Record::velocity or the time column t)",
                     "velocity", i, r.velocity);
    velocities.push_back(r.velocity);
  }
  const auto [lo, hi] = std::minmax_element(velocities.begin(), velocities.end());
  if (recs.size() < 2 || !(*hi > *lo * (1 + 1e-9) + 1e-300))
    throw FitError(FitError::Kind::data,
                   "a rate fit needs records at two or more different velocities (three or more recommended)", "velocity",
                   no_index, *hi);
  return detail::fit_equation_error(recs, o, velocities, "rate");
}

}  // namespace pihyst::identify
