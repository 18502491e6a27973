#pragma once
// Exact inverse for non-periodic motion (math.md section 4), beyond the paper.
//
// Along every input branch the y1-domain output advances by the total variation of y
// (plus c per unit of input across flat parts), so y1 is monotone between input
// reversals. A branch that starts by reversing first moves y *against* the new input
// direction by the overshoot U, then holds for the flat travel F (zero slopes), then
// follows the input. To reach a desired extremum E exactly the input must reverse
// when the output passes E - dir U(at the reversal point): that needs the next
// extremum ahead (preview). The mapping here works sample by sample and re-anchors on
// the model's actual output every sample, so an infeasible segment never makes it
// drift.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

#include "pihyst/conditioning.hpp"
#include "pihyst/span.hpp"

namespace pihyst {

// What the output does as the input keeps moving in one direction from a state:
// first `against` (output travel opposite to the input direction), then `flat`
// (input travel with zero slope), then it follows the input.
template <class T>
struct BranchAhead {
  T against = T(0);
  T flat = T(0);
};

// delta_k = input travel after which play k starts to move, for input direction dir:
// dir * (p_k - x) + r_k, clipped at 0 (already moving). Plays join in index order for
// reachable states, so slope S_k applies over [delta_k, delta_(k+1)).
template <class T, std::size_t N>
BranchAhead<T> branch_ahead(Span<const T> r, Span<const T> p, T x, T dir, const Conditioning<T, N>& cond) noexcept {
  const std::size_t z = cond.first_zero, m = cond.first_positive;
  auto delta = [&](std::size_t k) {
    const T d = dir * (p[k] - x) + r[k];
    return d > T(0) ? d : T(0);
  };
  BranchAhead<T> out;
  if (m == 0) return out;
  T prev = delta(0);
  for (std::size_t k = 0; k < m; ++k) {
    const T next = k + 1 < r.size() ? delta(k + 1) : prev;
    const T travel = next > prev ? next - prev : T(0);
    if (k < z) {
      out.against += std::fabs(cond.cumulative[k]) * travel;
    } else {
      out.flat += travel;
    }
    prev = next > prev ? next : prev;
  }
  return out;
}

// Counters of what could not be tracked exactly (never silent).
struct PreviewStatus {
  std::uint64_t reversals = 0;            // input reversals placed
  std::uint64_t inexact_samples = 0;      // samples where the model output missed the set-point
  std::uint64_t infeasible_segments = 0;  // swings smaller than their overshoot
  std::uint64_t late_reversals = 0;       // extremum known too late to reverse in time
  // Samples whose input crossed an overshoot the set-point did not follow: between two
  // samples the output moved against the desired direction (the virgin-start dip when
  // the desired does not dip, or the aftermath of an infeasible or late reversal).
  std::uint64_t unfollowed_overshoots = 0;
  // Samples whose set-point lay past the end of the overshoot that follows a reversal at
  // the input range's end: beyond the farthest the model reaches after the trajectory so
  // far (e.g. a bottom below what the preceding top leaves reachable).
  std::uint64_t unreachable_samples = 0;
};

// The y -> y1 mapping with preview, as a state machine over input branches.
// `Model` is the compensator's view of its forward model (see compensator.hpp):
//   T x(), T input_min(), T input_max() the last input and its range
//   T y() / T y1()                     outputs at the current state
//   BranchAhead<T> ahead(T dir)        from the current state, input moving in dir
//   T reversal_overshoot(T s, T dir)   overshoot U if the y1-branch advances by s (in
//                                      dir) from the current state and then reverses
//   T y1_at(T x)                       y1 if the input moved from the current state to x
//   bool has_creep()                   whether H shares the output with a creep term
//   T begin_overshoot(T s, T dir)      scratch copies reverse at y1 advance s (in dir): the
//                                      inverse, the plays and the creep states after that
//                                      input; returns the overshoot U of that reversal
//   T scratch_creep()                  the creep output of the scratch states
//   void scratch_overshoot(T y1)       the scratch inverse steps to y1, the scratch creep
//                                      states advance with its input
template <class T>
class PreviewMapping {
 public:
  // c: eq (13) slope for zero S_k; u_bound: an upper bound of any overshoot U
  // (max_{k<z} |S_k| * 2 r_z), which lets most samples skip the look-ahead; scale: the
  // span of the model's reachable y, which every round-off tolerance is relative to (so
  // the counters do not depend on the unit of z).
  void configure(T c, T u_bound, T scale) noexcept {
    c_ = c;
    u_bound_ = u_bound;
    scale_ = scale > T(0) ? scale : T(1);
    tol_ = T(1024) * std::numeric_limits<T>::epsilon() * scale_;
  }
  void reset() noexcept {
    dir_ = T(1);
    overshooting_ = false;
    started_ = false;
    target_ = T(0);
    target_known_ = false;
    departed_ = false;
    offset_ = T(0);
    y_d_ = y_d_prev_ = step_d_ = T(0);
    threshold_ahead_ = false;
    k_at_target_ = T(0);
    at_range_end_ = false;
  }

  // y_d: desired y (after the inverse dead zone). target: the next extremum of y_d at or
  // after this sample (y domain); target_known false means no extremum is in view yet
  // (target is then the farthest value seen, in the current direction). offset: what H
  // must leave to another term this sample (the creep output K_k, math.md §8.4): H tracks
  // y_d - offset. y_d and target stay in the desired's own frame, so an extremum keeps
  // its identity while the offset moves (comparing shifted values would see a new
  // extremum every sample); the geometry (overshoot, reversal threshold) uses the
  // shifted values, the offset of this sample.
  // Returns the y1 set-point for the inverse of the y1-domain model.
  template <class Model>
  T map(T y_d, T target, bool target_known, Model& model, PreviewStatus& status, T offset = T(0)) noexcept {
    const T y_a = model.y();
    const T y1_a = model.y1();
    offset_ = offset;
    const T yh = y_d - offset;  // what H must give this sample
    step_d_ = started_ ? y_d - y_d_prev_ : T(0);  // the desired's step into this sample
    y_d_prev_ = y_d_ = y_d;
    if (!started_) {
      // First branch: move with the desired output, unless the input sits at an end
      // of its range; then the desired may be the start of that branch's overshoot
      // (the virgin dip: rising input first lowers y), which is followed exactly.
      started_ = true;
      yh_prev_ = yh;
      const T want = target - offset >= y_a ? T(1) : T(-1);
      dir_ = model.x() <= model.input_min() ? T(1) : (model.x() >= model.input_max() ? T(-1) : want);
      overshooting_ = want != dir_ && model.ahead(dir_).against > T(0);
      target_ = target;
      target_known_ = target_known;
      departed_ = false;
    }
    const BranchAhead<T> ahead = model.ahead(dir_);
    const T s_turn = ahead.against + c_ * ahead.flat;  // y1 travel until y follows the input
    const T y_turn = y_a - dir_ * ahead.against;       // y where it starts to follow
    const T d = dir_;
    if (overshooting_) {
      if (target == target_) {  // y_d still heads for the extremum we overshoot towards
        if (y_d == target_) k_at_target_ = offset;  // the extremum sampled: its creep output
        const T want = -d * (yh - y_a);
        if (want < -tol_) {
          // The desired H output turned back before the overshoot ended, the extremum
          // itself unchanged: the offset moved (creep keeps going after an extremum or
          // on its plateau). H follows it on the input's branch from here: what is left
          // of the overshoot is crossed within this step, and the extremum, already
          // reached, is not aimed for again (departed_).
          yh_prev_ = yh;
          overshooting_ = false;
          departed_ = true;
          threshold_ahead_ = false;
          const T s = s_turn + positive(d * (yh - y_turn));
          return y1_a + d * s;
        }
        yh_prev_ = yh;
        if (at_range_end_ && want > ahead.against + tol_) ++status.unreachable_samples;
        return y1_a + d * (want < T(0) ? T(0) : (want > ahead.against ? ahead.against : want));
      }
      yh_prev_ = yh;
      // y_d passed it: from here y follows the input. What is left of the overshoot is
      // crossed within one step; it is only unfollowed if it ends away from that
      // extremum (the desired reached it between two samples otherwise).
      // (In H's frame the extremum is E - K at E: the creep output of the sample that was
      // the extremum, or, between samples, the forecast the reversal was placed for.)
      if (std::fabs(y_turn - (target_ - k_at_target_)) > tol_) note_unfollowed(ahead, status);
      if (at_range_end_ && d * (yh - y_turn) < -tol_) ++status.unreachable_samples;  // still short of its end
      overshooting_ = false;
      departed_ = false;
      threshold_ahead_ = false;
      target_ = target;
      target_known_ = target_known;
      const T s = s_turn + positive(d * (yh - y_turn));
      return y1_a + d * place_reversal(s, s_turn, y_turn, false, false, model, status);
    }
    if (departed_) {
      // The extremum target_ is behind us (see above): a new one replaces it, not a turn.
      if (target != target_ || target_known != target_known_) {
        departed_ = false;
        threshold_ahead_ = false;
        target_ = target;
        target_known_ = target_known;
      }
    }
    bool passed = !departed_ && target_known_ && target != target_;  // y_d turned at target_
    bool came_into_view = target_known && !target_known_;
    if (!passed && !departed_) {
      if (target != target_ || target_known != target_known_) threshold_ahead_ = false;
      target_ = target;
      target_known_ = target_known;
    }
    if ((!target_known_ || departed_) && d * (yh - yh_prev_) < -tol_) {
      // No extremum in view (no preview, or the one in view already behind us) and the
      // desired H output turned: its extremum was the previous sample (too late).
      target_ = yh_prev_ + offset;
      target_known_ = true;
      departed_ = false;
      passed = true;
      came_into_view = true;
    }
    yh_prev_ = yh;
    const T s = s_turn + positive(d * (yh - y_turn));
    note_unfollowed(ahead, status);
    // Behind the start of the branch that left a range-end overshoot: no input reaches it.
    if (at_range_end_ && !passed && !(ahead.against > tol_) && d * (yh - y_a) < -tol_) ++status.unreachable_samples;
    if (departed_) return y1_a + d * s;
    return y1_a + d * place_reversal(s, s_turn, y_turn, passed, came_into_view, model, status);
  }

  // y1 = map()'s result asks for an input past the end of the range (the caller checks,
  // so this costs nothing on other samples). Where reversing at the end has an
  // overshoot, the input reverses there and the overshoot carries the output on in the
  // same direction: returns the y1 of the range end (a trajectory that ends inside an
  // overshoot, e.g. 0 -> 10 -> 9.95 V on the Section III-D plant, is reachable only so).
  // Otherwise returns y1 unchanged: the set-point is out of reach and the caller clamps.
  template <class Model>
  T reverse_at_range_end(T y1, Model& model, PreviewStatus& status) noexcept {
    if (overshooting_) {  // a reversal is placed past the end: the input reverses at the end
      at_range_end_ = true;
      return y1;
    }
    const T x_end = dir_ > T(0) ? model.input_max() : model.input_min();
    const T y1_end = model.y1_at(x_end);
    const T s = dir_ * (y1 - model.y1()), s_end = dir_ * (y1_end - model.y1());
    if (!(s > s_end + tol_) || s_end < T(0)) return y1;
    if (!(model.reversal_overshoot(s_end, dir_) > tol_)) return y1;
    ++status.reversals;
    dir_ = -dir_;
    overshooting_ = true;
    at_range_end_ = true;
    threshold_ahead_ = false;
    k_at_target_ = offset_;
    return y1_end;
  }

  T direction() const noexcept { return dir_; }
  bool overshooting() const noexcept { return overshooting_; }

 private:
  static T positive(T v) noexcept { return v > T(0) ? v : T(0); }

  // Advancing past the turning point of a branch whose overshoot is still ahead: the
  // output moves against the desired between two samples.
  void note_unfollowed(const BranchAhead<T>& ahead, PreviewStatus& status) const noexcept {
    if (ahead.against > tol_) ++status.unfollowed_overshoots;
  }



  // The creep output at the extremum if the input reverses at y1 advance s_rev this
  // sample (math.md §8.4): the overshoot must end on E - K at E, not on E - K now. The
  // scratch copies reverse at s_rev and then follow the overshoot sample by sample, with
  // the desired continuing at its last step until it reaches E; each sample the creep
  // output K_i of the inputs so far, H = y_d,i - K_i, and the input that gives it.
  // Exact when the desired moves in equal steps to its extremum (ramps); at most
  // forecast_samples samples ahead (bounded work), farther the creep is taken as now.
  template <class Model>
  T creep_at_extremum(T s_rev, T s_turn, T y_turn, Model& model) const noexcept {
    const T v = dir_ * step_d_, left = dir_ * (target_ - y_d_);
    if (!(v > tol_) || !(left > T(0))) return offset_;
    const T n = left / v;  // samples from this one to the extremum (E between samples: fractional)
    if (!(n <= T(forecast_samples))) return offset_;
    const T u = model.begin_overshoot(s_rev, dir_);
    const T h_rev = y_turn + dir_ * (s_rev - s_turn);  // H at the reversal (it follows the input there)
    const T y1_rev = model.y1() + dir_ * s_rev;
    T k_prev = offset_;
    for (int i = 1;; ++i) {
      const T k_i = model.scratch_creep();  // K of sample k + i
      if (T(i) >= n) return k_prev + (n - T(i - 1)) * (k_i - k_prev);
      const T w = dir_ * (y_d_ + T(i) * step_d_ - k_i - h_rev);  // how far into the overshoot
      model.scratch_overshoot(y1_rev - dir_ * (w < T(0) ? T(0) : (w > u ? u : w)));
      k_prev = k_i;
    }
  }

  // Approaching target_ in direction dir_ with planned y1 advance s. The reversal is
  // due where the output reaches E - K_E - dir U(s_rev), U being the overshoot of
  // reversing at s_rev and K_E the creep output at the extremum (creep_at_extremum; K
  // now without creep or forecast). h(s) = s - s_turn - dir (E - K_E - y_turn) + U(s)
  // increases with s (U does not decrease along a branch), so its root is bracketed and
  // found by regula falsi (Illinois); U is piecewise linear, so this is exact in a few
  // steps. K_E depends a little on where the reversal is: a fixed point of at most
  // forecast_passes forecasts, each from the last root.
  template <class Model>
  T place_reversal(T s, T s_turn, T y_turn, bool passed, bool came_into_view, Model& model,
                   PreviewStatus& status) noexcept {
    if (!target_known_) return s;
    const bool forecast = !passed && model.has_creep();
    T k_e = forecast ? creep_at_extremum(s, s_turn, y_turn, model) : offset_;
    T base = s_turn + dir_ * (target_ - k_e - y_turn);  // target_ in H's frame at the extremum
    if (!passed && s - base + u_bound_ < T(0)) {  // far from any threshold
      threshold_ahead_ = true;
      return s;
    }
    auto h = [&](T v) { return v - base + model.reversal_overshoot(v, dir_); };
    T s_rev = s, k_last = k_e, f_last = T(0);
    for (int pass = 0;; ++pass) {
      T hi = s, h_hi = h(s);
      if (h_hi < T(0)) {
        if (!passed) {  // threshold not reached this sample
          threshold_ahead_ = true;
          return s;
        }
        // y_d turned at E between two samples: reverse at E's threshold (one inexact sample)
        hi = base > s ? base : s;  // h(base) = U(base) >= 0 brackets the root
        h_hi = h(hi);
      }
      const T h_lo0 = h(s_turn);
      if (h_lo0 >= T(0)) {
        // Threshold already behind the turning point: reverse as early as possible. Where
        // it was ahead at the last sample of this branch, only the creep's output moved it
        // (between two samples, by more than the forecast saw): no segment was infeasible.
        if (pass == 0) {
          if (came_into_view) {
            ++status.late_reversals;
          } else if (!threshold_ahead_) {
            ++status.infeasible_segments;
          }
        }
        s_rev = s_turn;
      } else {
        s_rev = root(h, s_turn, h_lo0, hi, h_hi);
      }
      if (!forecast || pass + 1 >= forecast_passes) break;
      // K_E = g(k): the forecast from the root placed for k. g contracts (its slope is the
      // creep's share of one sample's input step), so secant steps on g(k) - k converge
      // in a few passes.
      const T g = creep_at_extremum(s_rev, s_turn, y_turn, model), f = g - k_e;
      if (std::fabs(f) <= tol_) break;
      T k_new = g;
      if (pass > 0 && f != f_last) k_new = k_e - f * (k_e - k_last) / (f - f_last);
      k_last = k_e;
      f_last = f;
      k_e = k_new;
      base = s_turn + dir_ * (target_ - k_e - y_turn);
    }
    ++status.reversals;
    dir_ = -dir_;
    overshooting_ = true;
    at_range_end_ = false;
    threshold_ahead_ = false;
    k_at_target_ = k_e;
    return s_rev;
  }

  // The root of an increasing h in (lo, hi), h(lo) < 0 <= h(hi): regula falsi (Illinois).
  template <class H>
  T root(H& h, T lo, T h_lo, T hi, T h_hi) const noexcept {
    T s_rev = hi;
    int side = 0;
    for (int it = 0; it < 60; ++it) {
      s_rev = (lo * h_hi - hi * h_lo) / (h_hi - h_lo);
      if (!(s_rev > lo && s_rev < hi)) s_rev = T(0.5) * (lo + hi);
      const T hv = h(s_rev);
      if (hv == T(0) || hi - lo <= std::numeric_limits<T>::epsilon() * (scale_ + std::fabs(hi))) break;
      if (hv > T(0)) {
        hi = s_rev;
        h_hi = hv;
        if (side == 1) h_lo *= T(0.5);
        side = 1;
      } else {
        lo = s_rev;
        h_lo = hv;
        if (side == -1) h_hi *= T(0.5);
        side = -1;
      }
    }
    return s_rev;
  }

  // Bounds of the creep forecast (real-time: fixed work per sample).
  static constexpr int forecast_samples = 64;  // samples ahead, each one inverse step and one creep step
  static constexpr int forecast_passes = 6;    // forecasts per placed reversal, at most

  T c_ = T(1);
  T u_bound_ = T(0);
  T scale_ = T(1);
  // round-off of the model's scale: an overshoot left over from an exact reversal, a
  // turn of the set-points on a flat branch
  T tol_ = T(1024) * std::numeric_limits<T>::epsilon();
  T dir_ = T(1);
  bool overshooting_ = false;
  bool started_ = false;
  T target_ = T(0);  // in the desired's frame (see map())
  bool target_known_ = false;
  bool departed_ = false;  // target_ was reached and left while still in view (creep)
  T offset_ = T(0);        // this sample's offset of H's frame
  T yh_prev_ = T(0);       // the previous sample's desired H output
  T y_d_ = T(0), y_d_prev_ = T(0);  // the desired (its own frame), this sample and the last
  T step_d_ = T(0);                 // y_d_ - y_d_prev_
  bool threshold_ahead_ = false;    // the last placement on this branch found the reversal ahead
  T k_at_target_ = T(0);            // the creep output at the extremum the overshoot heads for
  bool at_range_end_ = false;       // the overshoot followed a reversal at the input range's end
};

}  // namespace pihyst
