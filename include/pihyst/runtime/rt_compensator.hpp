#pragma once
// The compensator as the loop sees it: a fixed-size InverseCompensator<double, N, M>
// behind a small virtual interface, chosen at configuration from a compiled-in set of
// sizes (supported_sizes()). Other sizes are refused with an InputError naming them.
#include <cstddef>
#include <memory>
#include <string>

#include "pihyst/compensator.hpp"
#include "pihyst/io/model_file.hpp"

namespace pihyst::runtime {

class RtCompensator {
 public:
  virtual ~RtCompensator() = default;
  // z_target: the next extremum of the desired trajectory at or after this set-point
  // (Method::preview uses it; the others ignore it). The input also stays in [lo, hi]
  // (the loop's slew window), so the compensator's model follows the input applied.
  virtual StepResult<double> step(double z_desired, double z_target, double lo, double hi) noexcept = 0;
  virtual void reset() noexcept = 0;
  virtual std::size_t plays() const noexcept = 0;
  virtual std::size_t dead_zones() const noexcept = 0;
  virtual Method method() const noexcept = 0;
  virtual double input_min() const noexcept = 0;
  virtual double input_max() const noexcept = 0;
  virtual PreviewStatus preview_status() const noexcept = 0;
  // Rate-dependent models: the weights follow the rate, recomputed every sample.
  virtual bool rate_dependent() const noexcept { return false; }
  virtual double rate() const noexcept { return 0.0; }  // the rate of the last sample
};

// "N x M" pairs the loop is compiled for, e.g. "6x1, 8x1, ...".
std::string supported_sizes();
bool size_supported(std::size_t n, std::size_t m) noexcept;

// Configures the compensator from a model file: a rate-dependent one (RateDependentCompensator,
// weights recomputed every sample) when the model has play.rate_slopes, else
// InverseCompensator. Throws io::InputError: unsupported size (names the sizes
// available), a model the method refuses (core Error text), preview with a rate law, or
// (loop_period_s > 0) a rate.sample_period that is not the loop period.
std::unique_ptr<RtCompensator> make_compensator(const io::ModelFile& model, Method method,
                                                bool allow_ill_conditioned, const std::string& source,
                                                double loop_period_s = 0.0);

}  // namespace pihyst::runtime
