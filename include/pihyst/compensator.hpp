#pragma once
// The inverse feed-forward compensator (Fig. 3 and Fig. 7): desired displacement z
// -> inverse dead zone -> y -> [y -> y1 mapping] -> inverse PI (eq 9) -> input x.
// The mapping is the identity (classical), Table I (singularity_free, the paper) or
// the preview mapping of preview.hpp (exact on non-periodic motion).
// Configuration validates and may allocate (dynamic size only); step() is noexcept,
// allocation-free and loops only over N and M.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "pihyst/classical_inverse.hpp"
#include "pihyst/conditioning.hpp"
#include "pihyst/dead_zone.hpp"
#include "pihyst/error.hpp"
#include "pihyst/model.hpp"
#include "pihyst/play_operator.hpp"
#include "pihyst/preview.hpp"
#include "pihyst/singularity_free.hpp"
#include "pihyst/span.hpp"

namespace pihyst {

enum class Method : std::uint8_t { classical, singularity_free, preview };

constexpr const char* method_name(Method m) noexcept {
  return m == Method::classical ? "classical" : m == Method::singularity_free ? "singularity-free" : "preview";
}

template <class T>
struct CompensatorOptions {
  Method method = Method::singularity_free;
  T c = T(1);                                     // eq (13) slope for S_k = 0
  T zero_tolerance = default_zero_tolerance<T>();  // relative, see conditioning.hpp
  MajorLoop<T> loop{};                            // Table I major loop
  // Classical only: apply eq (9) to an ill-conditioned model anyway (to show the
  // paper's failure). Off by default: such a model is refused.
  bool allow_ill_conditioned = false;
  // Preview only: a sample counts as inexact when |z_model - z_desired| exceeds this.
  T inexact_tolerance = std::is_same_v<T, float> ? T(1e-3) : T(1e-9);
};

// Bits of StepResult::flags.
enum StepFlag : std::uint32_t {
  step_ok = 0,
  step_clamped_low = 1u << 0,   // x was below input.min (or step_within's lo) and was clamped
  step_clamped_high = 1u << 1,  // x was above input.max (or step_within's hi) and was clamped
  step_rejected = 1u << 2,      // non-finite set-point: previous x held, state untouched
};

// x clamped to [input_min, input_max] and to the sample's window [lo, hi] (e.g. a slew
// window); sets step_clamped_low/high. A window that misses the range gives the range's
// end nearest to it; the result is always within the range (a NaN bound is no bound).
template <class T>
T clamp_input(T x, T input_min, T input_max, T lo, T hi, std::uint32_t& flags) noexcept {
  T x_lo = lo > input_min ? lo : input_min;
  T x_hi = hi < input_max ? hi : input_max;
  if (x_hi < x_lo) x_lo = x_hi = x_lo < input_max ? x_lo : input_max;
  if (!(x >= x_lo)) {  // also catches NaN
    flags |= step_clamped_low;
    return x_lo;
  }
  if (x > x_hi) {
    flags |= step_clamped_high;
    return x_hi;
  }
  return x;
}

template <class T>
struct StepResult {
  T x = T(0);          // input to apply (volts), always within [input.min, input.max]
  T x_request = T(0);  // what the inverse asked for before clamping
  T z_model = T(0);  // displacement the model predicts for that input
  std::uint32_t flags = step_ok;
};

template <class T, std::size_t N = dynamic_size, std::size_t M = dynamic_size>
class InverseCompensator {
 public:
  [[nodiscard]] Error configure(const ModelParams<T>& p, const CompensatorOptions<T>& opt = {}) {
    if (Error e = validate_model(p)) return e;
    if (Error e = check_reachable_initial(p)) return e;
    if (!(opt.zero_tolerance >= T(0) && opt.zero_tolerance < T(1)))
      return make_error(Errc::bad_tolerance, "singularity_free.zero_tolerance", no_index, static_cast<double>(opt.zero_tolerance));
    if (!(std::isfinite(opt.c) && opt.c > T(0)))
      return make_error(Errc::bad_constant, "singularity_free.c", no_index, static_cast<double>(opt.c));
    const std::size_t n = p.play_weights.size();
    if (!cond_.prepare(n)) return make_error(Errc::size_mismatch, "play.weights", N, static_cast<double>(n));
    analyse_conditioning<T, N>(p.play_weights, opt.zero_tolerance, cond_);

    if (Error e = fwd_.configure(p.play_thresholds, p.play_initial)) return e;
    if (Error e = dz_.configure(p.dz_thresholds, p.dz_weights)) return e;
    if (Error e = invert_dead_zone(dz_, dz_inv_)) return e;
    (void)resize_storage<T, N>(w_, n);
    (void)resize_storage<T, N>(w_inv_domain_, n);
    for (std::size_t k = 0; k < n; ++k) w_[k] = p.play_weights[k];

    method_ = opt.method;
    if (method_ == Method::classical) {
      if (!cond_.well_conditioned() && !opt.allow_ill_conditioned) {
        std::size_t k = 0;
        while (k < n && cond_.sign[k] == SlopeSign::positive) ++k;
        return make_error(Errc::not_well_conditioned, "play.weights (S_k)", k, static_cast<double>(cond_.cumulative[k]));
      }
      w_inv_domain_ = w_;
    } else if (method_ == Method::preview) {
      if (Error e = sign_pattern_error(cond_)) return e;
      transform_weights<T, N>(cond_, opt.c, Span<T>(w_inv_domain_));
      T u_bound = 0;
      for (std::size_t k = 0; k < cond_.first_zero; ++k)
        u_bound = std::fabs(cond_.cumulative[k]) > u_bound ? std::fabs(cond_.cumulative[k]) : u_bound;
      u_bound *= 2 * p.play_thresholds[cond_.first_zero];
      preview_.configure(opt.c, u_bound);
      if (!(opt.inexact_tolerance >= T(0)))
        return make_error(Errc::bad_tolerance, "preview.inexact_tolerance", no_index, static_cast<double>(opt.inexact_tolerance));
      inexact_tolerance_ = opt.inexact_tolerance;
    } else {
      if (Error e = sign_pattern_error(cond_)) return e;
      for (std::size_t k = 0; k < p.play_initial.size(); ++k)
        if (p.play_initial[k] != T(0))
          return make_error(Errc::nonzero_initial_state, "play.initial", k, static_cast<double>(p.play_initial[k]));
      transform_weights<T, N>(cond_, opt.c, Span<T>(w_inv_domain_));
      TableOnePoints<T> pts;
      if (Error e = compute_table_one<T, N>(p.play_thresholds, Span<const T>(w_), cond_, opt.loop, opt.c,
                                            p.input_min, p.input_max, pts))
        return e;
      table_.configure(pts);
    }

    // Inverse of the model the input is computed from (y- or y1-domain), eq (9).
    Storage<T, N> w_inv{}, r_inv{}, q0{};
    (void)resize_storage<T, N>(w_inv, n);
    (void)resize_storage<T, N>(r_inv, n);
    (void)resize_storage<T, N>(q0, n);
    inverse_weights<T>(Span<const T>(w_inv_domain_), p.play_thresholds, Span<T>(w_inv), Span<T>(r_inv));
    inverse_states<T>(Span<const T>(w_inv_domain_), fwd_.initial(), Span<T>(q0));
    for (std::size_t k = 0; k < n; ++k)
      if (!std::isfinite(w_inv[k]) || !std::isfinite(r_inv[k]))
        return make_error(Errc::not_well_conditioned, "play.weights (S_k)", k, static_cast<double>(cond_.cumulative[k]));
    if (Error e = inv_.configure(Span<const T>(r_inv), Span<const T>(w_inv), Span<const T>(q0))) return e;
    inv_scratch_ = inv_;  // same parameters; only its states are overwritten (no allocation)
    fwd_scratch_ = fwd_;

    input_min_ = p.input_min;
    input_max_ = p.input_max;
    (void)resize_storage<T, N>(q_scratch_, n);
    reset();
    return {};
  }

  // Back to the initial state (plays at their initial states, Table I at x0).
  void reset() noexcept {
    fwd_.reset();
    y_model_ = weighted_sum<T>(Span<const T>(w_), fwd_.state());
    y1_model_ = weighted_sum<T>(Span<const T>(w_inv_domain_), fwd_.state());
    inv_.reset();
    table_.reset();
    preview_.reset();
    preview_status_ = {};
    last_x_ = input_min_ > T(0) ? input_min_ : (input_max_ < T(0) ? input_max_ : T(0));
  }

  // One sample: desired displacement z_desired -> input x, clamped to the input range.
  // A clamped sample re-synchronises the inverse with the input actually applied.
  // With Method::preview this has no preview: use the overload with the next extremum.
  StepResult<T> step(T z_desired) noexcept { return step(z_desired, z_desired, false); }

  // One sample with preview: z_target is the next extremum of the desired trajectory at
  // or after this sample (target_known), or, when none is in view yet, the farthest
  // value known (target_known false). Only Method::preview uses it.
  StepResult<T> step(T z_desired, T z_target, bool target_known = true) noexcept {
    return step_within(z_desired, z_target, target_known, input_min_, input_max_);
  }

  // One sample whose input must also lie in [lo, hi] this sample (e.g. a slew-rate window
  // around the last command): clamped like the input range, so the model and the inverse
  // stay in step with the input actually applied (see clamp_input).
  StepResult<T> step_within(T z_desired, T z_target, bool target_known, T lo, T hi) noexcept {
    StepResult<T> out;
    if (!std::isfinite(z_desired) || !std::isfinite(z_target)) {
      out.x = last_x_;
      out.x_request = last_x_;
      out.z_model = dz_.apply(y_model_);
      out.flags = step_rejected;
      return out;
    }
    const T y = dz_inv_.apply(z_desired);
    T y_inv = y;
    if (method_ == Method::singularity_free) {
      y_inv = table_.map(y);
    } else if (method_ == Method::preview) {
      ModelView view{*this};
      y_inv = preview_.map(y, dz_inv_.apply(z_target), target_known, view, preview_status_);
    }
    T x = inv_.step(y_inv);
    out.x_request = x;
    x = clamp_input(x, input_min_, input_max_, lo, hi, out.flags);
    fwd_.update_and_sum(x, w_.data(), w_inv_domain_.data(), y_model_, y1_model_);
    if (out.flags != step_ok) {
      inverse_states<T>(Span<const T>(w_inv_domain_), fwd_.state(), Span<T>(q_scratch_));
      inv_.bank().set_state(Span<const T>(q_scratch_));
    }
    last_x_ = x;
    out.x = x;
    out.z_model = dz_.apply(y_model_);
    if (method_ == Method::preview && std::fabs(out.z_model - z_desired) > inexact_tolerance_)
      ++preview_status_.inexact_samples;
    return out;
  }

  // What the preview mapping could not track exactly (Method::preview).
  const PreviewStatus& preview_status() const noexcept { return preview_status_; }

  Method method() const noexcept { return method_; }
  const Conditioning<T, N>& conditioning() const noexcept { return cond_; }
  const TableOnePoints<T>& table_one() const noexcept { return table_.points(); }
  // Weights of the model that is inverted: w (classical) or w2 (singularity-free, eq 13).
  Span<const T> inverted_weights() const noexcept { return Span<const T>(w_inv_domain_.data(), w_inv_domain_.size()); }
  const PiOperator<T, N>& inverse_pi() const noexcept { return inv_; }
  const DeadZoneSet<T, M>& dead_zone_inverse() const noexcept { return dz_inv_; }
  T input_min() const noexcept { return input_min_; }
  T input_max() const noexcept { return input_max_; }

 private:
  // The forward model as the preview mapping sees it (preview.hpp).
  struct ModelView {
    InverseCompensator& c;
    // Play 0 has threshold 0, so its state is the last input.
    T x() const noexcept { return c.fwd_.state()[0]; }
    T input_min() const noexcept { return c.input_min_; }
    T input_max() const noexcept { return c.input_max_; }
    T y() const noexcept { return c.y_model_; }
    T y1() const noexcept { return c.y1_model_; }
    BranchAhead<T> ahead(T dir) const noexcept {
      return branch_ahead<T, N>(c.fwd_.thresholds(), c.fwd_.state(), x(), dir, c.cond_);
    }
    T reversal_overshoot(T s, T dir) noexcept {
      c.inv_scratch_.bank().set_state(c.inv_.bank().state());
      const T x_s = c.inv_scratch_.step(y1() + dir * s);
      c.fwd_scratch_.set_state(c.fwd_.state());
      c.fwd_scratch_.update(x_s);
      return branch_ahead<T, N>(c.fwd_scratch_.thresholds(), c.fwd_scratch_.state(), x_s, -dir, c.cond_).against;
    }
  };

  Method method_ = Method::singularity_free;
  Conditioning<T, N> cond_{};
  PlayBank<T, N> fwd_{};          // forward plays (thresholds r), driven by the applied x
  T y_model_ = T(0);              // y-domain output of fwd_ (w)
  T y1_model_ = T(0);             // output of the inverted model on fwd_ (w or w2)
  Storage<T, N> w_{};             // y-domain weights
  Storage<T, N> w_inv_domain_{};  // weights of the inverted model (w or w2)
  Storage<T, N> q_scratch_{};
  PiOperator<T, N> inv_{};        // inverse plays (r', w'), eq (9)
  DeadZoneSet<T, M> dz_{};
  DeadZoneSet<T, M> dz_inv_{};
  TableOneMapping<T> table_{};
  PreviewMapping<T> preview_{};
  PreviewStatus preview_status_{};
  T inexact_tolerance_ = T(0);
  // Scratch copies for the preview's look-ahead (configured once, states overwritten).
  PlayBank<T, N> fwd_scratch_{};
  PiOperator<T, N> inv_scratch_{};
  T input_min_ = T(0);
  T input_max_ = T(10);
  T last_x_ = T(0);
};

}  // namespace pihyst
