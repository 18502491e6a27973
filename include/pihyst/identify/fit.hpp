#pragma once
// Identification of Gamma = dead zone o PI (and its rate-dependent form) from measured
// records: one include for all of it, and the choice of method by name. Not real-time:
// allocates, and every failure is a FitError (fit_error.hpp).
//   records.hpp         Record (t, x, z), its checks and messages, record_velocity
//   options.hpp         FitOptions (layout, normalisation, constraints) and their check
//   fitted_model.hpp    FittedModel, FitReport, predict (the forward model of a fit)
//   equation_error.hpp  eq (6), Kuhnen: unconstrained least squares
//   creep_holds.hpp     the creep weights from the records' holds (--creep-source holds)
//   constrained.hpp     eq (6) under eq (10)-(11) or invertibility bounds
//   output_error.hpp    the displacement error itself, from the equation-error solution
//   rate.hpp            the affine rate law (math.md §5) from records at several velocities
//   layout.hpp          where the thresholds go; least_squares.hpp, the solvers
#include <vector>

#include "pihyst/identify/constrained.hpp"
#include "pihyst/identify/equation_error.hpp"
#include "pihyst/identify/fit_error.hpp"
#include "pihyst/identify/fitted_model.hpp"
#include "pihyst/identify/layout.hpp"
#include "pihyst/identify/options.hpp"
#include "pihyst/identify/output_error.hpp"
#include "pihyst/identify/rate.hpp"
#include "pihyst/identify/records.hpp"

namespace pihyst::identify {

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

// Throws FitError.
inline FittedModel fit(FitMethod method, const std::vector<Record>& recs, const FitOptions& o) {
  switch (method) {
    case FitMethod::equation_error: return fit_equation_error(recs, o);
    case FitMethod::constrained: return fit_constrained(recs, o);
    case FitMethod::output_error: return fit_output_error(recs, o);
    case FitMethod::rate: return fit_rate(recs, o);
  }
  return {};
}

}  // namespace pihyst::identify
