#pragma once
// A bank of C independent compensators stepped one frame at a time: the actuators of a
// deformable mirror. Two kinds behind one interface: per-channel models (every channel its
// own model, all of the same n plays and m dead zones) or one shared model (one set of
// parameters, only the states per channel). Channel c computes what a Compensator with
// channel c's model and the bank's options computes (bit for bit, see below).
//
// Every channel is configured through a Compensator (all validation and derivation, Table I,
// eq (9), eq (13), the reachable range, happen there, once). For the constant law without
// creep (the usual mirror model) the bank then keeps only what a sample reads, in
// structure-of-arrays form, and steps vectors of channels side by side (one channel per
// lane): dead-zone inverse (eq 5 inverse), Table I's current row y1 = b + sigma (y - a),
// and the inverse plays (eq 1) with their weighted sum (eq 3) in the summation order of
// play_operator.hpp's detail::dot, so the lanes compute the single-channel step's
// operations. A lane that leaves its Table I row, is clamped or has a non-finite set-point
// takes the rare path: the single-channel objects' own code (DeadZoneSet::apply,
// TableOneMapping::map, update_plays_and_sum, clamp_input, inverse_states) for that channel.
// The forward plays are not kept: after a clamp their states before the sample are
// recovered from the inverse's (eq 9 is an involution: the inverse of (r', w', q) is
// (r, w, p), so p = y'0-map of q with w'), which is the one place where the bank differs
// from the single channel, by round-off (~1e-15 relative), until the plays forget it.
// A rate law or creep runs one Compensator per channel (the general path).
//
// Configuration allocates (std::vector, C is a run-time number); step() is noexcept, does
// not allocate and does bounded work per channel (n plays, m dead zones, at most one
// Table I walk of six rows).
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <utility>
#include <vector>

#include "pihyst/compensator.hpp"
#include "pihyst/lanes.hpp"

namespace pihyst {

// The largest C a bank accepts (an ELT M4 has ~5,000 actuators).
inline constexpr std::size_t max_bank_channels = std::size_t(1) << 16;

template <class T, std::size_t N, std::size_t M, class Law = ConstantLaw<T, N>,
          std::size_t K = default_creep_capacity(N)>
class CompensatorBank {
  static_assert(N != dynamic_size && M != dynamic_size, "a bank has fixed capacities");

 public:
  using value_type = T;
  using channel_type = Compensator<T, N, M, Law, K>;

  CompensatorBank() = default;
  CompensatorBank(const CompensatorBank&) = delete;  // the lanes point into its own storage
  CompensatorBank& operator=(const CompensatorBank&) = delete;
  CompensatorBank(CompensatorBank&&) noexcept = default;  // std::vector moves keep their storage
  CompensatorBank& operator=(CompensatorBank&&) noexcept = default;

  // Per-channel models: models.size() channels.
  [[nodiscard]] Error configure(Span<const ModelParams<T>> models, const CompensatorOptions<T>& opt = {}) {
    std::vector<RateModelParams<T>> rp(models.size());
    for (std::size_t c = 0; c < models.size(); ++c) rp[c].model = models[c];
    return configure(Span<const RateModelParams<T>>(rp), opt);
  }
  [[nodiscard]] Error configure(Span<const RateModelParams<T>> models, const CompensatorOptions<T>& opt = {}) {
    return build(models, models.size(), false, opt);
  }
  // One shared model, `channels` states.
  [[nodiscard]] Error configure_shared(const ModelParams<T>& model, std::size_t channels,
                                       const CompensatorOptions<T>& opt = {}) {
    RateModelParams<T> rp;
    rp.model = model;
    return configure_shared(rp, channels, opt);
  }
  [[nodiscard]] Error configure_shared(const RateModelParams<T>& model, std::size_t channels,
                                       const CompensatorOptions<T>& opt = {}) {
    return build(Span<const RateModelParams<T>>(&model, 1), channels, true, opt);
  }

  // One frame: z[c] -> x[c], flags[c] (StepFlag bits). Spans of another length than
  // channels() are refused (size_mismatch, nothing stepped). A non-finite z[c] flags that
  // channel step_rejected (its input held); the others run.
  [[nodiscard]] Error step(Span<const T> z, Span<T> x, Span<std::uint32_t> flags) noexcept {
    if (z.size() != c_ || x.size() != c_ || flags.size() != c_) {
      const std::size_t bad = z.size() != c_ ? z.size() : (x.size() != c_ ? x.size() : flags.size());
      return make_error(Errc::size_mismatch, z.size() != c_ ? "bank.frame.z" : (x.size() != c_ ? "bank.frame.x" : "bank.frame.flags"),
                        c_, static_cast<double>(bad));
    }
    if (c_ == 0) return make_error(Errc::empty, "bank.channels");
    if (general_) {
      for (std::size_t c = 0; c < c_; ++c) {
        const StepResult<T> r = s_.comps[c].step(z[c]);
        x[c] = r.x;
        flags[c] = r.flags;
      }
      return {};
    }
    (this->*kernel_)(z.data(), x.data(), flags.data());
    return {};
  }

  // Every channel back to its initial state (Compensator::reset()).
  void reset() noexcept {
    if (general_) {
      for (auto& cm : s_.comps) cm.reset();
      return;
    }
    std::copy(s_.q_init.begin(), s_.q_init.end(), h_.q);
    for (std::size_t c = 0; c < c_; ++c) {
      h_.last_x[c] = s_.last_x_init[pc(c)];
      if (sf_) {
        s_.tables[c].reset();
        store_row(c);
      }
    }
  }

  std::size_t channels() const noexcept { return c_; }
  bool shared() const noexcept { return shared_; }
  std::size_t plays() const noexcept { return n_; }
  std::size_t dead_zones() const noexcept { return m_; }
  // Whether the lane-parallel path runs (constant law, no creep), not one Compensator per channel.
  bool lanes() const noexcept { return c_ != 0 && !general_; }
  // Bytes a frame reads or writes per channel on the lane-parallel path (parameters
  // amortised over the channels for a shared model; set-point, input and flags included).
  std::size_t bytes_per_channel() const noexcept {
    const std::size_t per_param = (2 * n_ + 3 * m_ + 4) * sizeof(T);  // r', w', dead zones, reach, range
    const std::size_t state = (n_ + 1 + (sf_ ? 7 : 0)) * sizeof(T);   // q, last x, Table I row
    const std::size_t frame = 2 * sizeof(T) + sizeof(std::uint32_t);
    return state + frame + (shared_ ? (per_param + c_ - 1) / (c_ ? c_ : 1) : per_param);
  }
  const CompensatorOptions<T>& options() const noexcept { return opt_; }

 private:
  // Cold per-model data of the rare path: the dead-zone inverse, the forward thresholds
  // and the inverted model's weights (the clamp's resynchronisation).
  struct Cold {
    DeadZoneSet<T, M> dz_inv{};
    Storage<T, N> r{}, w_dom{};
  };
  struct State {
    // Lane-parallel path, [k * stride + c] for per-channel arrays, [k] when shared.
    std::vector<T> r_inv, w_inv, dz_shift, dz_floor, dz_ws, reach_hi, reach_lo, x_min, x_max, last_x_init;
    std::vector<T> q, q_init, last_x;                           // per channel
    std::vector<T> row_a, row_b, row_sigma, row_end, row_dir, row_tol, y_prev;  // Table I row, per channel
    std::vector<TableOneMapping<T>> tables;                     // per channel (singularity-free)
    std::vector<Cold> cold;                                     // per model
    std::vector<channel_type> comps;                            // general path
    // The lane-parallel path's per-channel arrays, one row of `stride` after another in
    // one block, the rows skewed by 5 cache lines so that the same channel's elements of
    // consecutive rows fall in different cache sets (a power-of-two row would put all of
    // them in one set, and loads behind stores of the same 4 KiB offset stall).
    std::vector<T> arena;
  };
  // Where the hot arrays are: rows of the arena ([k * stride + c]) or, for a shared
  // model's parameters, State's own vectors ([k]).
  struct Hot {
    T *r_inv = nullptr, *w_inv = nullptr, *dz_shift = nullptr, *dz_floor = nullptr, *dz_ws = nullptr;
    T *reach_hi = nullptr, *reach_lo = nullptr, *x_min = nullptr, *x_max = nullptr;
    T *q = nullptr, *last_x = nullptr;
    T *row_a = nullptr, *row_b = nullptr, *row_sigma = nullptr, *row_end = nullptr, *row_dir = nullptr,
      *row_tol = nullptr, *y_prev = nullptr;
  };

  std::size_t pc(std::size_t c) const noexcept { return shared_ ? 0 : c; }
  // A shared model's parameters are stored replicated, `splat_lanes` copies each (the
  // widest kernel's lanes), so that a kernel reads one as a plain vector load.
  static constexpr std::size_t splat_lanes = 32 / sizeof(T);
  std::size_t pi(std::size_t k, std::size_t c) const noexcept { return shared_ ? k * splat_lanes : k * stride_ + c; }

  Error build(Span<const RateModelParams<T>> models, std::size_t channels, bool shared,
              const CompensatorOptions<T>& opt) {
    if (channels == 0) return make_error(Errc::empty, "bank.channels", no_index, 0.0);
    if (channels > max_bank_channels)
      return make_error(Errc::over_capacity, "bank.channels", max_bank_channels, static_cast<double>(channels));
    if (models.empty()) return make_error(Errc::empty, "bank.models");
    if (opt.method != Method::singularity_free && opt.method != Method::classical)
      return make_error(Errc::unsupported_method, "compensator.method", no_index, static_cast<double>(opt.method));
    const std::size_t n = models[0].model.play_weights.size(), m = models[0].model.dz_weights.size();
    bool general = Law::rate_dependent;
    for (std::size_t i = 0; i < models.size(); ++i) {
      const ModelParams<T>& mp = models[i].model;
      Error e{};
      if (mp.play_weights.size() != n || mp.play_thresholds.size() != n)
        e = make_error(Errc::size_mismatch, "play.weights", n, static_cast<double>(mp.play_weights.size()));
      else if (mp.dz_weights.size() != m || mp.dz_thresholds.size() != m)
        e = make_error(Errc::size_mismatch, "dead_zone.weights", m, static_cast<double>(mp.dz_weights.size()));
      if (e) {
        e.axis = i;
        return e;
      }
      if (!models[i].creep.empty()) general = true;
    }
    State s;
    constexpr std::size_t line = 64 / sizeof(T);
    const std::size_t stride = (channels + line - 1) / line * line + 5 * line;
    const bool sf = opt.method == Method::singularity_free;
    if (general) {
      s.comps.resize(channels);
      for (std::size_t c = 0; c < channels; ++c)
        if (Error e = s.comps[c].configure(models[shared ? 0 : c], opt)) {
          e.axis = c;
          return e;
        }
    } else {
      const std::size_t np = shared ? 1 : channels;     // parameter sets
      const std::size_t ps = shared ? 1 : stride;       // their stride
      for (auto* v : {&s.r_inv, &s.w_inv}) v->assign(n * ps, T(0));
      for (auto* v : {&s.dz_shift, &s.dz_floor, &s.dz_ws}) v->assign(m * ps, T(0));
      for (auto* v : {&s.reach_hi, &s.reach_lo, &s.x_min, &s.x_max, &s.last_x_init}) v->assign(ps, T(0));
      s.q_init.assign(n * stride, T(0));
      s.last_x.assign(stride, T(0));
      if (sf) {
        for (auto* v : {&s.row_a, &s.row_b, &s.row_sigma, &s.row_end, &s.row_dir, &s.row_tol, &s.y_prev})
          v->assign(stride, T(0));
        s.tables.resize(channels);
      }
      s.cold.resize(np);
      auto probe = std::make_unique<channel_type>();
      for (std::size_t i = 0; i < np; ++i) {
        if (Error e = probe->configure(models[i], opt)) {
          e.axis = i;
          return e;
        }
        const channel_type& cm = *probe;
        const auto idx = [&](std::size_t k) { return shared ? k : k * stride + i; };
        const PlayBank<T, N>& inv = cm.inverse_pi().bank();
        for (std::size_t k = 0; k < n; ++k) {
          s.r_inv[idx(k)] = inv.thresholds()[k];
          s.w_inv[idx(k)] = cm.inverse_pi().weights()[k];
        }
        const DeadZoneSet<T, M>& dz = cm.dead_zone_inverse();
        for (std::size_t j = 0; j < m; ++j) {
          s.dz_shift[idx(j)] = dz.shifts()[j];
          s.dz_floor[idx(j)] = dz.floors()[j];
          s.dz_ws[idx(j)] = dz.weights()[j];
        }
        // As Compensator::step's test z > z_reach.hi + margin (no creep: z_reach is the range).
        s.reach_hi[idx(0)] = cm.reachable_z_now().hi + cm.reach_margin();
        s.reach_lo[idx(0)] = cm.reachable_z_now().lo - cm.reach_margin();
        s.x_min[idx(0)] = cm.input_min();
        s.x_max[idx(0)] = cm.input_max();
        s.last_x_init[idx(0)] = cm.last_input();
        Cold& cold = s.cold[i];
        cold.dz_inv = dz;
        (void)resize_storage<T, N>(cold.r, n);
        (void)resize_storage<T, N>(cold.w_dom, n);
        for (std::size_t k = 0; k < n; ++k) {
          cold.r[k] = models[i].model.play_thresholds[k];
          cold.w_dom[k] = cm.inverted_weights()[k];
        }
        for (std::size_t c = shared ? 0 : i; c < (shared ? channels : i + 1); ++c) {
          for (std::size_t k = 0; k < n; ++k) s.q_init[k * stride + c] = inv.state()[k];
          if (sf) s.tables[c].configure(cm.table_one());  // as Compensator::configure does
        }
      }
      s.q = s.q_init;
      s.last_x.assign(stride, T(0));
    }
    // Commit: nothing of a refused configuration is kept.
    s_ = std::move(s);
    h_ = {};
    if (!general) {
      // The arena: the per-channel rows in the order a block reads them.
      T** ptr[] = {&h_.r_inv, &h_.w_inv, &h_.dz_shift, &h_.dz_floor, &h_.dz_ws, &h_.reach_hi, &h_.reach_lo,
                   &h_.x_min, &h_.x_max, &h_.q, &h_.last_x, &h_.row_a, &h_.row_b, &h_.row_sigma,
                   &h_.row_end, &h_.row_dir, &h_.row_tol, &h_.y_prev};
      std::vector<T>* vec[] = {&s_.r_inv, &s_.w_inv, &s_.dz_shift, &s_.dz_floor, &s_.dz_ws, &s_.reach_hi, &s_.reach_lo,
                               &s_.x_min, &s_.x_max, &s_.q, &s_.last_x, &s_.row_a, &s_.row_b, &s_.row_sigma,
                               &s_.row_end, &s_.row_dir, &s_.row_tol, &s_.y_prev};
      constexpr std::size_t params = 9;  // r_inv .. x_max
      std::size_t rows = 0;
      for (std::size_t i = 0; i < 18; ++i)
        if (!(shared && i < params)) rows += vec[i]->size() / stride;
      s_.arena.assign(rows * stride, T(0));
      std::size_t at = 0;
      for (std::size_t i = 0; i < 18; ++i) {
        if (shared && i < params) {
          std::vector<T> wide(vec[i]->size() * splat_lanes);
          for (std::size_t k = 0; k < wide.size(); ++k) wide[k] = (*vec[i])[k / splat_lanes];
          *vec[i] = std::move(wide);
          *ptr[i] = vec[i]->data();  // [k * splat_lanes + l], small
          continue;
        }
        *ptr[i] = s_.arena.data() + at;
        std::copy(vec[i]->begin(), vec[i]->end(), s_.arena.data() + at);
        at += vec[i]->size();
        std::vector<T>().swap(*vec[i]);
      }
    }
    c_ = channels;
    n_ = n;
    m_ = m;
    stride_ = stride;
    shared_ = shared;
    general_ = general;
    sf_ = sf;
    opt_ = opt;
    kernel_ = pick_kernel();
    reset();
    return {};
  }

  // Table I's current row of channel c into the lanes' arrays.
  void store_row(std::size_t c) noexcept {
    const auto r = s_.tables[c].current_row();
    h_.row_a[c] = r.a_start;
    h_.row_b[c] = r.b_start;
    h_.row_sigma[c] = r.sigma;
    h_.row_end[c] = r.a_end;
    h_.row_dir[c] = r.dir;
    h_.row_tol[c] = r.turn_tolerance;
    h_.y_prev[c] = s_.tables[c].previous();
  }

  // One channel through the single-channel objects' code: the rare path and the tail.
  std::uint32_t step_channel(std::size_t c, T z, T& x_out) noexcept {
    const std::size_t p = pc(c);
    if (!std::isfinite(z)) {
      x_out = h_.last_x[c];
      return step_rejected;
    }
    std::uint32_t flags = step_ok;
    if (z > h_.reach_hi[p] || z < h_.reach_lo[p]) flags |= step_unreachable;
    const Cold& cold = s_.cold[p];
    const T y = cold.dz_inv.apply(z);
    T y1 = y;
    if (sf_) {
      s_.tables[c].set_previous(h_.y_prev[c]);
      y1 = s_.tables[c].map(y);
      store_row(c);
    }
    BoundedArray<T, N> q, q_old, r, w;
    (void)q.assign_zero(n_);
    (void)q_old.assign_zero(n_);
    (void)r.assign_zero(n_);
    (void)w.assign_zero(n_);
    for (std::size_t k = 0; k < n_; ++k) {
      q_old[k] = q[k] = h_.q[k * stride_ + c];
      r[k] = h_.r_inv[pi(k, c)];
      w[k] = h_.w_inv[pi(k, c)];
    }
    T x = update_plays_and_sum<T, N>(y1, r.data(), q.data(), w.data(), n_);
    x = clamp_input(x, h_.x_min[p], h_.x_max[p], -std::numeric_limits<T>::infinity(),
                    std::numeric_limits<T>::infinity(), flags);
    if (flags & (step_clamped_low | step_clamped_high)) {
      // Compensator::resync_inverse with the forward plays recovered from the inverse's
      // states before this sample (eq 9's y'0 map with w' inverts the map with w).
      BoundedArray<T, N> fwd;
      (void)fwd.assign_zero(n_);
      inverse_states<T>(Span<const T>(w.data(), n_), Span<const T>(q_old.data(), n_), Span<T>(fwd.data(), n_));
      for (std::size_t k = 0; k < n_; ++k) fwd[k] = play(x, cold.r[k], fwd[k]);
      inverse_states<T>(Span<const T>(cold.w_dom.data(), n_), Span<const T>(fwd.data(), n_), Span<T>(q.data(), n_));
    }
    for (std::size_t k = 0; k < n_; ++k) h_.q[k * stride_ + c] = q[k];
    h_.last_x[c] = x;
    x_out = x;
    return flags;
  }

#if defined(__GNUC__)
  template <class VC>
  [[gnu::always_inline]] static VC load(const T* p) noexcept {
    VC v;
    std::memcpy(&v, p, sizeof v);
    return v;
  }
  template <class VC>
  [[gnu::always_inline]] static void store(T* p, VC v) noexcept {
    std::memcpy(p, &v, sizeof v);
  }
  // A parameter of lanes c.. (a broadcast when the model is shared).
  // The lanes of a comparison's mask as bits (lane l: bit l): SSE's movmsk on x86, on
  // each 16-byte half of a wider mask (generic code: the ISA is the caller's).
  template <class Mask>
  [[gnu::always_inline]] static unsigned lane_bits(Mask mk) noexcept {
#if defined(__x86_64__) || defined(__i386__)
    typedef double D2 __attribute__((vector_size(16)));
    typedef float F4 __attribute__((vector_size(16)));
    if constexpr (sizeof(Mask) == 16 && sizeof(T) == 8) {
      return static_cast<unsigned>(__builtin_ia32_movmskpd(reinterpret_cast<D2>(mk)));
    } else if constexpr (sizeof(Mask) == 16 && sizeof(T) == 4) {
      return static_cast<unsigned>(__builtin_ia32_movmskps(reinterpret_cast<F4>(mk)));
    } else if constexpr (sizeof(Mask) == 32 && sizeof(T) == 8) {
      return lane_bits(__builtin_shufflevector(mk, mk, 0, 1)) | lane_bits(__builtin_shufflevector(mk, mk, 2, 3)) << 2;
    } else if constexpr (sizeof(Mask) == 32 && sizeof(T) == 4) {
      return lane_bits(__builtin_shufflevector(mk, mk, 0, 1, 2, 3)) |
             lane_bits(__builtin_shufflevector(mk, mk, 4, 5, 6, 7)) << 4;
    } else
#endif
    {
      unsigned b = 0;
      for (std::size_t l = 0; l < sizeof(Mask) / sizeof(T); ++l) b |= (mk[l] != 0 ? 1u : 0u) << l;
      return b;
    }
  }
  template <class VC, bool Shared>
  [[gnu::always_inline]] static VC param(const T* a, std::size_t k, std::size_t c, std::size_t stride) noexcept {
    if constexpr (Shared)
      return load<VC>(a + k * splat_lanes);  // replicated: a plain load
    else
      return load<VC>(a + k * stride + c);
  }

  // Channels c .. c + L - 1 side by side: the single-channel step's operations per lane
  // (DeadZoneSet::apply_n, TableOneMapping::map on its row, detail::plays_and_sum's play
  // update and summation order, clamp_input's tests); lanes that need more go to
  // step_channel() with their states untouched.
  // Inlined into run() and run_avx2(), so it is compiled for each one's instruction set.
  // `h`, `stride` and `m` are the caller's local copies: the vector stores (memcpy) may
  // alias anything, and members would be loaded again after each of them.
  template <class VC, bool Shared, bool SF, std::size_t Fixed>
  [[gnu::always_inline]] void block(const Hot& h, std::size_t stride, std::size_t m, std::size_t c, const T* zin, T* xout,
                                    std::uint32_t* fout) noexcept {
    constexpr std::size_t L = sizeof(VC) / sizeof(T);
    constexpr std::size_t W = vector_lanes<T>, H = W / 2;
    const std::size_t count = Fixed != 0 ? Fixed : n_;
    using Mask = decltype(VC{} < VC{});
    const VC zv = load<VC>(zin + c);
    const Mask finite = zv - zv == VC{};  // z - z is 0 for a finite z, NaN for inf or NaN
    const Mask unreachable = (zv > param<VC, Shared>(h.reach_hi, 0, c, stride)) | (zv < param<VC, Shared>(h.reach_lo, 0, c, stride));
    VC y{};
    for (std::size_t j = 0; j < M; ++j) {  // unrolled to the capacity, m of them run
      if (j == m) break;
      y = simd::mul_add<T>(param<VC, Shared>(h.dz_ws, j, c, stride),
                           simd::max<T>(zv - param<VC, Shared>(h.dz_shift, j, c, stride), param<VC, Shared>(h.dz_floor, j, c, stride)), y);
    }
    VC y1 = y, yp{};
    Mask rare = ~finite;
    if constexpr (SF) {
      const VC dir = load<VC>(h.row_dir + c);
      yp = load<VC>(h.y_prev + c);
      rare |= (dir * (y - load<VC>(h.row_end + c)) >= VC{}) |
              (dir * (y - yp) < -load<VC>(h.row_tol + c));
      y1 = load<VC>(h.row_b + c) + load<VC>(h.row_sigma + c) * (y - load<VC>(h.row_a + c));
    }
    VC qn[N];
    for (std::size_t k = 0; k < count; ++k) {
      const VC rv = param<VC, Shared>(h.r_inv, k, c, stride);
      qn[k] = simd::max<T>(y1 - rv, simd::min<T>(y1 + rv, load<VC>(h.q + k * stride + c)));  // eq (1)
    }
    // eq (3) in detail::dot's order.
    VC a0[W] = {}, a1[W] = {};
    std::size_t k = 0;
    for (; k + 2 * W <= count; k += 2 * W)
      for (std::size_t l = 0; l < W; ++l) {
        a0[l] = simd::mul_add<T>(param<VC, Shared>(h.w_inv, k + l, c, stride), qn[k + l], a0[l]);
        a1[l] = simd::mul_add<T>(param<VC, Shared>(h.w_inv, k + W + l, c, stride), qn[k + W + l], a1[l]);
      }
    if (k + W <= count) {
      for (std::size_t l = 0; l < W; ++l) a0[l] = simd::mul_add<T>(param<VC, Shared>(h.w_inv, k + l, c, stride), qn[k + l], a0[l]);
      k += W;
    }
    VC half[H > 0 ? H : 1] = {};
    if (H >= 2 && k + H <= count) {
      for (std::size_t l = 0; l < H; ++l) half[l] = simd::product<T>(param<VC, Shared>(h.w_inv, k + l, c, stride), qn[k + l]);
      k += H;
    }
    VC t{};
    for (; k < count; ++k) t = simd::mul_add<T>(param<VC, Shared>(h.w_inv, k, c, stride), qn[k], t);
    VC lanes_sum[W];
    for (std::size_t l = 0; l < W; ++l) lanes_sum[l] = a0[l] + a1[l];
    const VC x = detail::pairwise(lanes_sum) + (detail::pairwise(half) + t);
    rare |= ~(x >= param<VC, Shared>(h.x_min, 0, c, stride)) | (x > param<VC, Shared>(h.x_max, 0, c, stride));

    const unsigned rare_bits = lane_bits(rare);
    if (rare_bits == 0) {
      for (std::size_t j = 0; j < count; ++j) store<VC>(h.q + j * stride + c, qn[j]);
      if constexpr (SF) store<VC>(h.y_prev + c, y);
      store<VC>(h.last_x + c, x);
    } else {
      for (std::size_t j = 0; j < count; ++j) {
        T* qp = h.q + j * stride + c;
        store<VC>(qp, rare ? load<VC>(qp) : qn[j]);
      }
      if constexpr (SF) store<VC>(h.y_prev + c, rare ? yp : y);
      store<VC>(h.last_x + c, rare ? load<VC>(h.last_x + c) : x);
    }
    store<VC>(xout + c, x);
    typedef std::uint32_t Flags __attribute__((vector_size(L * sizeof(std::uint32_t))));
    const Flags fl = __builtin_convertvector(unreachable, Flags) & std::uint32_t(step_unreachable);
    std::memcpy(fout + c, &fl, sizeof fl);
    if (rare_bits != 0)
      for (std::size_t l = 0; l < L; ++l)
        if (rare_bits & (1u << l)) fout[c + l] = step_channel(c + l, zin[c + l], xout[c + l]);
  }

  template <class VC, bool Shared, bool SF, std::size_t Fixed>
  void run(const T* z, T* x, std::uint32_t* f) noexcept {
    constexpr std::size_t L = sizeof(VC) / sizeof(T);
    std::size_t c = 0;
    const Hot h = h_;
    const std::size_t stride = stride_, m = m_, end = c_;
    for (; c + L <= end; c += L) block<VC, Shared, SF, Fixed>(h, stride, m, c, z, x, f);
    for (; c < c_; ++c) f[c] = step_channel(c, z[c], x[c]);
  }
#if defined(__x86_64__) || defined(__i386__)
  // Runtime dispatch: a build for the x86-64 baseline (SSE2, 2 doubles a vector) runs
  // 4-double / 8-float vectors where the machine has AVX2. AVX2 without FMA: the products
  // round as the baseline's (no contraction), so the channels compute the same numbers.
  typedef T Wide __attribute__((vector_size(32)));
  template <bool Shared, bool SF, std::size_t Fixed>
  __attribute__((target("avx2"))) void run_avx2(const T* z, T* x, std::uint32_t* f) noexcept {
    std::size_t c = 0;
    const Hot h = h_;
    const std::size_t stride = stride_, m = m_, end = c_;
    for (; c + 32 / sizeof(T) <= end; c += 32 / sizeof(T)) block<Wide, Shared, SF, Fixed>(h, stride, m, c, z, x, f);
    for (; c < c_; ++c) f[c] = step_channel(c, z[c], x[c]);
  }
  static bool has_avx2() noexcept {
    __builtin_cpu_init();
    return simd_bytes < 32 && __builtin_cpu_supports("avx2");
  }
#endif
  using Lanes = simd::V<T>;
#endif

  void run_scalar(const T* z, T* x, std::uint32_t* f) noexcept {
    for (std::size_t c = 0; c < c_; ++c) f[c] = step_channel(c, z[c], x[c]);
  }

  using Kernel = void (CompensatorBank::*)(const T*, T*, std::uint32_t*);
  Kernel pick_kernel() const noexcept {
#if defined(__GNUC__)
    if constexpr (simd_lanes<T>) {
      const bool full = n_ == N;
#if defined(__x86_64__) || defined(__i386__)
      if (has_avx2()) {
        if (shared_) {
          if (sf_) return full ? &CompensatorBank::run_avx2<true, true, N> : &CompensatorBank::run_avx2<true, true, 0>;
          return full ? &CompensatorBank::run_avx2<true, false, N> : &CompensatorBank::run_avx2<true, false, 0>;
        }
        if (sf_) return full ? &CompensatorBank::run_avx2<false, true, N> : &CompensatorBank::run_avx2<false, true, 0>;
        return full ? &CompensatorBank::run_avx2<false, false, N> : &CompensatorBank::run_avx2<false, false, 0>;
      }
#endif
      if (shared_) {
        if (sf_) return full ? &CompensatorBank::run<Lanes, true, true, N> : &CompensatorBank::run<Lanes, true, true, 0>;
        return full ? &CompensatorBank::run<Lanes, true, false, N> : &CompensatorBank::run<Lanes, true, false, 0>;
      }
      if (sf_) return full ? &CompensatorBank::run<Lanes, false, true, N> : &CompensatorBank::run<Lanes, false, true, 0>;
      return full ? &CompensatorBank::run<Lanes, false, false, N> : &CompensatorBank::run<Lanes, false, false, 0>;
    }
#endif
    return &CompensatorBank::run_scalar;
  }

  State s_{};
  Hot h_{};
  std::size_t c_ = 0, n_ = 0, m_ = 0, stride_ = 0;
  bool shared_ = false, general_ = false, sf_ = false;
  CompensatorOptions<T> opt_{};
  Kernel kernel_ = &CompensatorBank::run_scalar;
};

}  // namespace pihyst
