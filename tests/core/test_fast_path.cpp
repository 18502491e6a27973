// The vectorised per-sample path (lanes.hpp) against a straightforward
// reference written here: serial sums in index order, std::max/std::min plays, branchy
// dead zones, Table I as a switch, and for the rate law every sample's weights, eq (13),
// eq (9), the Table I points (played along the path) and the y'0 map recomputed from
// scratch. Only the summation order differs, so x agrees to round-off: 1e-12 V on a
// 0-10 V input (double eps is 2.2e-16; sums of 12-128 terms of magnitude <= 50 lose at
// most ~1e-13), 2e-4 V for float (eps 1.2e-7 times the same growth).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

#include <pihyst/compensator.hpp>
#include <pihyst/paper.hpp>

namespace {

using pihyst::Span;

template <class T>
T serial_dot(const std::vector<T>& w, const std::vector<T>& p) {
  T y = 0;
  for (std::size_t k = 0; k < w.size(); ++k) y += w[k] * p[k];
  return y;
}

template <class T>
T serial_plays(T x, const std::vector<T>& r, std::vector<T>& p, const std::vector<T>& w) {
  for (std::size_t k = 0; k < r.size(); ++k) p[k] = std::max(x - r[k], std::min(x + r[k], p[k]));
  return serial_dot(w, p);
}

template <class T>
T dead_zones(T y, const std::vector<T>& d, const std::vector<T>& w) {
  T z = 0;
  for (std::size_t j = 0; j < d.size(); ++j) z += w[j] * (d[j] > 0 ? std::max(y - d[j], T(0)) : y);
  return z;
}

// eq (9), serially: w'_0 = 1/w_0, w'_k = -w_k/(S_k S_{k-1}), r'_k = S_k r_k - sum_{j<=k} w_j r_j.
template <class T>
void eq9(const std::vector<T>& w, const std::vector<T>& r, std::vector<T>& wi, std::vector<T>& ri) {
  T s = 0, sp = 0, wr = 0;
  wi.resize(w.size());
  ri.resize(w.size());
  for (std::size_t k = 0; k < w.size(); ++k) {
    s += w[k];
    wr += w[k] * r[k];
    wi[k] = k == 0 ? 1 / w[0] : -w[k] / (s * sp);
    ri[k] = k == 0 ? 0 : s * r[k] - wr;
    sp = s;
  }
}

// The straightforward singularity-free compensator (constant or affine law, one sign
// pattern: S_0 < 0, S_k > 0 after, as in the bench model).
template <class T>
class Reference {
 public:
  Reference(const pihyst::ModelParams<double>& m, std::vector<T> beta, T tau, T period)
      : beta_(std::move(beta)), tau_(tau), dt_(period) {
    for (double v : m.play_thresholds) r_.push_back(static_cast<T>(v));
    for (double v : m.play_weights) alpha_.push_back(static_cast<T>(v));
    std::vector<T> dd, dw;
    for (double v : m.dz_thresholds) dd.push_back(static_cast<T>(v));
    for (double v : m.dz_weights) dw.push_back(static_cast<T>(v));
    dz_d_ = dd;
    dz_w_ = dw;
    eq9(dw, dd, dzi_w_, dzi_d_);
    top_ = std::min(2 * r_.back(), static_cast<T>(m.input_max));
    lo_ = static_cast<T>(m.input_min);
    hi_ = static_cast<T>(m.input_max);
    p_.assign(r_.size(), 0);
    derive(0);
    T scale = 0;
    for (T a : a_) scale = std::max(scale, std::fabs(a));
    tol_ = 64 * std::numeric_limits<T>::epsilon() * scale;
    y_prev_ = a_[0];
    q_.assign(r_.size(), 0);
  }

  // Returns x.
  T step(T z) {
    if (!beta_.empty()) {
      if (have_prev_) rate_ += (tau_ > 0 ? 1 - std::exp(-dt_ / tau_) : T(1)) * (std::fabs(z - z_prev_) / dt_ - rate_);
      have_prev_ = true;
      z_prev_ = z;
      derive(rate_);
      resync();
    }
    const T y = dead_zones(z, dzi_d_, dzi_w_);
    T x = serial_plays(table(y), ri_, q_, wi_);
    const bool clamped = x < lo_ || x > hi_;
    x = std::min(std::max(x, lo_), hi_);
    serial_plays(x, r_, p_, w_);
    if (clamped) resync();
    return x;
  }

 private:
  void derive(T v) {
    w_.resize(r_.size());
    for (std::size_t k = 0; k < r_.size(); ++k) w_[k] = alpha_[k] + (beta_.empty() ? T(0) : beta_[k] * v);
    // eq (13): S2 = |S|, w2_k = S2_k - S2_{k-1}; Table I points (12) by playing the path.
    w2_.resize(w_.size());
    T s = 0, prev = 0;
    for (std::size_t k = 0; k < w_.size(); ++k) {
      s += w_[k];
      w2_[k] = std::fabs(s) - prev;
      prev = std::fabs(s);
    }
    eq9(w2_, r_, wi_, ri_);
    const T x1 = r_[1];
    const T xs[9] = {0, x1, x1, top_, top_ - 2 * x1, top_ - 2 * x1, 0, 2 * x1, 2 * x1};
    std::vector<T> pp(r_.size(), 0);
    for (int i = 0; i < 9; ++i) {
      xi_[i] = xs[i];
      a_[i] = serial_plays(xs[i], r_, pp, w_);
    }
    const T flat = 0;  // no zero slopes here: x1 = x2
    b_[0] = 0;
    b_[1] = -a_[1];
    b_[2] = b_[1] + flat;
    b_[3] = b_[2] + (a_[3] - a_[2]);
    b_[4] = b_[3] - (a_[4] - a_[3]);
    b_[5] = b_[4] - 2 * flat;
    b_[6] = b_[5] + (a_[6] - a_[5]);
    b_[7] = b_[6] - (a_[7] - a_[6]);
    b_[8] = b_[7] + 2 * flat;
  }
  // eq (9) y'0 map, serially: q_k = S_k p_k + sum_{j>k} w_j p_j.
  void resync() {
    for (std::size_t k = 0; k < p_.size(); ++k) {
      T s = 0, tail = 0;
      for (std::size_t j = 0; j <= k; ++j) s += w2_[j];
      for (std::size_t j = k + 1; j < p_.size(); ++j) tail += w2_[j] * p_[j];
      q_[k] = s * p_[k] + tail;
    }
  }
  T table(T y) {
    for (int guard = 0; guard < 6; ++guard) {
      int start, end, next;
      T dir;
      bool over;
      switch (row_) {
        case 0: start = 0, end = 1, next = 1, dir = -1, over = true; break;
        case 1: start = 2, end = 3, next = 2, dir = 1, over = false; break;
        case 2: start = 3, end = 4, next = 3, dir = 1, over = true; break;
        case 3: start = 5, end = 6, next = 4, dir = -1, over = false; break;
        case 4: start = 6, end = 7, next = 5, dir = -1, over = true; break;
        default: start = 8, end = 3, next = 2, dir = 1, over = false; break;
      }
      (void)start;
      const T ahead = dir * (y - a_[end]);
      if (!(over ? (ahead >= 0 || dir * (y - y_prev_) < -tol_) : ahead > 0)) break;
      row_ = next;
      static constexpr int starts[6] = {0, 2, 3, 5, 6, 8};
      y_prev_ = a_[starts[row_]];
    }
    static constexpr int starts[6] = {0, 2, 3, 5, 6, 8};
    static constexpr T sigma[6] = {-1, 1, -1, 1, -1, 1};
    y_prev_ = y;
    return b_[starts[row_]] + sigma[row_] * (y - a_[starts[row_]]);
  }

  std::vector<T> r_, alpha_, beta_, w_, w2_, wi_, ri_, p_, q_, dz_d_, dz_w_, dzi_d_, dzi_w_;
  T a_[9]{}, b_[9]{}, xi_[9]{};
  T top_ = 0, lo_ = 0, hi_ = 0, tol_ = 0, y_prev_ = 0;
  int row_ = 0;
  T tau_, dt_, rate_ = 0, z_prev_ = 0;
  bool have_prev_ = false;
};

// n plays over 0-10 V with S_0 < 0 and every later S_k > 0 (bench/bench_models.hpp's shape).
pihyst::ModelParams<double> model_of(std::size_t n, std::vector<double>& r, std::vector<double>& w) {
  r.clear();
  w.clear();
  for (std::size_t k = 0; k < n; ++k) {
    r.push_back(k == 0 ? 0.0 : 0.05 + 4.95 * static_cast<double>(k - 1) / static_cast<double>(n - 2));
    w.push_back(k == 0 ? -1.6 : (k == 1 ? 2.2 : 3.0 / static_cast<double>(n)));
  }
  pihyst::ModelParams<double> m = pihyst::paper::sec3d_model();
  m.play_thresholds = r;
  m.play_weights = w;
  return m;
}

// Ramps between turning points 0.5-9.5 V, through the model (so every Table I row occurs).
std::vector<double> ramp_set_points(const pihyst::ModelParams<double>& m, std::size_t samples) {
  pihyst::PiModel<double> model;
  EXPECT_FALSE(model.configure(m));
  const double turns[] = {9.5, 2.0, 7.0, 4.0, 8.5, 0.5, 6.0, 3.0};
  std::vector<double> z;
  double x = 0;
  for (std::size_t t = 0; z.size() < samples; ++t) {
    const std::size_t steps = 150 + 37 * (t % 5);
    for (std::size_t k = 1; k <= steps; ++k) z.push_back(model.step(x + (turns[t % 8] - x) * static_cast<double>(k) / static_cast<double>(steps)));
    x = turns[t % 8];
  }
  return z;
}

template <class T, class Comp>
double worst_dx(Comp& comp, Reference<T>& ref, const std::vector<double>& z) {
  double worst = 0;
  for (double zd : z) {
    const T zt = static_cast<T>(zd);
    worst = std::max(worst, std::fabs(static_cast<double>(comp.step(zt).x) - static_cast<double>(ref.step(zt))));
  }
  return worst;
}

template <class T, std::size_t N>
void check_constant_law(std::size_t n, double tol) {
  std::vector<double> r, w;
  const auto m = model_of(n, r, w);
  const auto z = ramp_set_points(m, 6000);
  pihyst::Compensator<T, N, 3> comp;
  pihyst::ModelParams<T> mt;
  std::vector<T> rt(r.begin(), r.end()), wt(w.begin(), w.end());
  std::vector<T> dd(m.dz_thresholds.begin(), m.dz_thresholds.end()), dw(m.dz_weights.begin(), m.dz_weights.end());
  mt.play_thresholds = rt;
  mt.play_weights = wt;
  mt.dz_thresholds = dd;
  mt.dz_weights = dw;
  mt.input_min = T(m.input_min);
  mt.input_max = T(m.input_max);
  ASSERT_FALSE(comp.configure(mt));
  Reference<T> ref(m, {}, T(0), T(1e-4));
  EXPECT_LE(worst_dx<T>(comp, ref, z), tol) << "n = " << n << ", capacity " << N;
}

TEST(FastPath, ConstantLawMatchesTheSerialReference) {
  check_constant_law<double, 12>(12, 1e-12);     // filled to the capacity: compile-time loops
  check_constant_law<double, 128>(12, 1e-12);    // below it: run-time loops
  check_constant_law<double, 128>(128, 1e-12);
  check_constant_law<double, 13>(13, 1e-12);     // a scalar tail after the vectors
  check_constant_law<double, pihyst::dynamic_size>(12, 1e-12);
  check_constant_law<float, 12>(12, 2e-4);
  check_constant_law<float, 128>(128, 2e-4);
}

TEST(FastPath, RateLawMatchesTheSerialReference) {
  for (std::size_t n : {12u, 128u}) {
    std::vector<double> r, w;
    const auto m = model_of(n, r, w);
    const auto z = ramp_set_points(m, 6000);
    std::vector<double> beta(n, 0.0);
    beta[0] = 1e-3;  // w_0 rises with the rate (<= ~500 µm/s here): S_0 stays < 0, S_k > 0 after
    pihyst::RateModelParams<double> rp;
    rp.model = m;
    rp.rate_slopes = beta;
    rp.rate.time_constant = 2e-3;
    rp.rate.sample_period = 1e-4;
    pihyst::RateCompensator<double, 128, 3> comp;
    ASSERT_FALSE(comp.configure(rp));
    Reference<double> ref(m, beta, 2e-3, 1e-4);
    EXPECT_LE(worst_dx<double>(comp, ref, z), 1e-12) << "n = " << n;
  }
}

// A bank filled to its capacity runs loops of compile-time length (vector blocks, a half
// block, a scalar tail, each present or not by n); they must round exactly as the
// run-time-length loops do, for every n and both types, also where the target fuses
// multiply-adds (lanes.hpp's mul_add): equality, no tolerance. Sums, fused play updates
// and dead zones, on states and weights of mixed sign from a fixed generator.
template <class T, std::size_t Cap>
void check_capacity_rounds_alike() {
  std::uint32_t seed = 12345u + static_cast<std::uint32_t>(Cap);
  auto uniform = [&seed](double lo, double hi) {
    seed = seed * 1664525u + 1013904223u;
    return static_cast<T>(lo + (hi - lo) * static_cast<double>(seed >> 8) / 16777216.0);
  };
  // storage of 64 for every n (the run-time loops' unused blocks then stay in bounds)
  std::vector<T> r(64), w(64), w2(64), s_fixed(64), s_run(64), d(64);
  for (std::size_t k = 0; k < Cap; ++k) {
    r[k] = static_cast<T>(0.4 * static_cast<double>(k));
    w[k] = uniform(-2, 2);
    w2[k] = uniform(-2, 2);
    s_fixed[k] = s_run[k] = uniform(-1, 1);
    d[k] = k == 0 ? T(0) : static_cast<T>(0.7 * static_cast<double>(k));
  }
  // the run-time length hidden from the optimiser, as a user's model size is
  volatile std::size_t hidden = Cap;
  const std::size_t n = hidden;
  pihyst::DeadZoneSet<T, Cap> dz_fixed;
  pihyst::DeadZoneSet<T> dz_run;
  ASSERT_FALSE(dz_fixed.configure(Span<const T>(d.data(), Cap), Span<const T>(w2.data(), Cap)));
  ASSERT_FALSE(dz_run.configure(Span<const T>(d.data(), n), Span<const T>(w2.data(), n)));
  for (int i = 0; i < 400; ++i) {
    const T x = uniform(-12, 12);
    const T a = pihyst::update_plays_and_sum<T, Cap>(x, r.data(), s_fixed.data(), w.data(), Cap);
    const T b = pihyst::update_plays_and_sum<T>(x, r.data(), s_run.data(), w.data(), n);
    ASSERT_EQ(a, b) << "n = " << Cap << ", sample " << i;
    const T sum_fixed = pihyst::weighted_sum<T, Cap>(Span<const T>(w2.data(), Cap), Span<const T>(s_fixed.data(), Cap));
    const T sum_run = pihyst::weighted_sum<T>(Span<const T>(w2.data(), n), Span<const T>(s_run.data(), n));
    ASSERT_EQ(sum_fixed, sum_run) << "n = " << Cap << ", sample " << i;
    ASSERT_EQ(dz_fixed.apply(a), dz_run.apply(a)) << "n = " << Cap << ", sample " << i;
  }
}

template <class T, std::size_t... Ns>
void check_capacities(std::index_sequence<Ns...>) {
  (check_capacity_rounds_alike<T, Ns + 1>(), ...);
}

TEST(FastPath, CompileTimeLengthLoopsRoundAsRunTimeLengthLoops) {
  check_capacities<double>(std::make_index_sequence<40>{});  // n = 1 ... 40: every block shape
  check_capacities<float>(std::make_index_sequence<40>{});
}

}  // namespace
