#pragma once
// The inverse feed-forward compensator (Fig. 3 and Fig. 7): desired displacement z
// -> inverse dead zone -> y -> [y -> y1 mapping] -> inverse PI (eq 9) -> input x.
// The mapping is the identity (classical), Table I (singularity_free, the paper) or
// the preview mapping of preview.hpp (exact on non-periodic motion, math.md §4).
//
// One class for every model: the weight law `Law` says how the play weights follow the
// rate (weight_law.hpp). With the ConstantLaw (the paper's model) the weights, the
// transform (13), eq (9) and Table I are derived once at configuration; with a rate law
// (math.md §5) they are re-derived every sample, and the inverse play states re-mapped
// from the forward states (eq 9, y'0). `if constexpr` keeps the constant path free of
// that work. N and M are capacities (n <= N plays, m <= M dead zones), or dynamic_size
// for tools. Configuration validates and may allocate (dynamic size only); step() is
// noexcept, allocation-free and loops only over n and m.
//
// Creep (math.md §8.4) is one stage around this: y = S^-1[z] minus the creep output K_k
// (known before x_k is chosen) is what the hysteresis inverse tracks, and the creep
// states then advance with the x actually applied. K is the creep capacity in operators.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <type_traits>

#include "pihyst/classical_inverse.hpp"
#include "pihyst/conditioning.hpp"
#include "pihyst/creep.hpp"
#include "pihyst/dead_zone.hpp"
#include "pihyst/error.hpp"
#include "pihyst/method.hpp"
#include "pihyst/model.hpp"
#include "pihyst/play_operator.hpp"
#include "pihyst/preview.hpp"
#include "pihyst/rate_estimator.hpp"
#include "pihyst/rate_intervals.hpp"
#include "pihyst/rate_model.hpp"
#include "pihyst/reachable_range.hpp"
#include "pihyst/singularity_free.hpp"
#include "pihyst/span.hpp"
#include "pihyst/weight_law.hpp"

namespace pihyst {

template <class T>
struct CompensatorOptions {
  Method method = Method::singularity_free;
  T c = T(1);                                     // eq (13) slope for S_k = 0
  T zero_tolerance = default_zero_tolerance<T>();  // relative, see conditioning.hpp
  MajorLoop<T> loop{};                            // Table I major loop
  // Classical only: apply eq (9) to an ill-conditioned model anyway (to show the
  // paper's failure). Off by default: such a model is refused.
  bool allow_ill_conditioned = false;
  // Preview only: a sample counts as inexact when |z_model - z_desired| exceeds this
  // times the span of the model's reachable z (relative, so the count does not depend
  // on the unit of z).
  T inexact_tolerance = std::is_same_v<T, float> ? T(1e-4) : T(1e-10);
};

// The checks every compensator applies to its options, once, at configuration.
template <class T>
[[nodiscard]] Error validate_options(const CompensatorOptions<T>& opt) noexcept {
  if (opt.method != Method::classical && opt.method != Method::singularity_free && opt.method != Method::preview)
    return make_error(Errc::unsupported_method, "compensator.method", no_index, static_cast<double>(opt.method));
  if (!(opt.zero_tolerance >= T(0) && opt.zero_tolerance < T(1)))
    return make_error(Errc::bad_tolerance, "singularity_free.zero_tolerance", no_index,
                      static_cast<double>(opt.zero_tolerance));
  if (!(std::isfinite(opt.c) && opt.c > T(0)))
    return make_error(Errc::bad_constant, "singularity_free.c", no_index, static_cast<double>(opt.c));
  if (!(opt.inexact_tolerance >= T(0)))
    return make_error(Errc::bad_tolerance, "preview.inexact_tolerance", no_index,
                      static_cast<double>(opt.inexact_tolerance));
  return {};
}

// Bits of StepResult::flags.
enum StepFlag : std::uint32_t {
  step_ok = 0,
  step_clamped_low = 1u << 0,   // x was below input.min (or the window's lo) and was clamped
  step_clamped_high = 1u << 1,  // x was above input.max (or the window's hi) and was clamped
  step_rejected = 1u << 2,      // non-finite set-point, target or rate: previous x held, state untouched
  // Constant law: z is outside the model's reachable range (reachable_range.hpp) by more
  // than round-off; x is the inverse's best (clamped) answer, the model cannot follow.
  step_unreachable = 1u << 3,
  // Rate laws: this sample's weights cannot be inverted by the method (unsupported sign
  // pattern, a zero S_k, or ill-conditioned for classical): the last invertible set was kept.
  step_weights_held = 1u << 8,
  // Rate laws: this sample's rate was beyond the law's range (rate.max_rate): the weights
  // are held at those of max_rate (math.md §5.7).
  step_rate_beyond_range = 1u << 9,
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

// One sample's input. Only z is required: step({z}).
template <class T>
struct StepInput {
  T z = T(0);  // desired displacement
  // Preview: the next extremum of the desired trajectory at or after this sample
  // (target_known), or, when none is in view yet, the farthest value known. NaN: z.
  T target = std::numeric_limits<T>::quiet_NaN();
  bool target_known = false;
  // Rate laws: the rate of this sample; NaN takes it from the configured RateSource.
  T rate = std::numeric_limits<T>::quiet_NaN();
  // RateSource::desired_output: the displacement whose rate the weights follow, when z
  // carries corrections (feedback, learning) that are not motion; NaN: z.
  T rate_z = std::numeric_limits<T>::quiet_NaN();
  // This sample's input window (e.g. a slew window around the last command), clamped
  // like the input range so the model and the inverse follow the input applied.
  T lo = -std::numeric_limits<T>::infinity();
  T hi = std::numeric_limits<T>::infinity();
  // Added to the inverse's answer before the clamp (a feedback correction in input units,
  // docs/feedback.md); the model and the inverse follow the input applied, as after a clamp.
  T x_offset = T(0);
};

template <class T>
struct StepResult {
  T x = T(0);          // input to apply (volts), always within [input.min, input.max] and [lo, hi]
  T x_request = T(0);  // what the inverse asked for before clamping
  T z_model = T(0);    // displacement the model predicts for that input
  T rate = T(0);       // this sample's rate (0 for a constant law); the weights follow it
                       // within the law's range, and max_rate beyond (step_rate_beyond_range)
  std::uint32_t flags = step_ok;
};

template <class T, std::size_t N = dynamic_size, std::size_t M = dynamic_size, class Law = ConstantLaw<T, N>,
          std::size_t K = default_creep_capacity(N)>
class Compensator {
  static constexpr bool rate_law = Law::rate_dependent;
  // The affine law: its coefficients per sign-pattern interval of the rate (math.md §5.6).
  static constexpr bool interval_law = rate_law && is_affine_law<Law>::value;

 public:
  using value_type = T;
  using law_type = Law;
  static constexpr std::size_t play_capacity = N;
  static constexpr std::size_t dead_zone_capacity = M;

  // A rate-independent model (for a rate law: zero slopes, the default rate options).
  [[nodiscard]] Error configure(const ModelParams<T>& p, const CompensatorOptions<T>& opt = {}) {
    RateModelParams<T> rp;
    rp.model = p;
    return configure(rp, opt);
  }

  [[nodiscard]] Error configure(const RateModelParams<T>& p, const CompensatorOptions<T>& opt = {}) {
    const ModelParams<T>& m = p.model;
    if (Error e = validate_rate_model(p)) return e;  // every bound, the creep's and the rate law's too
    if (Error e = check_reachable_initial(m)) return e;
    if (Error e = validate_options(opt)) return e;
    if constexpr (rate_law) {
      if (Error e = validate_rate_options(p.rate)) return e;
      if (opt.method == Method::preview)
        return make_error(Errc::unsupported_method, "compensator.method", no_index, static_cast<double>(opt.method));
    }
    const std::size_t n = m.play_weights.size();
    if (!cond_.prepare(n)) return make_error(Errc::over_capacity, "play.weights", N, static_cast<double>(n));
    if constexpr (rate_law) {
      (void)path_.prepare(n);
      path_.first_zero = path_.first_positive = no_index;  // derived with the first weights
    }
    if (Error e = law_.configure(m.play_weights, p.rate_slopes)) return e;
    if constexpr (rate_law) {
      if (Error e = est_.configure(p.rate)) return e;
    }
    if (Error e = fwd_.configure(m.play_thresholds, m.play_initial)) return e;
    if (Error e = dz_.configure(m.dz_thresholds, m.dz_weights)) return e;
    if (Error e = invert_dead_zone(dz_, dz_inv_)) return e;
    if (Error e = creep_.configure(p.creep)) return e;
    for (Storage<T, N>* s : {&w_, &w_new_, &w_dom_, &w_inv_, &r_inv_, &q_, &tmp_dom_, &tmp_inv_, &tmp_rinv_})
      (void)resize_storage<T, N>(*s, n);
    opt_ = opt;
    source_ = p.rate.source;
    max_rate_ = p.rate.max_rate;
    input_min_ = m.input_min;
    input_max_ = m.input_max;

    // The weights at the initial rate must be invertible: the fallback of every sample.
    law_.weights(rate_law ? rate_in_law_range(p.rate.initial_rate, p.rate.max_rate) : T(0), Span<T>(w_new_));
    if (Error e = derive(Span<const T>(w_new_))) return e;
    for (std::size_t k = 0; k < n; ++k) {  // the inverse is configured with them below
      w_inv_[k] = tmp_inv_[k];
      r_inv_[k] = tmp_rinv_[k];
    }
    if constexpr (interval_law) {
      if (Error e = intervals_.configure(law_.base(), law_.slopes(), fwd_.thresholds(), opt.method,
                                         opt.allow_ill_conditioned, opt.c, opt.loop, input_min_, input_max_))
        return e;
    }
    if (opt.method == Method::singularity_free)
      for (std::size_t k = 0; k < m.play_initial.size(); ++k)
        if (m.play_initial[k] != T(0))
          return make_error(Errc::nonzero_initial_state, "play.initial", k, static_cast<double>(m.play_initial[k]));
    // The reachable outputs (at the initial weights for a rate law): the scale of every
    // round-off tolerance, and what a constant law can follow.
    y_range_ = reachable_pi_range<T, N>(fwd_.thresholds(), Span<const T>(w_), fwd_.initial(), input_min_, input_max_);
    z_range_ = reachable_output_range(y_range_, dz_);
    if (!(std::isfinite(z_range_.lo) && std::isfinite(z_range_.hi)))
      return make_error(Errc::overflows, "play.weights", no_index, static_cast<double>(z_range_.hi));
    const T z_scale = std::fmax(z_range_.span(), std::fmax(std::fabs(z_range_.lo), std::fabs(z_range_.hi)));
    reach_margin_ = T(1e-9) * z_scale;
    inexact_abs_ = opt.inexact_tolerance * z_scale;
    if (opt.method == Method::preview) {
      T u_bound = 0;
      for (std::size_t k = 0; k < cond_.first_zero; ++k)
        u_bound = std::fabs(cond_.cumulative[k]) > u_bound ? std::fabs(cond_.cumulative[k]) : u_bound;
      u_bound *= 2 * m.play_thresholds[cond_.first_zero];
      preview_.configure(opt.c, u_bound, std::fmax(y_range_.span(), std::fmax(std::fabs(y_range_.lo), std::fabs(y_range_.hi))));
    }

    // The inverse of the model the input is computed from (y- or y1-domain), eq (9),
    // from the initial play states.
    inverse_states<T>(Span<const T>(w_dom_), fwd_.initial(), Span<T>(q_));
    if (Error e = inv_.configure(Span<const T>(r_inv_), Span<const T>(w_inv_), Span<const T>(q_))) return e;
    if (opt.method == Method::preview) {
      inv_scratch_ = inv_;  // same parameters; only their states are overwritten (no allocation)
      fwd_scratch_ = fwd_;
      creep_scratch_ = creep_;
    }
    table_.configure(table_.points());  // its round-off tolerance from the initial points
    init_ = {w_, w_dom_, w_inv_, r_inv_, table_.points()};
    reset();
    return {};
  }

  // Back to the initial state: plays at their initial states, the weights at the initial
  // rate, Table I at x0, the preview counters cleared.
  void reset() noexcept {
    fwd_.reset();
    est_.reset();
    if constexpr (rate_law) {
      w_ = init_.w;
      w_dom_ = init_.w_dom;
      w_inv_ = init_.w_inv;
      r_inv_ = init_.r_inv;
      table_.update_points(init_.table);
      inv_.set_weights(Span<const T>(w_inv_));
      inv_.bank().set_thresholds(Span<const T>(r_inv_));
    }
    y_model_ = weighted_sum<T>(Span<const T>(w_), fwd_.state());
    y1_model_ = weighted_sum<T>(Span<const T>(w_dom_), fwd_.state());
    inv_.reset();
    table_.reset();
    preview_.reset();
    preview_status_ = {};
    rate_ = est_.rate();
    rate_fallbacks_ = 0;
    last_x_ = rest_input(input_min_, input_max_);
    creep_.relax(last_x_);  // at rest at the initial input
    z_reach_ = z_range_;
  }

  // The creep states at rest at input x (e.g. the actuator has been held at x).
  void relax_creep(T x) noexcept { creep_.relax(x); }

  // One sample: desired displacement -> input x within the input range and the window.
  // A clamped sample re-synchronises the inverse with the input actually applied.
  StepResult<T> step(const StepInput<T>& in) noexcept {
    StepResult<T> out;
    const T target = std::isnan(in.target) ? in.z : in.target;
    T v = T(0);
    if constexpr (rate_law) v = sample_rate(in);
    // Beyond the law's range the weights are those at max_rate (math.md §5.7); an infinite
    // rate is within that only for a bounded law.
    T v_law = v;
    if constexpr (rate_law) v_law = rate_in_law_range(v, max_rate_);
    if (!std::isfinite(in.z) || (opt_.method == Method::preview && !std::isfinite(target)) || !std::isfinite(v_law)) {
      out.x = last_x_;
      out.x_request = last_x_;
      out.rate = rate_;
      out.z_model = dz_.apply(y_model_ + creep_.output());
      out.flags = step_rejected;
      return out;
    }
    if constexpr (rate_law) {
      rate_ = v;
      out.rate = v;
      if (v_law != v) out.flags |= step_rate_beyond_range;
      law_.weights(v_law, Span<T>(w_new_));
      if (!derive_at(v_law)) out.flags |= step_weights_held;  // keeps the last valid set
      // The inverse plays (with this sample's r', w', committed into them) in the states
      // that match the forward plays for these weights (eq 9, y'0 map).
      resync_inverse();
    }
    const T creep = creep_.output();            // K_k: from the inputs before this one
    if constexpr (!rate_law) {
      // With creep, z = S[H[x] + K_k] reaches S[y_range + K_k] this sample (math.md §8.4).
      if (!creep_.empty()) z_reach_ = {dz_.apply(y_range_.lo + creep), dz_.apply(y_range_.hi + creep)};
      if (in.z > z_reach_.hi + reach_margin_ || in.z < z_reach_.lo - reach_margin_) out.flags |= step_unreachable;
    }
    const T y_desired = dz_inv_.apply(in.z);  // S^-1[z]
    const T y = y_desired - creep;            // what the hysteresis H must give
    T y_inv = y;
    if (opt_.method == Method::singularity_free) {
      y_inv = table_.map(y);
    } else if (opt_.method == Method::preview) {
      if constexpr (!rate_law) {
        ModelView view{*this};
        // The desired and its extremum in their own frame, the creep as H's offset: an
        // extremum keeps its identity while K_k moves (math.md §8.4).
        y_inv = preview_.map(y_desired, dz_inv_.apply(target), in.target_known, view, preview_status_, creep);
      }
    }
    T x = inv_.step(y_inv);
    if constexpr (!rate_law) {
      if (opt_.method == Method::preview && (x > input_max_ || x < input_min_)) {
        // Past the range end: the preview may reverse there into an overshoot instead.
        ModelView view{*this};
        const T y1_end = preview_.reverse_at_range_end(y_inv, view, preview_status_);
        if (y1_end != y_inv) {
          resync_inverse();  // undo the step
          x = inv_.step(y1_end);
        }
      }
    }
    out.x_request = x;
    const bool offset = in.x_offset != T(0) && std::isfinite(in.x_offset);
    if (offset) x += in.x_offset;
    x = clamp_input(x, input_min_, input_max_, in.lo, in.hi, out.flags);
    if (opt_.method == Method::preview) {
      fwd_.update_and_sum(x, w_.data(), w_dom_.data(), y_model_, y1_model_);  // the preview reads y1
    } else {
      y_model_ = fwd_.update_and_sum(x, w_.data());
    }
    if constexpr (!rate_law) {
      if (offset || (out.flags & (step_clamped_low | step_clamped_high))) resync_inverse();
    } else {
      if (source_ == RateSource::input) (void)est_.update(x);
    }
    creep_.advance(x);  // with the input applied
    last_x_ = x;
    out.x = x;
    out.z_model = dz_.apply(y_model_ + creep);
    if (opt_.method == Method::preview && std::fabs(out.z_model - in.z) > inexact_abs_)
      ++preview_status_.inexact_samples;
    return out;
  }

  // Shorthand: no preview, no window, the rate from the configured source.
  StepResult<T> step(T z_desired) noexcept {
    StepInput<T> in;
    in.z = z_desired;
    return step(in);
  }

  Method method() const noexcept { return opt_.method; }
  const CompensatorOptions<T>& options() const noexcept { return opt_; }
  T input_min() const noexcept { return input_min_; }
  T input_max() const noexcept { return input_max_; }
  std::size_t plays() const noexcept { return fwd_.size(); }
  std::size_t dead_zones() const noexcept { return dz_.size(); }
  static constexpr bool rate_dependent() noexcept { return rate_law; }
  RateSource rate_source() const noexcept { return source_; }
  T rate() const noexcept { return rate_; }  // the rate of the last sample
  // The law's range (rate.max_rate; infinity: unbounded): beyond it, step_rate_beyond_range.
  T max_rate() const noexcept { return max_rate_; }
  const Conditioning<T, N>& conditioning() const noexcept { return cond_; }
  const TableOnePoints<T>& table_one() const noexcept { return table_.points(); }
  // What the model can reach over its major loop (at the initial weights for a rate law).
  const ReachableRange<T>& reachable_z() const noexcept { return z_range_; }
  // What the last step() could reach: reachable_z() without creep; with creep the major
  // loop's y range shifted by that sample's creep output K_k, S[y_range + K_k] (§8.4).
  const ReachableRange<T>& reachable_z_now() const noexcept { return z_reach_; }
  const ReachableRange<T>& reachable_y() const noexcept { return y_range_; }
  // The round-off allowance of the reachable test (z beyond reachable_z_now() by more is
  // step_unreachable), and the input of the last sample (held on a rejected one).
  T reach_margin() const noexcept { return reach_margin_; }
  T last_input() const noexcept { return last_x_; }
  // The y-domain weights of the last sample (the law's at its rate).
  Span<const T> weights() const noexcept { return {w_.data(), w_.size()}; }
  // Weights of the model that is inverted: w (classical) or w2 (singularity-free, eq 13).
  Span<const T> inverted_weights() const noexcept { return {w_dom_.data(), w_dom_.size()}; }
  const PiOperator<T, N>& inverse_pi() const noexcept { return inv_; }
  const DeadZoneSet<T, M>& dead_zone_inverse() const noexcept { return dz_inv_; }
  // What the preview mapping could not track exactly (Method::preview).
  const PreviewStatus& preview_status() const noexcept { return preview_status_; }
  const Law& law() const noexcept { return law_; }
  const CreepBank<T, K>& creep() const noexcept { return creep_; }
  // The affine law: samples since reset() whose weights were derived by derive() (the
  // reference) because their S did not have the signs of their rate's interval (at or within
  // round-off of a breakpoint, a zero S_k, a non-finite S); every other sample took the
  // interval's coefficients. 0 for other laws.
  std::size_t rate_fallbacks() const noexcept { return rate_fallbacks_; }

 private:
  // The inverse plays' states from the forward plays' (eq 9, y'0 map): after a clamp, a
  // rate law's new weights, or a step to undo.
  void resync_inverse() noexcept {
    inverse_states<T>(Span<const T>(w_dom_), fwd_.state(), Span<T>(q_));
    inv_.bank().set_state(Span<const T>(q_));
  }

  // The rate this sample's weights follow: the caller's, or the configured source's.
  T sample_rate(const StepInput<T>& in) noexcept {
    if (!std::isnan(in.rate)) return in.rate;
    if (source_ == RateSource::desired_output && std::isfinite(in.z))
      return est_.update(std::isfinite(in.rate_z) ? in.rate_z : in.z);
    if (source_ == RateSource::input) return est_.rate();  // of the inputs applied so far
    return rate_;                                           // external: the last rate given
  }

  // Conditioning, transform (13), Table I points (12)/(14) and eq (9) for weights w.
  // Commits them only when the result is invertible; otherwise returns the reason and
  // leaves the previous set in place. noexcept, no allocation for a fixed capacity.
  Error derive(Span<const T> w) noexcept {
    analyse_conditioning<T, N>(w, opt_.zero_tolerance, cond_);
    const std::size_t n = w.size();
    TableOnePoints<T> pts = table_.points();
    if (opt_.method == Method::classical) {
      if (!opt_.allow_ill_conditioned)
        if (Error e = not_well_conditioned_error(cond_)) return e;
      for (std::size_t k = 0; k < n; ++k) tmp_dom_[k] = w[k];
    } else {
      if (Error e = sign_pattern_error(cond_)) return e;
      transform_weights<T, N>(cond_, opt_.c, Span<T>(tmp_dom_));
      if (opt_.method == Method::singularity_free) {
        if constexpr (rate_law) {
          // The path's play states hold while the sign pattern does: only the a_i follow w.
          if (!path_.matches(cond_.first_zero, cond_.first_positive))
            if (Error e = compute_table_one_path<T, N>(fwd_.thresholds(), cond_, opt_.loop, input_min_, input_max_,
                                                       path_))
              return e;
          table_one_points<T, N>(path_, w, opt_.c, pts);
        } else {
          if (Error e = compute_table_one<T, N>(fwd_.thresholds(), w, cond_, opt_.loop, opt_.c, input_min_,
                                                input_max_, pts))
            return e;
        }
      }
    }
    if (Error e = invert_and_commit(w)) return e;
    if (opt_.method == Method::singularity_free) table_.update_points(pts);
    return {};
  }

  // eq (9) of the inverted weights in tmp_dom_ (for y-domain weights w); commits w, them and
  // their inverse when every inverse weight and threshold is finite.
  Error invert_and_commit(Span<const T> w) noexcept {
    const std::size_t n = w.size();
    inverse_weights<T>(Span<const T>(tmp_dom_), fwd_.thresholds(), Span<T>(tmp_inv_), Span<T>(tmp_rinv_));
    for (std::size_t k = 0; k < n; ++k)
      if (!std::isfinite(tmp_inv_[k]) || !std::isfinite(tmp_rinv_[k]))
        return make_error(Errc::not_well_conditioned, "play.weights (S_k)", k,
                          static_cast<double>(cond_.cumulative[k]));
    commit(w);
    return {};
  }

  // The set in the scratch (tmp_dom_, tmp_inv_, tmp_rinv_) for weights w becomes the current
  // one: the inverse plays take r' and w' (before configure(), inv_ ignores them).
  void commit(Span<const T> w) noexcept {
    for (std::size_t k = 0; k < w.size(); ++k) {
      w_[k] = w[k];
      w_dom_[k] = tmp_dom_[k];
    }
    inv_.set_weights(Span<const T>(tmp_inv_));
    inv_.bank().set_thresholds(Span<const T>(tmp_rinv_));
  }

  // A rate law's set for this sample's weights w_new_ at rate v; false when the method
  // cannot invert them (the last set kept). The affine law takes its rate's interval
  // (derive_on_interval) unless that sample's S leaves the interval's signs.
  bool derive_at(T v) noexcept {
    if constexpr (interval_law) {
      const Derived d = derive_on_interval(v);
      if (d != Derived::fallback) return d == Derived::committed;
      ++rate_fallbacks_;
    }
    return !derive(Span<const T>(w_new_));
  }

  // derive(w_new_) for the affine law at rate v (math.md §5.6): v's interval gives the signs
  // of S, the pattern and Table I's points as affine functions of v; one pass over the plays
  // computes S (the same sums as analyse_conditioning), eq (13) and eq (9) (the sums and
  // divisions of inverse_weights), then checks that S's classification (§3.1) gives the
  // interval's signs. Bit for bit derive()'s set
  // but for the a_i, b_i (round-off of the affine form). `fallback` where the signs differ:
  // only derive() classifies that S.
  enum class Derived : std::uint8_t { committed, held, fallback };
  Derived derive_on_interval(T v) noexcept {
    const std::size_t j = intervals_.find(v);
    const auto& iv = intervals_.interval(j);
    const std::size_t n = w_new_.size();
    FusedSums f;
    // The interval's signs: a negative prefix k < m (a supported pattern) or any.
    const bool prefix = iv.pattern != SignPattern::unsupported;
    const std::size_t m = prefix ? iv.first_positive : 0;
    if (opt_.method == Method::classical) {
      if (prefix) {
        derive_plays<-1, true>(0, m, j, f);
        derive_plays<1, true>(m, n, j, f);
      } else {
        derive_plays<0, true>(0, n, j, f);
      }
    } else {
      if (prefix) {
        derive_plays<-1, false>(0, m, j, f);
        derive_plays<1, false>(m, n, j, f);
      } else {
        derive_plays<0, false>(0, n, j, f);
      }
    }
    // The interval's signs are S's classification iff every sign * S_k exceeds the zero
    // threshold (a non-finite S compares false or is caught by its last sum).
    cond_.zero_threshold = opt_.zero_tolerance * f.max_abs;
    if (!std::isfinite(f.s) || !(f.min_s2 > cond_.zero_threshold)) return Derived::fallback;
    cond_.pattern = iv.pattern;
    cond_.first_zero = iv.first_zero;
    cond_.first_positive = iv.first_positive;
    cond_.offending = iv.offending;
    if (!iv.invertible || f.finite != T(0)) return Derived::held;
    commit(Span<const T>(w_new_));
    if (opt_.method == Method::singularity_free) table_.update_points(iv.at_zero, iv.per_rate, v);
    return Derived::committed;
  }

  // The running sums of derive_on_interval's pass.
  struct FusedSums {
    T s = 0, max_abs = 0, min_s2 = std::numeric_limits<T>::infinity(), s2_prev = 0;  // S (§3.1)
    T sd = 0, sd_prev = 0, wr = 0;  // eq (9): the inverted weights' running sums
    T finite = 0;                   // 0, or NaN once a w' or r' is not finite
  };
  // Plays [from, to) of derive_on_interval's pass: S_k, its sign on interval j (kSign, or
  // the table's when 0), eq (13) (the identity when kClassical) and eq (9) into the scratch.
  template <int kSign, bool kClassical>
  void derive_plays(std::size_t from, std::size_t to, std::size_t j, FusedSums& sums) noexcept {
    // Locals and raw pointers: the stores into the scratch could alias members, so the
    // sums would otherwise travel through memory every play.
    const T* w = w_new_.data();
    const T* r = fwd_.thresholds().data();
    T* cumulative = cond_.cumulative.data();
    SlopeSign* signs = cond_.sign.data();
    T* dom = tmp_dom_.data();
    T* w_inv = tmp_inv_.data();
    T* r_inv = tmp_rinv_.data();
    FusedSums f = sums;
    for (std::size_t k = from; k < to; ++k) {
      f.s += w[k];
      cumulative[k] = f.s;
      f.max_abs = std::fabs(f.s) > f.max_abs ? std::fabs(f.s) : f.max_abs;
      const T sign = kSign == 0 ? intervals_.sign(k, j) : T(kSign);
      const T s2 = kSign == 1 ? f.s : (kSign == -1 ? -f.s : sign * f.s);  // |S_k| with that sign
      f.min_s2 = s2 < f.min_s2 ? s2 : f.min_s2;
      signs[k] = sign > T(0) ? SlopeSign::positive : SlopeSign::negative;
      const T wd = kClassical ? w[k] : s2 - f.s2_prev;  // eq (13)
      f.s2_prev = s2;
      dom[k] = wd;
      f.sd_prev = f.sd;
      f.sd += wd;
      f.wr += wd * r[k];
      const T wi = k == 0 ? T(1) / wd : inverse_weight(wd, f.sd, f.sd_prev);
      const T ri = k == 0 ? T(0) : inverse_threshold(f.sd, r[k], f.wr);
      w_inv[k] = wi;
      r_inv[k] = ri;
      f.finite += (wi - wi) + (ri - ri);
    }
    sums = f;
  }

  // The forward model as the preview mapping sees it (preview.hpp).
  struct ModelView {
    Compensator& c;
    // Play 0 has threshold 0, so its state is the last input.
    T x() const noexcept { return c.fwd_.state()[0]; }
    T input_min() const noexcept { return c.input_min_; }
    T input_max() const noexcept { return c.input_max_; }
    T y() const noexcept { return c.y_model_; }
    T y1() const noexcept { return c.y1_model_; }
    BranchAhead<T> ahead(T dir) const noexcept {
      return branch_ahead<T, N>(c.fwd_.thresholds(), c.fwd_.state(), x(), dir, c.cond_);
    }
    T y1_at(T x_to) noexcept {
      c.fwd_scratch_.set_state(c.fwd_.state());
      return c.fwd_scratch_.update_and_sum(x_to, c.w_dom_.data());
    }
    T reversal_overshoot(T s, T dir) noexcept {
      c.inv_scratch_.bank().set_state(c.inv_.bank().state());
      const T x_s = c.inv_scratch_.step(y1() + dir * s);
      c.fwd_scratch_.set_state(c.fwd_.state());
      c.fwd_scratch_.update(x_s);
      return branch_ahead<T, N>(c.fwd_scratch_.thresholds(), c.fwd_scratch_.state(), x_s, -dir, c.cond_).against;
    }
    // The creep forecast of the reversal placement (preview.hpp, math.md §8.4).
    bool has_creep() const noexcept { return !c.creep_.empty(); }
    T begin_overshoot(T s, T dir) noexcept {
      const T u = reversal_overshoot(s, dir);  // leaves the scratch inverse and plays at the reversal
      c.creep_scratch_.set_state(c.creep_.state());
      c.creep_scratch_.advance(c.fwd_scratch_.state()[0]);  // with the reversal's input
      return u;
    }
    T scratch_creep() const noexcept { return c.creep_scratch_.output(); }
    void scratch_overshoot(T y1_to) noexcept { c.creep_scratch_.advance(c.inv_scratch_.step(y1_to)); }
  };

  // What reset() restores for a rate law (the set derived at the initial rate).
  struct Initial {
    Storage<T, N> w{}, w_dom{}, w_inv{}, r_inv{};
    TableOnePoints<T> table{};
  };

  CompensatorOptions<T> opt_{};
  Law law_{};
  RateEstimator<T> est_{};
  RateSource source_ = RateSource::desired_output;
  Conditioning<T, N> cond_{};
  PlayBank<T, N> fwd_{};     // forward plays (thresholds r), driven by the applied x
  T y_model_ = T(0);         // y-domain output of fwd_ (w)
  T y1_model_ = T(0);        // output of the inverted model on fwd_ (w or w2); preview only
  Storage<T, N> w_{};        // y-domain weights
  Storage<T, N> w_new_{};    // the law's weights for this sample
  Storage<T, N> w_dom_{};    // weights of the inverted model (w or w2)
  Storage<T, N> w_inv_{};    // eq (9) weights w' of w_dom_ at configure() (then inv_ holds the current ones)
  Storage<T, N> r_inv_{};    // eq (9) thresholds r' at configure()
  Storage<T, N> q_{};        // inverse play states (y'0 map)
  Storage<T, N> tmp_dom_{}, tmp_inv_{}, tmp_rinv_{};  // scratch of derive()
  Initial init_{};
  struct NoPath {};
  // Rate law: Table I's path states for the current sign pattern (derive()).
  std::conditional_t<rate_law, TableOnePath<T, N>, NoPath> path_{};
  // The affine law: its sign-pattern intervals and their coefficients (derive_on_interval).
  std::conditional_t<interval_law, RateIntervals<T, N>, NoPath> intervals_{};
  T max_rate_ = std::numeric_limits<T>::infinity();
  std::size_t rate_fallbacks_ = 0;
  PiOperator<T, N> inv_{};   // inverse plays (r', w'), eq (9)
  DeadZoneSet<T, M> dz_{};
  DeadZoneSet<T, M> dz_inv_{};
  CreepBank<T, K> creep_{};  // creep operator K (math.md §8), driven by the applied x
  TableOneMapping<T> table_{};
  PreviewMapping<T> preview_{};
  PreviewStatus preview_status_{};
  // Scratch copies for the preview's look-ahead (configured once, states overwritten).
  PlayBank<T, N> fwd_scratch_{};
  PiOperator<T, N> inv_scratch_{};
  CreepBank<T, K> creep_scratch_{};  // the creep forecast of a reversal (states overwritten)
  ReachableRange<T> y_range_{}, z_range_{};
  ReachableRange<T> z_reach_{};  // the last step's reachable z (z_range_ shifted by K_k with creep)
  T reach_margin_ = T(0);  // round-off allowance of the reachable range
  T inexact_abs_ = T(0);   // inexact_tolerance x the z scale
  T rate_ = T(0);
  T input_min_ = T(0);
  T input_max_ = T(10);
  T last_x_ = T(0);
};

// The rate-dependent compensator of math.md §5: weights w_k(v) = alpha_k + beta_k v.
template <class T, std::size_t N = dynamic_size, std::size_t M = dynamic_size>
using RateCompensator = Compensator<T, N, M, AffineLaw<T, N>>;

}  // namespace pihyst
