#pragma once
// The singularity-free transform of Tan et al.: the y-domain model is mapped to a
// y1-domain PI model with the same plays whose slopes are |S_k| (c where S_k = 0),
// eq (13); Table I maps y to y1 along the major loop, with the points of eq (12)
// and (14). The y1-domain model is always invertible by eq (9).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <vector>

#include "pihyst/conditioning.hpp"
#include "pihyst/error.hpp"
#include "pihyst/play_operator.hpp"
#include "pihyst/span.hpp"

namespace pihyst {

// eq (13), 0-based: S2_k = |S_k| where S_k != 0, c where S_k = 0; w2_k = S2_k - S2_{k-1}.
template <class T, std::size_t N>
void transform_weights(const Conditioning<T, N>& cond, T c, Span<T> w2) noexcept {
  T prev = 0;
  for (std::size_t k = 0; k < cond.size(); ++k) {
    const T s2 = cond.sign[k] == SlopeSign::zero ? c : std::fabs(cond.cumulative[k]);
    w2[k] = s2 - prev;
    prev = s2;
  }
}

// The major loop the Table I mapping is built for: input from `bottom` (x6) to
// `top` (x3). A NaN top means the paper's default 2 r_n (capped at input.max).
template <class T>
struct MajorLoop {
  T bottom = T(0);
  T top = std::numeric_limits<T>::quiet_NaN();
};

// x_i, a_i (y at x_i) and b_i (y1 at x_i) for i = 0..8, Fig. 8-9.
template <class T>
struct TableOnePoints {
  std::array<T, 9> x{};
  std::array<T, 9> a{};
  std::array<T, 9> b{};
};

// eq (14): b from a, x and c.
template <class T>
constexpr std::array<T, 9> table_one_b(const std::array<T, 9>& a, const std::array<T, 9>& x, T c) noexcept {
  std::array<T, 9> b{};
  const T flat = c * (x[2] - x[1]);
  b[0] = 0;
  b[1] = -a[1];
  b[2] = b[1] + flat;
  b[3] = b[2] + (a[3] - a[2]);
  b[4] = b[3] - (a[4] - a[3]);
  b[5] = b[4] - 2 * flat;
  b[6] = b[5] + (a[6] - a[5]);
  b[7] = b[6] - (a[7] - a[6]);
  b[8] = b[7] + 2 * flat;
  return b;
}

// The play states at the Table I points x_0..x_8 of eq (12), along 0 -> x3 -> x6 -> x8
// from the virgin state. They depend on the thresholds, the loop and where the sign
// pattern of S turns (first_zero, first_positive), not on the weights: a rate law keeps
// them while the pattern holds and re-derives only the a_i (eq 3) from them.
template <class T, std::size_t N>
struct TableOnePath {
  std::array<T, 9> x{};
  std::array<Storage<T, N>, 9> p{};  // p[i]: the n play states at x_i
  std::size_t first_zero = no_index, first_positive = no_index;  // the pattern they are for
  bool matches(std::size_t z, std::size_t m) const noexcept { return z == first_zero && m == first_positive; }
  bool prepare(std::size_t n) {
    for (auto& s : p)
      if (!resize_storage<T, N>(s, n)) return false;
    return true;
  }
};

// eq (12): the x_i and the play states along the path, for thresholds r and the
// conditioning `cond` (pattern well_conditioned or nonpositive_prefix). `path` must be
// prepared to r.size(). noexcept, no allocation.
template <class T, std::size_t N>
[[nodiscard]] Error compute_table_one_path(Span<const T> r, const Conditioning<T, N>& cond, MajorLoop<T> loop,
                                           T input_min, T input_max, TableOnePath<T, N>& path) noexcept {
  const std::size_t n = r.size();
  const std::size_t m = cond.first_positive;
  path.first_zero = path.first_positive = no_index;
  if (Error e = sign_pattern_error(cond)) return e;
  if (m >= n) return make_error(Errc::unsupported_sign_pattern, "play.weights (S_k)", n - 1, 0.0);
  const T top = std::isnan(loop.top) ? std::min(2 * r[n - 1], input_max) : loop.top;
  const T bottom = loop.bottom;
  auto& x = path.x;
  x[0] = 0;
  x[1] = cond.first_zero < m ? r[cond.first_zero] : r[m];
  x[2] = r[m];
  x[3] = top;
  x[4] = top - 2 * x[1];
  x[5] = top - 2 * x[2];
  x[6] = bottom;
  x[7] = bottom + 2 * x[1];
  x[8] = bottom + 2 * x[2];
  if (!std::isfinite(top) || top > input_max || !(top > x[2]))  // a default top is named as one
    return make_error(Errc::bad_major_loop,
                      std::isnan(loop.top) ? "singularity_free.loop_top (not given: its default min(2 x the last play "
                                             "threshold, input.max); give it)"
                                           : "singularity_free.loop_top",
                      no_index, static_cast<double>(top));
  if (!std::isfinite(bottom) || bottom < input_min || !(top - bottom >= 2 * x[2]))
    return make_error(Errc::bad_major_loop, "singularity_free.loop_bottom", no_index, static_cast<double>(bottom));
  // Between consecutive points the input is monotone, and plays are rate-independent,
  // so one update per point is exact.
  for (std::size_t i = 0; i < 9; ++i)
    for (std::size_t k = 0; k < n; ++k) path.p[i][k] = play(x[i], r[k], i == 0 ? T(0) : path.p[i - 1][k]);
  path.first_zero = cond.first_zero;
  path.first_positive = m;
  return {};
}

// The a_i (y at x_i, eq 3 with the y-domain weights w) and b_i (eq 14) from a path.
template <class T, std::size_t N>
void table_one_points(const TableOnePath<T, N>& path, Span<const T> w, T c, TableOnePoints<T>& out) noexcept {
  out.x = path.x;
  for (std::size_t i = 0; i < 9; ++i) out.a[i] = weighted_sum<T, N>(w, Span<const T>(path.p[i].data(), w.size()));
  out.b = table_one_b(out.a, out.x, c);
}

// eq (12) and the a_i along 0 -> x3 -> x6 -> x8 from the virgin state, then eq (14).
// `r` are the play thresholds, `w` the y-domain weights, `cond` their conditioning
// (pattern well_conditioned or nonpositive_prefix). Allocates for dynamic N (tools).
template <class T, std::size_t N>
[[nodiscard]] Error compute_table_one(Span<const T> r, Span<const T> w, const Conditioning<T, N>& cond,
                                      MajorLoop<T> loop, T c, T input_min, T input_max,
                                      TableOnePoints<T>& out) noexcept {
  TableOnePath<T, N> path;
  if (!path.prepare(r.size())) return make_error(Errc::over_capacity, "play.weights", N, static_cast<double>(r.size()));
  if (Error e = compute_table_one_path<T, N>(r, cond, loop, input_min, input_max, path)) return e;
  table_one_points<T, N>(path, w, c, out);
  return {};
}

// Table I as a state machine. Which row applies depends on where the desired
// trajectory has been, not only on y: the path is
//   virgin fall [a0,a1] -> (flat) -> virgin rise [a2,a3] -> overshoot [a3,a4] -> (flat)
//   -> fall [a5,a6] -> undershoot [a6,a7] -> (flat) -> rise [a8,a3] -> overshoot ...
// On each row y1 = b_start + sigma (y - a_start), sigma = -1 where the slope is negative.
// A flat part is crossed in one step (y1 jumps from b1 to b2: any x there gives the
// same y). An overshoot row ends when y reaches its end or turns back; a monotone row
// ends when y passes its end.
template <class T>
class TableOneMapping {
 public:
  enum class Row : std::uint8_t { virgin_fall, virgin_rise, top_overshoot, fall, bottom_undershoot, rise };

  void configure(const TableOnePoints<T>& pts) noexcept {
    pts_ = pts;
    T scale = 0;
    for (T a : pts.a) scale = std::fabs(a) > scale ? std::fabs(a) : scale;
    turn_tolerance_ = T(64) * std::numeric_limits<T>::epsilon() * scale;
    reset();
  }
  // New points for the same path (the weights changed, e.g. with the rate), keeping the
  // row, the previous y and the tolerance: the state machine stays where the trajectory is.
  void update_points(const TableOnePoints<T>& pts) noexcept { pts_ = pts; }
  // The same for an affine law's points at rate v (rate_intervals.hpp): the x_i of `at_zero`,
  // a_i = at_zero.a_i + v per_rate.a_i, b_i likewise.
  void update_points(const TableOnePoints<T>& at_zero, const TableOnePoints<T>& per_rate, T v) noexcept {
    pts_.x = at_zero.x;
    for (std::size_t i = 0; i < 9; ++i) {
      pts_.a[i] = at_zero.a[i] + v * per_rate.a[i];
      pts_.b[i] = at_zero.b[i] + v * per_rate.b[i];
    }
  }
  void reset() noexcept {
    row_ = Row::virgin_fall;
    y_prev_ = pts_.a[0];
  }

  T map(T y) noexcept {
    // At most one full cycle of rows can be crossed in one sample.
    const Spec* s = &kRows[static_cast<std::size_t>(row_)];
    for (int guard = 0; guard < 6; ++guard) {
      const T ahead = s->dir * (y - pts_.a[s->end]);
      // y "turns back" only by more than round-off of the loop's scale: a set-point of
      // 1e-16 at the virgin start is no turn (it would mirror the whole virgin dip).
      const bool done = s->overshoot ? (ahead >= T(0) || s->dir * (y - y_prev_) < -turn_tolerance_) : (ahead > T(0));
      if (!done) break;
      row_ = s->next;
      s = &kRows[static_cast<std::size_t>(row_)];
      y_prev_ = pts_.a[s->start];
    }
    y_prev_ = y;
    return pts_.b[s->start] + s->sigma * (y - pts_.a[s->start]);
  }

  Row row() const noexcept { return row_; }
  const TableOnePoints<T>& points() const noexcept { return pts_; }

  // What map() reads while the trajectory stays on the current row: y1 = b_start +
  // sigma (y - a_start), and the row holds while dir (y - a_end) < 0 and, on an overshoot
  // row, dir (y - y_prev) >= -turn_tolerance (infinite on a monotone row). A caller that
  // evaluates that test itself (many channels side by side, compensator_bank.hpp) calls
  // map() only where it fails, after set_previous() with the y it holds.
  struct RowConstants {
    T a_start, b_start, sigma, a_end, dir, turn_tolerance;
  };
  RowConstants current_row() const noexcept {
    const Spec& s = kRows[static_cast<std::size_t>(row_)];
    return {pts_.a[s.start], pts_.b[s.start], s.sigma, pts_.a[s.end], s.dir,
            s.overshoot ? turn_tolerance_ : std::numeric_limits<T>::infinity()};
  }
  T previous() const noexcept { return y_prev_; }
  void set_previous(T y) noexcept { y_prev_ = y; }

 private:
  struct Spec {
    std::uint8_t start;  // index of a_i/b_i the row starts at
    std::uint8_t end;    // index of a_i the row ends at
    T sigma;             // slope of y1 against y on the row
    T dir;               // +1 where y rises along the row, -1 where it falls
    bool overshoot;      // a negative-slope row (ends at its end or where y turns)
    Row next;
  };
  // The rows of Table I, indexed by Row (a table, not a switch, on the per-sample path).
  static constexpr Spec kRows[6] = {
      {0, 1, T(-1), T(-1), true, Row::virgin_rise},        // virgin_fall
      {2, 3, T(1), T(1), false, Row::top_overshoot},       // virgin_rise
      {3, 4, T(-1), T(1), true, Row::fall},                // top_overshoot
      {5, 6, T(1), T(-1), false, Row::bottom_undershoot},  // fall
      {6, 7, T(-1), T(-1), true, Row::rise},               // bottom_undershoot
      {8, 3, T(1), T(1), false, Row::top_overshoot},       // rise
  };

  TableOnePoints<T> pts_{};
  T turn_tolerance_ = T(0);  // 64 eps x max |a_i| of the configured points
  Row row_ = Row::virgin_fall;
  T y_prev_ = T(0);
};

}  // namespace pihyst
