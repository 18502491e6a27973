#pragma once
// How identification fails: every function in pihyst/identify throws FitError (and
// nothing else of its own), with the core Error's shape (error.hpp: field, index,
// value) plus the reason as text, since identification names records, lines and
// solvers, which the core's fixed reasons cannot. Identification is off-line (it
// allocates and throws); the real-time core keeps returning Error. The solvers of
// least_squares.hpp return their status (LsSolution, SolverOutcome) to the fits, which
// turn a failure into a FitError.
#include <cstddef>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

#include "pihyst/error.hpp"

namespace pihyst::identify {

class FitError : public std::runtime_error {
 public:
  enum class Kind {
    data,     // the records (not finite, outside the range, too few, rank-deficient excitation)
    options,  // the layout or an option (thresholds, normalisation, sizes)
    result,   // the solver failed, or what it found is not a usable model
  };
  // `what` is the whole sentence; field/index/value say the same for programs.
  FitError(Kind kind, const std::string& what, std::string field, std::size_t index = no_index,
           double value = std::numeric_limits<double>::quiet_NaN())
      : std::runtime_error(what), kind_(kind), field_(std::move(field)), index_(index), value_(value) {}

  Kind kind() const noexcept { return kind_; }
  // What is wrong: a record column ("x", "z", "t", "velocity"), an option
  // ("play_thresholds", "dz_output_thresholds", ...), "samples", "excitation" or "solver".
  const std::string& field() const noexcept { return field_; }
  std::size_t index() const noexcept { return index_; }  // sample, element or parameter; no_index
  double value() const noexcept { return value_; }       // the offending value; NaN if none

 private:
  Kind kind_;
  std::string field_;
  std::size_t index_;
  double value_;
};

}  // namespace pihyst::identify
