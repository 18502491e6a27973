#pragma once
// Configuration errors of the core library. No exceptions and no strings, so the
// core links into -fno-exceptions firmware; error_text.hpp formats them for tools.
#include <cstddef>
#include <cstdint>
#include <limits>

namespace pihyst {

enum class Errc : std::uint8_t {
  ok,
  empty,
  size_mismatch,
  not_finite,
  first_threshold_not_zero,
  thresholds_not_increasing,
  bad_input_range,
  dead_zone_not_invertible,
  not_well_conditioned,
  unsupported_sign_pattern,
  bad_constant,
  bad_tolerance,
  bad_major_loop,
  nonzero_initial_state,
  initial_state_not_reachable,
  unsupported_method,
  needs_rate_law,
  over_capacity,
  overflows,
  bad_gain,
  not_below_nyquist,
  out_of_range,
  negative_threshold,
  bad_time_constant,
  bad_sample_period,
  unstable_rate_feedback,
  singular_matrix,
  ill_conditioned_matrix,
};

inline constexpr std::size_t no_index = std::numeric_limits<std::size_t>::max();

struct Error {
  Errc code = Errc::ok;
  const char* field = "";      // e.g. "play.thresholds"
  std::size_t index = no_index;  // element of the field, or no_index
  double value = 0.0;          // the offending value
  // What the field accepts, where describe(code) cannot say it (e.g. "in (0, 2]"); a
  // string literal (no allocation), or nullptr.
  const char* expected = nullptr;
  // The axis of a multi-axis configuration the field belongs to (coupled_compensator.hpp),
  // or no_index.
  std::size_t axis = no_index;
  constexpr explicit operator bool() const noexcept { return code != Errc::ok; }
};

constexpr Error make_error(Errc code, const char* field, std::size_t index = no_index,
                           double value = 0.0, const char* expected = nullptr) noexcept {
  return Error{code, field, index, value, expected, no_index};
}

constexpr const char* describe(Errc code) noexcept {
  switch (code) {
    case Errc::ok: return "ok";
    case Errc::empty: return "must not be empty";
    case Errc::size_mismatch: return "has the wrong number of elements";
    case Errc::not_finite: return "must be a finite number";
    case Errc::first_threshold_not_zero: return "the first threshold must be 0";
    case Errc::thresholds_not_increasing: return "thresholds must be strictly increasing";
    case Errc::bad_input_range: return "input range needs finite min < max";
    case Errc::dead_zone_not_invertible:
      return "dead-zone cumulative weight sum must be > 0 for the inverse to exist";
    case Errc::not_well_conditioned:
      return "classical inverse (eq 9) needs every cumulative play weight sum S_k clearly positive "
             "(S_k > zero_tolerance x max |S_k|; use the singularity-free method)";
    case Errc::unsupported_sign_pattern:
      return "sign pattern of S not supported: Table I needs negative S_k, then zero S_k, "
             "then only positive S_k (one max and one min turning point)";
    case Errc::bad_constant: return "the constant c must be finite and > 0";
    case Errc::bad_tolerance: return "tolerance must be finite, >= 0 and < 1";
    case Errc::bad_major_loop:
      return "major loop [bottom, top] must lie in the input range with top - bottom >= "
             "2 x2 (the loop must contain the overshoot regions)";
    case Errc::nonzero_initial_state:
      return "Table I starts from the virgin state: play initial states must be 0";
    case Errc::initial_state_not_reachable:
      return "initial play states must be reachable: |y0_k - y0_(k-1)| <= r_k - r_(k-1), "
             "otherwise eq (9) does not invert the model";
    case Errc::unstable_rate_feedback:
      return "the rate estimate feeds back through the model's own output (rate.source = desired_output) with a "
             "loop gain G >= 1 and too fast a filter: a forward simulation can diverge (math.md §5.5; raise "
             "rate.time_constant)";
    case Errc::unsupported_method:
      return "method not available here: the rate-dependent compensator supports classical and "
             "singularity-free (the preview needs a rate-independent model, math.md §4)";
    case Errc::overflows:
      return "too large: the model's sums, eq (9) or its outputs (and their squares) would overflow the number type";
    case Errc::over_capacity: return "more elements than the capacity this type was compiled for";
    case Errc::negative_threshold: return "must be >= 0";
    case Errc::bad_time_constant: return "time constants must be finite and > 0 (s)";
    case Errc::bad_sample_period:
      return "the sample period must be finite and > 0 (s; creep's coefficients 1 - exp(-T/tau) need it)";
    case Errc::needs_rate_law:
      return "the model has rate slopes but the compensator was built for a constant weight law "
             "(use a rate-dependent law)";
    case Errc::bad_gain: return "a gain must be a finite number >= 0";
    case Errc::not_below_nyquist:
      return "a filter frequency must be > 0 and below the Nyquist frequency (half the sample rate)";
    case Errc::out_of_range: return "outside the range this parameter accepts (see its documentation)";
    case Errc::singular_matrix:
      return "the coupling matrix is singular (condition number, 2-norm, at least 1/(64 eps) of the number type): "
             "the axes cannot be decoupled (math.md §9.3)";
    case Errc::ill_conditioned_matrix:
      return "the coupling matrix's condition number (2-norm, sigma_max/sigma_min) is above the bound 1e6: "
             "decoupling would amplify set-point noise and round-off by as much (math.md §9.3)";
  }
  return "unknown error";
}

}  // namespace pihyst
