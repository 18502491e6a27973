#include "pihyst/runtime/rt_compensator.hpp"

#include <cmath>
#include <utility>

#include "pihyst/error_text.hpp"
#include "pihyst/rate_dependent.hpp"
#include "pihyst/number_text.hpp"

namespace pihyst::runtime {
namespace {

template <std::size_t N, std::size_t M>
class Fixed final : public RtCompensator {
 public:
  Error configure(const ModelParams<double>& p, const CompensatorOptions<double>& o) { return comp_.configure(p, o); }
  StepResult<double> step(double z, double target, double lo, double hi) noexcept override {
    return comp_.step_within(z, target, true, lo, hi);
  }
  void reset() noexcept override { comp_.reset(); }
  std::size_t plays() const noexcept override { return N; }
  std::size_t dead_zones() const noexcept override { return M; }
  Method method() const noexcept override { return comp_.method(); }
  double input_min() const noexcept override { return comp_.input_min(); }
  double input_max() const noexcept override { return comp_.input_max(); }
  PreviewStatus preview_status() const noexcept override { return comp_.preview_status(); }

 private:
  InverseCompensator<double, N, M> comp_;
};

// A rate-dependent model: the weights follow the rate law, recomputed every sample with
// the conditioning, eq (13), eq (9) and Table I (math.md §5). No preview.
template <std::size_t N, std::size_t M>
class RateFixed final : public RtCompensator {
 public:
  Error configure(const RateModelParams<double>& p, const CompensatorOptions<double>& o) {
    return comp_.configure(p, o);
  }
  StepResult<double> step(double z, double /*target*/, double lo, double hi) noexcept override {
    const RateStepResult<double> r = comp_.step_within(z, lo, hi);
    return StepResult<double>{r.x, r.x_request, r.z_model, r.flags};
  }
  void reset() noexcept override { comp_.reset(); }
  std::size_t plays() const noexcept override { return N; }
  std::size_t dead_zones() const noexcept override { return M; }
  Method method() const noexcept override { return comp_.method(); }
  double input_min() const noexcept override { return comp_.input_min(); }
  double input_max() const noexcept override { return comp_.input_max(); }
  PreviewStatus preview_status() const noexcept override { return {}; }
  bool rate_dependent() const noexcept override { return true; }
  double rate() const noexcept override { return comp_.rate(); }

 private:
  RateDependentCompensator<double, N, M> comp_;
};

template <std::size_t... Ns>
struct NList {};
template <std::size_t... Ms>
struct MList {};
using Plays = NList<4, 6, 8, 10, 12, 16, 20, 24>;
using Zones = MList<1, 2, 3, 4>;

// Instantiates C<N, M> for the (n, m) asked for, configured with `configure(c)`;
// null if (n, m) is not compiled in.
template <template <std::size_t, std::size_t> class C, std::size_t N, class F, std::size_t... Ms>
std::unique_ptr<RtCompensator> pick_m(std::size_t m, F& configure, MList<Ms...>) {
  std::unique_ptr<RtCompensator> out;
  auto make = [&](auto tag) {
    auto c = std::make_unique<C<N, decltype(tag)::value>>();
    configure(*c);
    out = std::move(c);
  };
  ((m == Ms ? make(std::integral_constant<std::size_t, Ms>{}) : (void)0), ...);
  return out;
}
template <template <std::size_t, std::size_t> class C, class F, std::size_t... Ns>
std::unique_ptr<RtCompensator> pick(std::size_t n, std::size_t m, F&& configure, NList<Ns...>) {
  std::unique_ptr<RtCompensator> out;
  ((n == Ns ? (void)(out = pick_m<C, Ns>(m, configure, Zones{})) : (void)0), ...);
  return out;
}
template <template <std::size_t...> class L, std::size_t... Vs>
constexpr bool in(std::size_t v, L<Vs...>) noexcept {
  return ((v == Vs) || ...);
}
template <std::size_t... Ns, std::size_t... Ms>
std::string list(NList<Ns...>, MList<Ms...>) {
  std::string s;
  for (std::size_t n : {Ns...})
    for (std::size_t m : {Ms...}) s += (s.empty() ? "" : ", ") + std::to_string(n) + "x" + std::to_string(m);
  return s;
}

}  // namespace

std::string supported_sizes() { return list(Plays{}, Zones{}); }

bool size_supported(std::size_t n, std::size_t m) noexcept { return in(n, Plays{}) && in(m, Zones{}); }

std::unique_ptr<RtCompensator> make_compensator(const io::ModelFile& model, Method method, bool allow_ill_conditioned,
                                                const std::string& source, double loop_period_s) {
  const std::size_t n = model.play_thresholds.size(), m = model.dz_thresholds.size();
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
      throw io::InputError(source + ": rate.sample_period = " + number_text(dt) + " s but the loop period is " +
                           number_text(loop_period_s) + " s (loop.rate_hz = " + number_text(1.0 / loop_period_s) +
                           "); the rate is estimated once per loop sample, so they must be equal");
    const RateModelParams<double> p = model.rate_params();
    c = pick<RateFixed>(n, m, [&](auto& r) { e = r.configure(p, o); }, Plays{});
  } else {
    const ModelParams<double> p = model.params();
    c = pick<Fixed>(n, m, [&](auto& f) { e = f.configure(p, o); }, Plays{});
  }
  if (!c)
    throw io::InputError(source + ": model has " + std::to_string(n) + " plays and " + std::to_string(m) +
                         " dead zones; the real-time loop is compiled for plays x dead zones in {" + supported_sizes() +
                         "}");
  if (e) throw io::InputError(source + ": " + method_name(method) + " compensator: " + to_string(e));
  return c;
}

}  // namespace pihyst::runtime
