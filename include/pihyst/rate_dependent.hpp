#pragma once
// Rate-dependent PI model and compensator (math.md §5, after Ang et al. 2007, the
// paper's reference [21]): the play weights follow a law in the rate v, affine by
// default, w_k(v) = alpha_k + beta_k * v; thresholds and dead zone stay fixed. At high
// rate the first weight may turn negative and the model becomes ill-conditioned, which
// the singularity-free method handles.
//
// Every sample the compensator evaluates the law, the conditioning (sign pattern of S),
// the transform (13), the inverse weights and thresholds (9), the Table I points (12)
// and (14), and re-derives the inverse play states from the forward play states with
// the y'0 map of eq (9). Standard library only, noexcept, no allocation (fixed sizes),
// -fno-exceptions safe.
#include <cmath>
#include <cstddef>
#include <cstdint>

#include "pihyst/classical_inverse.hpp"
#include "pihyst/compensator.hpp"
#include "pihyst/conditioning.hpp"
#include "pihyst/dead_zone.hpp"
#include "pihyst/error.hpp"
#include "pihyst/model.hpp"
#include "pihyst/play_operator.hpp"
#include "pihyst/rate_estimator.hpp"
#include "pihyst/rate_model.hpp"
#include "pihyst/singularity_free.hpp"
#include "pihyst/span.hpp"
#include "pihyst/weight_law.hpp"

namespace pihyst {


// Bit of RateStepResult::flags beyond StepFlag: the law gave weights this method cannot
// invert (unsupported sign pattern, a zero S_k, or ill-conditioned for `classical`), so
// the last invertible weights were kept for this sample.
inline constexpr std::uint32_t step_weights_held = 1u << 8;

template <class T>
struct RateStepResult {
  T x = T(0);          // input to apply (volts), within [input.min, input.max]
  T x_request = T(0);  // before clamping
  T z_model = T(0);    // displacement the model predicts for x (with this sample's weights)
  T rate = T(0);       // the rate the weights were computed from
  std::uint32_t flags = step_ok;
};

// The rate-dependent inverse compensator. For fixed N and M (the real-time variant)
// step() is noexcept, allocates nothing and loops only over N and M (and Table I's 9
// points). The dynamic_size variant is for tools (planning): its Table I points are
// computed in a vector every sample.
template <class T, std::size_t N = dynamic_size, std::size_t M = dynamic_size, class Law = AffineLaw<T, N>>
class RateDependentCompensator {
 public:
  [[nodiscard]] Error configure(const RateModelParams<T>& p, const CompensatorOptions<T>& opt = {}) {
    const ModelParams<T>& m = p.model;
    if (Error e = validate_model(m)) return e;
    if (Error e = check_reachable_initial(m)) return e;
    if (Error e = validate_rate_options(p.rate)) return e;
    if (opt.method != Method::classical && opt.method != Method::singularity_free)
      return make_error(Errc::unsupported_method, "compensator.method", no_index, static_cast<double>(opt.method));
    if (!(opt.zero_tolerance >= T(0) && opt.zero_tolerance < T(1)))
      return make_error(Errc::bad_tolerance, "singularity_free.zero_tolerance", no_index,
                        static_cast<double>(opt.zero_tolerance));
    if (!(std::isfinite(opt.c) && opt.c > T(0)))
      return make_error(Errc::bad_constant, "singularity_free.c", no_index, static_cast<double>(opt.c));
    const std::size_t n = m.play_weights.size();
    if (!cond_.prepare(n)) return make_error(Errc::size_mismatch, "play.weights", N, static_cast<double>(n));
    for (Storage<T, N>* s : {&r_, &w_, &w_new_, &w_dom_, &w_inv_, &r_inv_, &q_, &init_w_, &init_w_dom_, &init_w_inv_,
                             &init_r_inv_, &tmp_dom_, &tmp_inv_, &tmp_rinv_})
      (void)resize_storage<T, N>(*s, n);
    if (Error e = law_.configure(m.play_weights, p.rate_slopes)) return e;
    if (Error e = est_.configure(p.rate)) return e;
    if (Error e = fwd_.configure(m.play_thresholds, m.play_initial)) return e;
    if (Error e = dz_.configure(m.dz_thresholds, m.dz_weights)) return e;
    if (Error e = invert_dead_zone(dz_, dz_inv_)) return e;
    if (opt.method == Method::singularity_free)
      for (std::size_t k = 0; k < m.play_initial.size(); ++k)
        if (m.play_initial[k] != T(0))
          return make_error(Errc::nonzero_initial_state, "play.initial", k, static_cast<double>(m.play_initial[k]));
    for (std::size_t k = 0; k < n; ++k) r_[k] = m.play_thresholds[k];
    opt_ = opt;
    source_ = p.rate.source;
    input_min_ = m.input_min;
    input_max_ = m.input_max;
    // The inverse at the initial rate must exist: it is the fallback of every sample.
    law_.weights(p.rate.initial_rate, Span<T>(w_new_));
    if (Error e = derive(Span<const T>(w_new_))) return e;
    inverse_states<T>(Span<const T>(w_dom_), fwd_.initial(), Span<T>(q_));
    if (Error e = inv_.configure(Span<const T>(r_inv_), Span<const T>(w_inv_), Span<const T>(q_))) return e;
    init_w_ = w_;
    init_w_dom_ = w_dom_;
    init_w_inv_ = w_inv_;
    init_r_inv_ = r_inv_;
    init_pts_ = pts_;
    reset();
    return {};
  }

  // Back to the initial state: plays at their initial states, the weights at the
  // initial rate, Table I at x0.
  void reset() noexcept {
    fwd_.reset();
    est_.reset();
    w_ = init_w_;
    w_dom_ = init_w_dom_;
    w_inv_ = init_w_inv_;
    r_inv_ = init_r_inv_;
    pts_ = init_pts_;
    table_.configure(pts_);
    inv_.set_weights(Span<const T>(w_inv_));
    inv_.bank().set_thresholds(Span<const T>(r_inv_));
    inv_.reset();
    rate_ = est_.rate();
    last_x_ = input_min_ > T(0) ? input_min_ : (input_max_ < T(0) ? input_max_ : T(0));
  }

  // One sample: desired displacement -> input. The rate comes from the configured source
  // (for RateSource::external this overload uses the last rate given).
  RateStepResult<T> step(T z_desired) noexcept { return step_within(z_desired, input_min_, input_max_); }
  // One sample with the rate given by the caller (any source).
  RateStepResult<T> step(T z_desired, T rate) noexcept {
    return step_with_rate(z_desired, rate, input_min_, input_max_);
  }
  // One sample whose input must also lie in [lo, hi] (e.g. a slew-rate window), clamped
  // like the input range so the model stays in step with the input applied.
  RateStepResult<T> step_within(T z_desired, T lo, T hi) noexcept {
    T v = rate_;
    if (source_ == RateSource::desired_output && std::isfinite(z_desired)) v = est_.update(z_desired);
    if (source_ == RateSource::input) v = est_.rate();
    return step_with_rate(z_desired, v, lo, hi);
  }

  RateSource rate_source() const noexcept { return source_; }
  T rate() const noexcept { return rate_; }
  Method method() const noexcept { return opt_.method; }
  T input_min() const noexcept { return input_min_; }
  T input_max() const noexcept { return input_max_; }
  const Conditioning<T, N>& conditioning() const noexcept { return cond_; }
  Span<const T> weights() const noexcept { return {w_.data(), w_.size()}; }
  Span<const T> inverted_weights() const noexcept { return {w_dom_.data(), w_dom_.size()}; }
  const TableOnePoints<T>& table_one() const noexcept { return pts_; }
  const PiOperator<T, N>& inverse_pi() const noexcept { return inv_; }
  const Law& law() const noexcept { return law_; }

 private:
  RateStepResult<T> step_with_rate(T z_desired, T v, T lo, T hi) noexcept {
    RateStepResult<T> out;
    if (!std::isfinite(z_desired) || !std::isfinite(v)) {
      out.x = last_x_;
      out.x_request = last_x_;
      out.rate = rate_;
      out.z_model = dz_.apply(weighted_sum<T>(Span<const T>(w_), fwd_.state()));
      out.flags = step_rejected;
      return out;
    }
    rate_ = v;
    out.rate = v;
    law_.weights(v, Span<T>(w_new_));
    if (derive(Span<const T>(w_new_))) out.flags |= step_weights_held;  // keeps the last valid set
    // The inverse plays with the current r', w' and the states that match the forward
    // plays for the current weights (eq 9, y'0 map).
    inv_.set_weights(Span<const T>(w_inv_));
    inv_.bank().set_thresholds(Span<const T>(r_inv_));
    inverse_states<T>(Span<const T>(w_dom_), fwd_.state(), Span<T>(q_));
    inv_.bank().set_state(Span<const T>(q_));

    const T y = dz_inv_.apply(z_desired);
    const T y_inv = opt_.method == Method::singularity_free ? table_.map(y) : y;
    T x = inv_.step(y_inv);
    out.x_request = x;
    x = clamp_input(x, input_min_, input_max_, lo, hi, out.flags);
    fwd_.update(x);
    if (source_ == RateSource::input) (void)est_.update(x);
    last_x_ = x;
    out.x = x;
    out.z_model = dz_.apply(weighted_sum<T>(Span<const T>(w_), fwd_.state()));
    return out;
  }

  // Conditioning, transform (13), Table I points (12)/(14) and eq (9) for weights w.
  // Commits them only when the result is invertible; otherwise returns the reason and
  // leaves the previous set in place.
  Error derive(Span<const T> w) noexcept {
    analyse_conditioning<T, N>(w, opt_.zero_tolerance, cond_);
    const std::size_t n = r_.size();
    Storage<T, N>& w_dom = tmp_dom_;
    TableOnePoints<T> pts = pts_;
    if (opt_.method == Method::classical) {
      if (!cond_.well_conditioned() && !opt_.allow_ill_conditioned) {
        std::size_t k = 0;
        while (k < n && cond_.sign[k] == SlopeSign::positive) ++k;
        return make_error(Errc::not_well_conditioned, "play.weights (S_k)", k,
                          static_cast<double>(cond_.cumulative[k]));
      }
      for (std::size_t k = 0; k < n; ++k) w_dom[k] = w[k];
    } else {
      if (cond_.pattern == SignPattern::unsupported) {
        const std::size_t k = cond_.offending;
        return make_error(Errc::unsupported_sign_pattern, "play.weights (S_k)", k,
                          k < n ? static_cast<double>(cond_.cumulative[k]) : 0.0);
      }
      transform_weights<T, N>(cond_, opt_.c, Span<T>(w_dom));
      if (Error e =
              compute_table_one<T, N>(Span<const T>(r_), w, cond_, opt_.loop, opt_.c, input_min_, input_max_, pts))
        return e;
    }
    Storage<T, N>& w_inv = tmp_inv_;
    Storage<T, N>& r_inv = tmp_rinv_;
    inverse_weights<T>(Span<const T>(w_dom), Span<const T>(r_), Span<T>(w_inv), Span<T>(r_inv));
    for (std::size_t k = 0; k < n; ++k)
      if (!std::isfinite(w_inv[k]) || !std::isfinite(r_inv[k]))
        return make_error(Errc::not_well_conditioned, "play.weights (S_k)", k,
                          static_cast<double>(cond_.cumulative[k]));
    for (std::size_t k = 0; k < n; ++k) {
      w_[k] = w[k];
      w_dom_[k] = w_dom[k];
      w_inv_[k] = w_inv[k];
      r_inv_[k] = r_inv[k];
    }
    if (opt_.method == Method::singularity_free) {
      pts_ = pts;
      table_.update_points(pts_);
    }
    return {};
  }

  CompensatorOptions<T> opt_{};
  RateSource source_ = RateSource::desired_output;
  Law law_{};
  RateEstimator<T> est_{};
  Conditioning<T, N> cond_{};
  PlayBank<T, N> fwd_{};
  PiOperator<T, N> inv_{};
  DeadZoneSet<T, M> dz_{};
  DeadZoneSet<T, M> dz_inv_{};
  TableOneMapping<T> table_{};
  Storage<T, N> r_{}, w_{}, w_new_{}, w_dom_{}, w_inv_{}, r_inv_{}, q_{};
  Storage<T, N> init_w_{}, init_w_dom_{}, init_w_inv_{}, init_r_inv_{};
  Storage<T, N> tmp_dom_{}, tmp_inv_{}, tmp_rinv_{};  // scratch of derive()
  TableOnePoints<T> pts_{}, init_pts_{};
  T rate_ = T(0);
  T input_min_ = T(0);
  T input_max_ = T(10);
  T last_x_ = T(0);
};

}  // namespace pihyst
