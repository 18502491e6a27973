#include "pihyst/runtime/rt_compensator.hpp"

#include <cmath>
#include <limits>
#include <utility>

#include "pihyst/text/error_text.hpp"
#include "pihyst/text/number_text.hpp"

namespace pihyst::runtime {
namespace {

// The one adapter: any Compensator behind the loop's interface.
template <class C>
class LoopCompensator final : public RtCompensator {
 public:
  template <class Params>
  Error configure(const Params& p, const CompensatorOptions<double>& o) {
    return comp_.configure(p, o);
  }
  // Set-points and z_model in the sensor's coordinates: z_sensor = offset + Gamma[x]
  // (io::ModelFile::output_offset, model-file.md); the compensator works on Gamma's.
  StepResult<double> step(const StepInput<double>& in) noexcept override {
    if (offset_ == 0.0) return comp_.step(in);
    StepInput<double> shifted = in;
    shifted.z -= offset_;
    shifted.target -= offset_;  // NaN (no target) stays NaN
    StepResult<double> r = comp_.step(shifted);
    r.z_model += offset_;
    return r;
  }
  void set_output_offset(double offset) noexcept { offset_ = offset; }
  void reset() noexcept override { comp_.reset(); }
  std::size_t plays() const noexcept override { return comp_.plays(); }
  std::size_t dead_zones() const noexcept override { return comp_.dead_zones(); }
  Method method() const noexcept override { return comp_.method(); }
  double input_min() const noexcept override { return comp_.input_min(); }
  double input_max() const noexcept override { return comp_.input_max(); }
  PreviewStatus preview_status() const noexcept override { return comp_.preview_status(); }
  bool rate_dependent() const noexcept override { return C::rate_dependent(); }
  double rate() const noexcept override { return comp_.rate(); }

 private:
  C comp_;
  double offset_ = 0.0;
};

// Two capacities: the common models (n <= 32) keep their storage small, the rest fit
// the loop's maximum.
inline constexpr std::size_t small_plays = 32;

template <std::size_t N, template <class, std::size_t> class Law>
using Loop = LoopCompensator<Compensator<double, N, max_loop_dead_zones, Law<double, N>>>;

template <template <class, std::size_t> class Law, class Params>
std::unique_ptr<RtCompensator> configured(std::size_t n, const Params& p, const CompensatorOptions<double>& o,
                                          double output_offset, Error& e) {
  if (n <= small_plays) {
    auto c = std::make_unique<Loop<small_plays, Law>>();
    e = c->configure(p, o);
    c->set_output_offset(output_offset);
    return c;
  }
  auto c = std::make_unique<Loop<max_loop_plays, Law>>();
  e = c->configure(p, o);
  c->set_output_offset(output_offset);
  return c;
}

}  // namespace

std::unique_ptr<RtCompensator> make_compensator(const io::ModelFile& model, Method method, bool allow_ill_conditioned,
                                                const std::string& source, double loop_period_s) {
  const std::size_t n = model.play_thresholds.size(), m = model.dz_thresholds.size();
  if (n > max_loop_plays || m > max_loop_dead_zones)
    throw io::InputError(source + ": model has " + std::to_string(n) + " plays and " + std::to_string(m) +
                         " dead zones; the real-time loop takes at most " + std::to_string(max_loop_plays) +
                         " plays and " + std::to_string(max_loop_dead_zones) + " dead zones");
  CompensatorOptions<double> o = model.compensator_options(method);
  o.allow_ill_conditioned = allow_ill_conditioned;
  Error e{};
  std::unique_ptr<RtCompensator> c;
  if (model.rate_dependent()) {
    if (method == Method::preview)
      throw io::InputError(source + ": compensator.method = preview: not available for a rate-dependent model "
                                    "(play.rate_slopes); use singularity-free or classical");
    const double dt = model.rate.sample_period;
    if (loop_period_s > 0.0 && std::fabs(dt - loop_period_s) > 1e-9 * loop_period_s)
      throw io::InputError(source + ": rate.sample_period = " + text::number_text(dt) + " s but the loop period is " +
                           text::number_text(loop_period_s) + " s (loop.rate_hz = " + text::number_text(1.0 / loop_period_s) +
                           "); the rate is estimated once per loop sample, so they must be equal");
  }
  // creep's coefficients (math.md §8.1) at the loop period
  const double creep_period = loop_period_s > 0.0 ? loop_period_s : std::numeric_limits<double>::quiet_NaN();
  if (model.rate_dependent()) {
    c = configured<AffineLaw>(n, model.rate_params(creep_period), o, model.output_offset, e);
  } else {
    c = configured<ConstantLaw>(n, model.rate_params(creep_period), o, model.output_offset, e);
  }
  if (e) throw io::InputError(source + ": " + method_name(method) + " compensator: " + text::to_string(e));
  return c;
}

}  // namespace pihyst::runtime
