#pragma once
// The rate-dependent PI model (math.md §5): Gamma_v[x] = ws^T S_d[ w(v)^T H_r[x, y0] ],
// the plays rate-independent, only the weights following the law.
#include <cstddef>

#include "pihyst/creep.hpp"
#include "pihyst/error.hpp"
#include "pihyst/model.hpp"
#include "pihyst/rate_estimator.hpp"
#include "pihyst/span.hpp"
#include "pihyst/weight_law.hpp"

namespace pihyst {

// A rate-dependent model: ModelParams (play_weights = the law's base alpha), the law's
// slopes beta (empty = rate-independent) and the rate estimate; and the creep operator
// of the compound model z = S[H[x] + K[x]] (creep.hpp; empty = no creep).
template <class T>
struct RateModelParams {
  ModelParams<T> model{};
  Span<const T> rate_slopes{};
  RateOptions<T> rate{};
  CreepParams<T> creep{};
};

// Gamma_v[x] = ws^T S_d[ w(v)^T H_r[x, y0] + K[x] ]: the plays are rate-independent, only
// the weights follow the law; K is the creep operator (math.md §8.3, none without creep).
// The creep starts at rest at the first input after reset() (a record that starts with
// the actuator at rest), unless relax_creep() put it elsewhere.
template <class T, std::size_t N = dynamic_size, std::size_t M = dynamic_size, class Law = AffineLaw<T, N>,
          std::size_t K = default_creep_capacity(N)>
class RateDependentPiModel {
 public:
  [[nodiscard]] Error configure(const RateModelParams<T>& p) {
    if (Error e = pi_model_.configure(p.model)) return e;
    if (Error e = law_.configure(p.model.play_weights, p.rate_slopes)) return e;
    if (Error e = est_.configure(p.rate)) return e;
    if (Error e = creep_.configure(p.creep)) return e;
    source_ = p.rate.source;
    (void)resize_storage<T, N>(w_, p.model.play_weights.size());
    reset();
    return {};
  }
  void reset() noexcept {
    pi_model_.reset();
    est_.reset();
    rate_ = est_.rate();
    creep_pending_ = true;
  }
  // The creep states at rest at x now (instead of at the next input).
  void relax_creep(T x) noexcept {
    creep_.relax(x);
    creep_pending_ = false;
  }
  // One sample with the rate given.
  T step(T x, T rate) noexcept {
    law_.weights(rate, Span<T>(w_));
    pi_model_.pi().set_weights(Span<const T>(w_));
    rate_ = rate;
    if (creep_.empty()) return pi_model_.step(x);
    if (creep_pending_) relax_creep(x);
    const T y = pi_model_.pi().step(x) + creep_.step(x);  // K_k from x up to k - 1
    return pi_model_.dead_zone().apply(y);
  }
  // One sample, the rate from the configured source: `input`, the rate of x (this sample
  // included); `desired_output`, for a forward simulation the rate of the model's own
  // output over the previous samples (one sample behind: z depends on it); `external`,
  // the last rate given.
  T step(T x) noexcept {
    if (source_ == RateSource::input) return step(x, est_.update(x));
    if (source_ == RateSource::external) return step(x, rate_);
    const T z = step(x, est_.rate());
    (void)est_.update(z);
    return z;
  }

  T rate() const noexcept { return rate_; }
  Span<const T> weights() const noexcept { return {w_.data(), w_.size()}; }
  const PiModel<T, N, M>& model() const noexcept { return pi_model_; }
  const Law& law() const noexcept { return law_; }
  const CreepBank<T, K>& creep() const noexcept { return creep_; }

 private:
  PiModel<T, N, M> pi_model_{};
  CreepBank<T, K> creep_{};
  bool creep_pending_ = true;
  Law law_{};
  RateEstimator<T> est_{};
  RateSource source_ = RateSource::desired_output;
  Storage<T, N> w_{};
  T rate_ = T(0);
};

}  // namespace pihyst
