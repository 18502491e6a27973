#pragma once
// Fixed-bin latency histogram for the real-time loop: 0.1 µs bins below 102.4 µs, then
// 512 log-spaced sub-bins per octave (relative resolution 0.2 %) up to 214 s. One
// writer (the loop, noexcept, no allocation); readers on other threads see a
// consistent-enough snapshot through relaxed atomics (counts may lag by a sample).
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>

namespace pihyst::runtime {

class LatencyHistogram {
 public:
  static constexpr std::size_t linear = 1024;
  static constexpr std::size_t per_octave = 512;
  static constexpr std::size_t octaves = 21;  // 2^10 .. 2^31 x 0.1 µs
  static constexpr std::size_t bins = linear + octaves * per_octave;

  // Bin of a value in ns (negative values count as 0).
  static constexpr std::size_t bin_of(std::int64_t ns) noexcept {
    const std::uint64_t us = ns > 0 ? static_cast<std::uint64_t>(ns) / 100u : 0u;  // 0.1 µs units
    if (us < linear) return static_cast<std::size_t>(us);
    int msb = 63;
    while (!(us >> msb)) --msb;
    if (msb >= 31) return bins - 1;
    const std::size_t octave = static_cast<std::size_t>(msb - 10);
    const std::size_t sub = static_cast<std::size_t>((us >> (msb - 9)) & (per_octave - 1));
    return linear + octave * per_octave + sub;
  }
  // Lower edge of a bin in µs.
  static constexpr double lower_us(std::size_t b) noexcept {
    if (b < linear) return static_cast<double>(b) / 10.0;
    const std::size_t octave = (b - linear) / per_octave, sub = (b - linear) % per_octave;
    const double base = static_cast<double>(std::uint64_t{1} << (octave + 10));
    return (base + static_cast<double>(sub) * base / static_cast<double>(per_octave)) / 10.0;
  }

  void record(std::int64_t ns) noexcept {
    auto& c = counts_[bin_of(ns)];
    c.store(c.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
    total_.store(total_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
    if (ns > max_ns_.load(std::memory_order_relaxed)) max_ns_.store(ns, std::memory_order_relaxed);
  }

  void reset() noexcept {
    for (auto& c : counts_) c.store(0, std::memory_order_relaxed);
    total_.store(0, std::memory_order_relaxed);
    max_ns_.store(0, std::memory_order_relaxed);
  }

  std::uint64_t total() const noexcept { return total_.load(std::memory_order_relaxed); }
  double max_us() const noexcept { return static_cast<double>(max_ns_.load(std::memory_order_relaxed)) / 1000.0; }

  // Smallest bin edge below which at least fraction q of the samples lie (µs);
  // 0 when empty. Reported as the bin's lower edge, capped by the exact maximum.
  double percentile_us(double q) const noexcept {
    std::uint64_t n = 0;
    for (const auto& c : counts_) n += c.load(std::memory_order_relaxed);
    if (n == 0) return 0.0;
    const double want = q * static_cast<double>(n);
    std::uint64_t acc = 0;
    for (std::size_t b = 0; b < bins; ++b) {
      acc += counts_[b].load(std::memory_order_relaxed);
      if (static_cast<double>(acc) >= want) {
        const double v = lower_us(b), mx = max_us();
        return v < mx ? v : mx;
      }
    }
    return max_us();
  }

 private:
  std::array<std::atomic<std::uint32_t>, bins> counts_{};
  std::atomic<std::uint64_t> total_{0};
  std::atomic<std::int64_t> max_ns_{0};
};

}  // namespace pihyst::runtime
