#include "pihyst/runtime/rt_compensator.hpp"

#include <utility>

#include "pihyst/error_text.hpp"

namespace pihyst::runtime {
namespace {

template <std::size_t N, std::size_t M>
class Fixed final : public RtCompensator {
 public:
  Error configure(const ModelParams<double>& p, const CompensatorOptions<double>& o) { return comp_.configure(p, o); }
  StepResult<double> step(double z, double target) noexcept override { return comp_.step(z, target, true); }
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

template <std::size_t... Ns>
struct NList {};
template <std::size_t... Ms>
struct MList {};
using Plays = NList<4, 6, 8, 10, 12, 16, 20, 24>;
using Zones = MList<1, 2, 3, 4>;

template <std::size_t N, std::size_t... Ms>
std::unique_ptr<RtCompensator> pick_m(std::size_t m, MList<Ms...>) {
  std::unique_ptr<RtCompensator> out;
  ((m == Ms ? (void)(out = std::make_unique<Fixed<N, Ms>>()) : (void)0), ...);
  return out;
}
template <std::size_t... Ns>
std::unique_ptr<RtCompensator> pick(std::size_t n, std::size_t m, NList<Ns...>) {
  std::unique_ptr<RtCompensator> out;
  ((n == Ns ? (void)(out = pick_m<Ns>(m, Zones{})) : (void)0), ...);
  return out;
}
template <std::size_t N, std::size_t... Ms>
Error configure_m(RtCompensator& c, std::size_t m, const ModelParams<double>& p, const CompensatorOptions<double>& o,
                  MList<Ms...>) {
  Error e{};
  ((m == Ms ? (void)(e = static_cast<Fixed<N, Ms>&>(c).configure(p, o)) : (void)0), ...);
  return e;
}
template <std::size_t... Ns>
Error configure_any(RtCompensator& c, const ModelParams<double>& p, const CompensatorOptions<double>& o, NList<Ns...>) {
  Error e{};
  const std::size_t n = c.plays(), m = c.dead_zones();
  ((n == Ns ? (void)(e = configure_m<Ns>(c, m, p, o, Zones{})) : (void)0), ...);
  return e;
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

bool size_supported(std::size_t n, std::size_t m) noexcept { return static_cast<bool>(pick(n, m, Plays{})); }

std::unique_ptr<RtCompensator> make_compensator(const io::ModelFile& model, Method method, bool allow_ill_conditioned,
                                                const std::string& source) {
  const std::size_t n = model.play_thresholds.size(), m = model.dz_thresholds.size();
  std::unique_ptr<RtCompensator> c = pick(n, m, Plays{});
  if (!c)
    throw io::InputError(source + ": model has " + std::to_string(n) + " plays and " + std::to_string(m) +
                         " dead zones; the real-time loop is compiled for plays x dead zones in {" + supported_sizes() +
                         "}");
  CompensatorOptions<double> o = model.compensator_options(method);
  o.allow_ill_conditioned = allow_ill_conditioned;
  if (Error e = configure_any(*c, model.params(), o, Plays{}))
    throw io::InputError(source + ": " + method_name(method) + " compensator: " + to_string(e));
  return c;
}

}  // namespace pihyst::runtime
