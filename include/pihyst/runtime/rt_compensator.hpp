#pragma once
// The compensator as the loop sees it: one Compensator<double, N, M, Law> behind a small
// virtual interface. make_compensator() picks the capacity (max_loop_plays x
// max_loop_dead_zones, or a smaller one that stays in cache) and the law (constant, or
// the affine rate law when the model has rate slopes).
#include <cstddef>
#include <memory>
#include <string>

#include "pihyst/compensator.hpp"
#include "pihyst/io/model_file.hpp"

namespace pihyst::runtime {

// The largest model the loop takes: n <= 128 plays, m <= 8 dead zones.
inline constexpr std::size_t max_loop_plays = 128;
inline constexpr std::size_t max_loop_dead_zones = 8;

class RtCompensator {
 public:
  virtual ~RtCompensator() = default;
  // One sample (see StepInput: the preview target, the loop's slew window [lo, hi]).
  virtual StepResult<double> step(const StepInput<double>& in) noexcept = 0;
  virtual void reset() noexcept = 0;
  virtual std::size_t plays() const noexcept = 0;
  virtual std::size_t dead_zones() const noexcept = 0;
  virtual Method method() const noexcept = 0;
  virtual double input_min() const noexcept = 0;
  virtual double input_max() const noexcept = 0;
  virtual PreviewStatus preview_status() const noexcept = 0;
  // Rate-dependent models: the weights follow the rate, recomputed every sample.
  virtual bool rate_dependent() const noexcept = 0;
  virtual double rate() const noexcept = 0;  // the rate of the last sample
};

// Configures the compensator from a model file: a rate law (weights re-derived every
// sample) when the model has play.rate_slopes, else the constant law. Throws
// io::InputError: a model larger than the loop's capacity, a model the method refuses
// (core Error text), preview with a rate law, or (loop_period_s > 0) a
// rate.sample_period that is not the loop period.
std::unique_ptr<RtCompensator> make_compensator(const io::ModelFile& model, Method method,
                                                bool allow_ill_conditioned, const std::string& source,
                                                double loop_period_s = 0.0);

}  // namespace pihyst::runtime
