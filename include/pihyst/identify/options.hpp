#pragma once
// What an identification fits: the threshold layout, the normalisation, the constraints
// and the solver settings, and their check (every fit makes it first).
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <vector>

#include "pihyst/text/error_text.hpp"
#include "pihyst/identify/fit_error.hpp"
#include "pihyst/identify/records.hpp"
#include "pihyst/creep.hpp"
#include "pihyst/model.hpp"
#include "pihyst/text/number_text.hpp"

namespace pihyst::identify {

enum class Constraints {
  none,           // unconstrained: ill-conditioned plants keep their negative slopes
  kuhnen,         // eq (10)-(11): w_0 >= eps, w_k >= 0 (sufficient for invertibility)
  invertibility,  // only what the inverse needs: S_k = sum_{j<=k} w_j >= eps
};
// In both constrained modes the dead zone's cumulative slopes stay in [1e-3, 1e3] times
// its first one, forward and inverse (they are reciprocal): the dead zone is invertible.

// Creep regressors (math.md §8) in eq (6)'s equation error: the fit stays linear in the
// creep weights. Empty thresholds: no creep.
struct CreepFitOptions {
  std::vector<double> thresholds;      // r_j (V): 0 <= r_0 < r_1 < ... (default: the plays')
  std::vector<double> time_constants;  // tau_i (s), > 0
  bool averaged = false;               // Kuhnen's form: one weight per threshold, the tau averaged
  // Tikhonov weight on the creep weights in the column-scaled regression (each creep
  // column scaled to unit norm): many tau regressors are nearly collinear.
  double ridge = 1e-4;
  // Where the creep weights come from (math.md §8.5): the joint eq (6) fit with H, or the
  // records' holds alone (creep_holds.hpp), with H fitted after them.
  enum class Source { joint, holds } source = Source::joint;
  double hold_settle_s = 0.01;  // a hold's first 10 ms are the actuator's transient, not creep
  double hold_min_s = 0.1;      // and at least this much must remain
  double hold_tolerance = std::numeric_limits<double>::quiet_NaN();  // V; NaN: 1e-6 of the input range
  bool enabled() const { return !thresholds.empty(); }
};

struct FitOptions {
  std::vector<double> play_thresholds;       // r: r_0 = 0 < r_1 < ... (volts)
  std::vector<double> dz_output_thresholds;  // d' (µm): d'_0 = 0 < d'_1 < ... ; size M
  double dead_zone_first_weight = 1.0;       // the normalisation: forward ws_0
  Constraints constraints = Constraints::invertibility;  // constrained / output-error fits
  // Constrained / output-error fits (constraints not none): each cumulative dead-zone slope
  // (forward ws_0 + ... + ws_j) within [1/ratio, ratio] x ws_0. The dead zone bends the
  // loop; a slope near 0 (a flat plateau, then a jump: a relay) fits a record's noise and
  // validates worse than a straight line, and its inverse needs a gain of 1/slope.
  double dead_zone_slope_ratio = 10.0;
  double epsilon = std::numeric_limits<double>::quiet_NaN();  // NaN: 1e-3 max|S_k| of the LS fit
  double rank_tolerance = 1e-10;  // sigma_min / sigma_max of the column-scaled regression
  bool free_thresholds = false;   // output error: also fit r_1.. and d_1.. (kept increasing)
  int max_evaluations = 3000;     // NLopt
  RateSignal rate_signal = RateSignal::output;  // rate fits: velocity of z (default) or of x
  double input_min = 0.0, input_max = 10.0;
  std::function<void(double)> progress;  // called with the fraction done (0..1), may be empty
  CreepFitOptions creep{};  // ls, constrained, rate: creep regressors (constrained: weights >= 0)
};

namespace detail {

// The layout by the model's own validation (model.hpp: thresholds start at 0 and
// increase, finite input range), and the normalisation. Throws FitError (options) with
// the core Error's field, index and value.
inline void check_options(const FitOptions& o) {
  ModelParams<double> p;
  p.play_thresholds = o.play_thresholds;
  p.play_weights = o.play_thresholds;  // only the thresholds are checked here
  p.dz_thresholds = o.dz_output_thresholds;
  p.dz_weights = o.dz_output_thresholds;
  p.input_min = o.input_min;
  p.input_max = o.input_max;
  if (Error e = validate_model(p)) throw FitError(FitError::Kind::options, "layout: " + text::to_string(e), e.field, e.index, e.value);
  if (o.creep.enabled()) {
    CreepParams<double> c;
    c.thresholds = o.creep.thresholds;
    c.time_constants = o.creep.time_constants;
    c.weights = o.creep.thresholds;  // only the layout is checked here
    c.sample_period = 1.0;
    if (Error e = validate_creep(c)) throw FitError(FitError::Kind::options, "creep layout: " + text::to_string(e), e.field, e.index, e.value);
    if (!(std::isfinite(o.creep.ridge) && o.creep.ridge >= 0))
      throw FitError(FitError::Kind::options, "creep.ridge must be finite and >= 0 (got " + text::number_text(o.creep.ridge) + ")",
                     "creep.ridge", no_index, o.creep.ridge);
    const auto nonneg = [](double v) { return std::isfinite(v) && v >= 0; };
    if (!nonneg(o.creep.hold_settle_s))
      throw FitError(FitError::Kind::options,
                     "creep.hold_settle_s must be finite and >= 0 (got " + text::number_text(o.creep.hold_settle_s) + ")",
                     "creep.hold_settle_s", no_index, o.creep.hold_settle_s);
    if (!(nonneg(o.creep.hold_min_s) && o.creep.hold_min_s > 0))
      throw FitError(FitError::Kind::options,
                     "creep.hold_min_s must be finite and > 0 (got " + text::number_text(o.creep.hold_min_s) + ")",
                     "creep.hold_min_s", no_index, o.creep.hold_min_s);
    if (!(std::isnan(o.creep.hold_tolerance) || nonneg(o.creep.hold_tolerance)))
      throw FitError(FitError::Kind::options,
                     "creep.hold_tolerance must be finite and >= 0 (got " + text::number_text(o.creep.hold_tolerance) + ")",
                     "creep.hold_tolerance", no_index, o.creep.hold_tolerance);
  }
  if (!(std::isfinite(o.dead_zone_first_weight) && o.dead_zone_first_weight > 0))
    throw FitError(FitError::Kind::options,
                   "normalisation: dead_zone_first_weight must be finite and > 0 (got " +
                       text::number_text(o.dead_zone_first_weight) + ")",
                   "dead_zone_first_weight", no_index, o.dead_zone_first_weight);
}

// The constraints' epsilon: FitOptions::epsilon, or 1e-3 max|S_k| of the weights w.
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
}  // namespace pihyst::identify
