#pragma once
// The rate estimate of rate-dependent models (math.md §5): |d/dt| of a sampled signal by
// a backward difference, then a first-order low-pass. The one home of the rate filter:
// the compensator, the rate-dependent model and the simulated plant all call it.
#include <cmath>
#include <cstdint>
#include <limits>

#include "pihyst/error.hpp"

namespace pihyst {

// Where the rate v comes from.
enum class RateSource : std::uint8_t {
  desired_output,  // |dz_desired/dt| (µm/s), finite difference of the set-points (default)
  input,           // |dx/dt| (V/s) of the applied input; the compensator uses the previous samples.
                   // This closes an algebraic loop (x depends on the rate, the rate on the last
                   // x differences, gain ~ |dx/dv| / T): unfiltered it is unstable at high sample
                   // rates; use a time_constant far above the sample period, or another source.

  external,        // given by the caller every sample (e.g. a trajectory planner's velocity)
};

constexpr const char* rate_source_name(RateSource s) noexcept {
  return s == RateSource::desired_output ? "desired_output" : s == RateSource::input ? "input" : "external";
}

template <class T>
struct RateOptions {
  RateSource source = RateSource::desired_output;
  T sample_period = T(1e-4);  // s, the finite-difference step
  T time_constant = T(0);     // s, first-order low-pass on |rate|; 0 = no filter
  T initial_rate = T(0);      // the estimate until two samples exist (and the filter's start)
  // The rate law's range (math.md §5.7): beyond it the law's weights are those at max_rate
  // (rate_in_law_range, weight_law.hpp). Infinity: the law unbounded. Not the estimator's:
  // the estimate itself is never clamped, only what the law is evaluated at.
  T max_rate = std::numeric_limits<T>::infinity();
};

template <class T>
[[nodiscard]] Error validate_rate_options(const RateOptions<T>& o) noexcept {
  if (!(std::isfinite(o.sample_period) && o.sample_period > T(0)))
    return make_error(Errc::bad_constant, "rate.sample_period", no_index, static_cast<double>(o.sample_period));
  if (!(std::isfinite(o.time_constant) && o.time_constant >= T(0)))
    return make_error(Errc::bad_constant, "rate.time_constant", no_index, static_cast<double>(o.time_constant));
  if (!(std::isfinite(o.initial_rate) && o.initial_rate >= T(0)))
    return make_error(Errc::bad_constant, "rate.initial_rate", no_index, static_cast<double>(o.initial_rate));
  if (!(o.max_rate > T(0)))  // +inf allowed (unbounded); NaN, 0 and negatives refused
    return make_error(Errc::bad_constant, "rate.max_rate", no_index, static_cast<double>(o.max_rate));
  return {};
}

// |d/dt| of a sampled signal: backward difference over one sample period, then the
// first-order filter v += a (|raw| - v), a = 1 - exp(-T / tau) (a = 1 without filter).
template <class T>
class RateEstimator {
 public:
  [[nodiscard]] Error configure(const RateOptions<T>& o) noexcept {
    if (Error e = validate_rate_options(o)) return e;
    dt_ = o.sample_period;
    alpha_ = o.time_constant > T(0) ? T(1) - std::exp(-o.sample_period / o.time_constant) : T(1);
    initial_ = o.initial_rate;
    reset();
    return {};
  }
  void reset() noexcept {
    have_prev_ = false;
    prev_ = T(0);
    rate_ = initial_;
  }
  // Starts from a known previous value (a plant's output at power-up): the first update
  // then already differences against it instead of only priming.
  void reset(T previous) noexcept {
    reset();
    have_prev_ = true;
    prev_ = previous;
  }
  // One sample of the signal; returns the new estimate. The first sample only primes it
  // (unless reset(previous) gave the value before it).
  T update(T value) noexcept {
    if (!have_prev_) {
      have_prev_ = true;
      prev_ = value;
      return rate_;
    }
    const T raw = std::fabs(value - prev_) / dt_;
    prev_ = value;
    rate_ += alpha_ * (raw - rate_);
    return rate_;
  }
  T rate() const noexcept { return rate_; }
  T filter_gain() const noexcept { return alpha_; }

 private:
  T dt_ = T(1);
  T alpha_ = T(1);
  T initial_ = T(0);
  T prev_ = T(0);
  T rate_ = T(0);
  bool have_prev_ = false;
};


}  // namespace pihyst
