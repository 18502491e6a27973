#pragma once
// Iterative learning control for a periodic set-point of P samples (docs/feedback.md):
//   u_(j+1)[k] = Q( u_j[k] + gamma (L e_j)[k + delta] )
// gamma the learning gain, delta the phase lead (samples), Q a zero-phase low-pass: a
// symmetric FIR of 2h + 1 taps (windowed sinc, Hann window, unit DC gain), applied
// circularly over the period. L the learning filter: the identity (the P-type law), or the
// inverse of the plant's resonance G(s) = w0^2 / (s^2 + 2 zeta w0 s + w0^2) (model-inversion
// ILC, Tien, Zou & Devasia 2005; Bristow, Tharayil & Alleyne 2006):
//   1/G = 1 + (2 zeta / w0) s + s^2 / w0^2,
// by central differences, a non-causal 3-tap FIR (possible because the whole previous
// period is stored), scaled so that it is exact at w0:
//   (L e)[n] = e[n] + a (e[n+1] - 2 e[n] + e[n-1]) + b (e[n+1] - e[n-1]),
//   a = 1 / (4 sin^2(w0 T / 2)),  b = zeta / sin(w0 T)
// (its response 1 - 4 a sin^2(wT/2) + 2 j b sin(wT) equals 1/G(j w0) at w0; unit DC gain).
// With L, Q may pass the resonance: L G is then close to 1 there instead of peaking at
// 1/(2 zeta) with -90 degrees.
// The filtering is spread over the period as the errors arrive: the error of sample k
// completes (L e)[k - l] (l = 1 with L, 0 without), that completes
// v[k - l - delta] = u[k - l - delta] + gamma (L e)[k - l], and then
// u[k - l - delta - h] = sum_i c_i v[k - l - delta - h + i] is final (its window is
// complete), so each sample does O(taps) work and u keeps one array: an entry is rewritten
// after its last use in this period and before its first use in the next.
//
// Learning only on samples the caller marks (the loop: tracking samples with a valid
// reading); reset() on a trajectory change; hold() (a fault) or a per-period rms error that
// grows by more than growth_tolerance three periods in a row pauses learning and keeps the
// correction (counted, resumed by reset() or resume()).
// Capacity: the longest period (P <= Capacity), or dynamic_size (sized at configure()).
// configure() validates (fields "ilc.*") and may allocate (dynamic size only); correction()
// and learn() are noexcept and allocation-free.
#include <cmath>
#include <cstddef>
#include <cstdint>

#include "pihyst/error.hpp"
#include "pihyst/storage.hpp"

namespace pihyst::control {

template <class T>
struct IlcOptions {
  std::size_t period_samples = 0;  // P
  T gain = T(0.5);                 // gamma, in (0, 2]
  std::size_t lead_samples = 1;    // delta, < P
  std::size_t q_taps = 63;         // 2h + 1, odd, 1 (Q = identity) .. max_q_taps
  T q_cutoff_hz = T(500);          // Q's -6 dB frequency, below Nyquist (q_taps = 1: unused)
  T sample_rate_hz = T(10000);
  T growth_tolerance = T(0.1);     // a period "grows" when rms > (1 + tol) x the previous
  // The learning filter L: 0, the identity (P-type); else the inverse of a resonance at
  // this frequency (in (0, Nyquist)) with this damping ratio (in (0, 1]).
  T plant_resonance_hz = T(0);
  T plant_damping = T(0.05);
  static constexpr std::size_t max_q_taps = 255;
};

enum class IlcState : std::uint8_t {
  learning,  // the last sample learnt
  idle,      // the last sample was not a learning sample (not tracking)
  held,      // paused by hold() or growing rms; the correction is kept
};

constexpr const char* ilc_state_name(IlcState s) noexcept {
  return s == IlcState::learning ? "learning" : s == IlcState::idle ? "idle" : "held";
}

template <class T, std::size_t Capacity = dynamic_size>
class Ilc {
  static constexpr std::size_t max_taps = IlcOptions<T>::max_q_taps;

 public:
  [[nodiscard]] Error configure(const IlcOptions<T>& o) {
    const std::size_t P = o.period_samples;
    if (P < 2) return make_error(Errc::out_of_range, "ilc.period_samples", no_index, static_cast<double>(P), "an integer >= 2");
    if (Capacity != dynamic_size && P > Capacity)
      return make_error(Errc::over_capacity, "ilc.period_samples", Capacity, static_cast<double>(P));
    if (!(std::isfinite(o.gain) && o.gain > T(0) && o.gain <= T(2)))
      return make_error(Errc::out_of_range, "ilc.gain", no_index, static_cast<double>(o.gain), "in (0, 2]");
    if (o.lead_samples >= P)
      return make_error(Errc::out_of_range, "ilc.lead_samples", no_index, static_cast<double>(o.lead_samples),
                        "below ilc.period_samples");
    if (o.q_taps % 2 == 0 || o.q_taps > max_taps || o.q_taps > P)
      return make_error(Errc::out_of_range, "ilc.q_taps", no_index, static_cast<double>(o.q_taps),
                        "odd, at most 255 and at most ilc.period_samples");
    // an entry of u is rewritten lead + h samples after its error arrived; it must be
    // before its next use one period later (with a margin for the loop's own delays)
    const std::size_t l_half = o.plant_resonance_hz > T(0) ? 1 : 0;
    if (o.lead_samples + l_half + o.q_taps / 2 + 4 > P)
      return make_error(Errc::out_of_range, "ilc.lead_samples", no_index, static_cast<double>(o.lead_samples),
                        "at most ilc.period_samples - ilc.q_taps / 2 - 4 (- 1 with a plant resonance)");
    if (!(std::isfinite(o.sample_rate_hz) && o.sample_rate_hz > T(0)))
      return make_error(Errc::out_of_range, "ilc.sample_rate_hz", no_index, static_cast<double>(o.sample_rate_hz),
                        "a finite number > 0 (Hz)");
    if (o.q_taps > 1 && !(std::isfinite(o.q_cutoff_hz) && o.q_cutoff_hz > T(0) && o.q_cutoff_hz < o.sample_rate_hz / T(2)))
      return make_error(Errc::not_below_nyquist, "ilc.q_cutoff_hz", no_index, static_cast<double>(o.q_cutoff_hz));
    if (!(std::isfinite(o.plant_resonance_hz) && o.plant_resonance_hz >= T(0) && o.plant_resonance_hz < o.sample_rate_hz / T(2)))
      return make_error(Errc::not_below_nyquist, "ilc.plant_resonance_hz", no_index, static_cast<double>(o.plant_resonance_hz));
    if (o.plant_resonance_hz > T(0) && !(std::isfinite(o.plant_damping) && o.plant_damping > T(0) && o.plant_damping <= T(1)))
      return make_error(Errc::out_of_range, "ilc.plant_damping", no_index, static_cast<double>(o.plant_damping), "in (0, 1]");
    if (!(std::isfinite(o.growth_tolerance) && o.growth_tolerance >= T(0)))
      return make_error(Errc::out_of_range, "ilc.growth_tolerance", no_index, static_cast<double>(o.growth_tolerance),
                        "a finite number >= 0");
    if (!resize_storage<T, Capacity>(u_, P)) return make_error(Errc::over_capacity, "ilc.period_samples", Capacity, static_cast<double>(P));
    o_ = o;
    design_q();
    design_l();
    reset();
    return {};
  }

  // Zero correction, counters cleared, learning resumed (a trajectory change).
  void reset() noexcept {
    for (std::size_t k = 0; k < o_.period_samples; ++k) u_[k] = T(0);
    iterations_ = 0;
    growth_run_ = 0;
    held_ = false;
    state_ = IlcState::idle;
    last_rms_ = prev_rms_ = T(0);
    have_prev_ = false;
    restart_stream();
  }
  void hold() noexcept {
    if (!held_) ++holds_;
    held_ = true;
    state_ = IlcState::held;
  }
  void resume() noexcept {
    held_ = false;
    growth_run_ = 0;
    restart_stream();
  }

  // The correction for trajectory sample k (any k >= 0; taken modulo P).
  T correction(std::int64_t k) const noexcept {
    return k < 0 ? T(0) : u_[static_cast<std::size_t>(k % static_cast<std::int64_t>(o_.period_samples))];
  }

  // The error e of trajectory sample k (desired - measured). learn = false (not tracking,
  // no valid reading): nothing learnt from it. Samples arrive in order; a gap restarts the
  // stream (the window starts filling again) without losing the correction.
  void learn(std::int64_t k, T e, bool learn) noexcept {
    if (k < 0) return;
    if (k != next_k_) restart_stream();
    next_k_ = k + 1;
    const auto P = static_cast<std::int64_t>(o_.period_samples);
    const std::int64_t phase = k % P;
    // per-period rms over the learning samples, judged at each period's end
    const bool use = learn && std::isfinite(e);
    if (use) {
      sum_sq_ += e * e;
      ++count_;
    }
    if (phase == P - 1) end_period();
    if (held_) {
      state_ = IlcState::held;
      return;
    }
    state_ = use ? IlcState::learning : IlcState::idle;
    // (L e)[n], n = k - l: from the errors n - l .. n + l; where a neighbour was not
    // learnt, e[n] alone (the identity), and nothing when e[n] was not learnt
    e_[static_cast<std::size_t>(k % l_ring)] = use ? e : T(0);
    e_learnt_[static_cast<std::size_t>(k % l_ring)] = use;
    ++e_filled_;
    const auto lh = static_cast<std::int64_t>(l_half_);
    if (e_filled_ <= lh) return;
    const std::int64_t n = k - lh;
    if (n < 0) return;
    const bool use_n = e_learnt_[static_cast<std::size_t>(n % l_ring)];
    T le = e_[static_cast<std::size_t>(n % l_ring)];
    if (use_n && l_half_ > 0 && e_filled_ > 2 * lh) {
      bool all = true;
      T acc = T(0);
      for (std::int64_t i = -lh; i <= lh; ++i) {
        const auto slot = static_cast<std::size_t>((n + i) % l_ring);
        all = all && e_learnt_[slot];
        acc += l_[static_cast<std::size_t>(i + lh)] * e_[slot];
      }
      if (all) le = acc;
    }
    const auto delta = static_cast<std::int64_t>(o_.lead_samples);
    const std::int64_t kv = n - delta;  // the sample this error completes
    if (kv < 0) return;
    const std::size_t iv = static_cast<std::size_t>(kv % P);
    v_[static_cast<std::size_t>(filled_ % ring_)] = use_n ? u_[iv] + o_.gain * le : u_[iv];
    learnt_[static_cast<std::size_t>(filled_ % ring_)] = use_n;
    ++filled_;
    if (filled_ < static_cast<std::int64_t>(taps_)) return;
    // u[kv - h] from v[kv - 2h .. kv]: the ring's last taps_ entries (newest at filled_ - 1);
    // rewritten only when its window learnt something, so idle stretches keep u unchanged.
    const std::size_t h = taps_ / 2;
    T acc = T(0);
    bool any = false;
    for (std::size_t i = 0; i < taps_; ++i) {
      const std::size_t slot = static_cast<std::size_t>((filled_ - 1 - static_cast<std::int64_t>(i)) % ring_);
      acc += q_[i] * v_[slot];
      any = any || learnt_[slot];
    }
    if (any) u_[static_cast<std::size_t>(((kv - static_cast<std::int64_t>(h)) % P + P) % P)] = acc;
  }

  std::uint64_t iterations() const noexcept { return iterations_; }  // periods completed
  std::uint64_t holds() const noexcept { return holds_; }            // times learning was paused
  IlcState state() const noexcept { return state_; }
  bool held() const noexcept { return held_; }
  T last_period_rms() const noexcept { return last_rms_; }
  std::size_t period() const noexcept { return o_.period_samples; }
  std::size_t taps() const noexcept { return taps_; }
  T q_coefficient(std::size_t i) const noexcept { return q_[i]; }  // i in [0, taps): tap i - h
  std::size_t l_taps() const noexcept { return 2 * l_half_ + 1; }
  T l_coefficient(std::size_t i) const noexcept { return l_[i]; }  // i in [0, l_taps): e[n + i - l]
  const IlcOptions<T>& options() const noexcept { return o_; }

 private:
  void restart_stream() noexcept {
    filled_ = 0;
    e_filled_ = 0;
    next_k_ = -1;
    sum_sq_ = T(0);
    count_ = 0;
  }

  void end_period() noexcept {
    if (count_ == 0) return;
    ++iterations_;
    last_rms_ = std::sqrt(sum_sq_ / static_cast<T>(count_));
    if (have_prev_ && last_rms_ > (T(1) + o_.growth_tolerance) * prev_rms_) {
      if (++growth_run_ >= 3 && !held_) {
        held_ = true;
        ++holds_;
      }
    } else {
      growth_run_ = 0;
    }
    prev_rms_ = last_rms_;
    have_prev_ = true;
    sum_sq_ = T(0);
    count_ = 0;
  }

  // Windowed sinc (Hann), normalised to unit DC gain: symmetric, so zero phase about its centre.
  void design_q() noexcept {
    taps_ = o_.q_taps;
    ring_ = static_cast<std::int64_t>(taps_);
    const std::size_t h = taps_ / 2;
    if (taps_ == 1) {
      q_[0] = T(1);
      return;
    }
    const T pi = T(3.14159265358979323846);
    const T fc = o_.q_cutoff_hz / o_.sample_rate_hz;  // cycles per sample
    T sum = T(0);
    for (std::size_t i = 0; i < taps_; ++i) {
      const T n = static_cast<T>(static_cast<std::int64_t>(i) - static_cast<std::int64_t>(h));
      const T sinc = n == T(0) ? T(2) * fc : std::sin(T(2) * pi * fc * n) / (pi * n);
      const T window = T(0.5) + T(0.5) * std::cos(pi * n / static_cast<T>(h + 1));
      q_[i] = sinc * window;
      sum += q_[i];
    }
    for (std::size_t i = 0; i < taps_; ++i) q_[i] /= sum;
  }

  // L: the identity, or the resonance's inverse by central differences (the header's a, b).
  void design_l() noexcept {
    l_half_ = o_.plant_resonance_hz > T(0) ? 1 : 0;
    l_[0] = T(1);
    if (l_half_ == 0) return;
    const T pi = T(3.14159265358979323846);
    const T wt = T(2) * pi * o_.plant_resonance_hz / o_.sample_rate_hz;  // w0 T
    const T s_half = std::sin(wt / T(2));
    const T a = T(1) / (T(4) * s_half * s_half);
    const T b = o_.plant_damping / std::sin(wt);
    l_[0] = a - b;           // e[n - 1]
    l_[1] = T(1) - T(2) * a;  // e[n]
    l_[2] = a + b;           // e[n + 1]
  }

  static constexpr std::int64_t l_ring = 4;  // > the 3 errors L reads
  IlcOptions<T> o_{};
  T l_[3]{};
  T e_[l_ring]{};
  bool e_learnt_[l_ring]{};
  std::size_t l_half_ = 0;
  std::int64_t e_filled_ = 0;
  Storage<T, Capacity> u_{};
  T q_[max_taps]{};
  T v_[max_taps]{};
  bool learnt_[max_taps]{};
  std::size_t taps_ = 1;
  std::int64_t ring_ = 1;
  std::int64_t filled_ = 0, next_k_ = -1;
  T sum_sq_ = T(0), last_rms_ = T(0), prev_rms_ = T(0);
  std::size_t count_ = 0;
  bool have_prev_ = false, held_ = false;
  int growth_run_ = 0;
  std::uint64_t iterations_ = 0, holds_ = 0;
  IlcState state_ = IlcState::idle;
};

}  // namespace pihyst::control
