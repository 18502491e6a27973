#pragma once
// A stop request that every blocking or retrying phase before (and around) the loop
// checks: connecting to a CAN transport, waiting for a device, opening outputs, start-up.
// ffctl's signal thread sets it on SIGINT/SIGTERM; a phase that sees it gives up within
// one slice (at most 5 ms of sleep) by throwing StopRequested, which is not an error: the
// program exits 0 as after a stop of a running loop. Not for the per-sample path (the
// loop has its own atomics).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <stdexcept>
#include <string>
#include <thread>

namespace pihyst::driver {

// Thrown by a phase that ended because a stop was requested (not a DriverError: it must
// pass through the handlers that prefix and rethrow those).
class StopRequested : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class StopToken {
 public:
  static constexpr double slice_s = 0.005;  // the longest a waiting phase sleeps between checks

  void request() noexcept { flag_.store(true, std::memory_order_release); }
  bool requested() const noexcept { return flag_.load(std::memory_order_acquire); }
  // Throws StopRequested("WHAT: stop requested") when a stop was requested.
  void check(const std::string& what) const {
    if (requested()) throw StopRequested(what + ": abandoned, a stop was requested");
  }
  // Sleeps `seconds` in slices of at most slice_s; returns false early (true when the
  // whole time was slept) when a stop is requested.
  bool sleep_for(double seconds) const {
    using clock = std::chrono::steady_clock;
    const auto until = clock::now() + std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(seconds));
    for (;;) {
      if (requested()) return false;
      const auto now = clock::now();
      if (now >= until) return true;
      const auto slice = std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(slice_s));
      std::this_thread::sleep_for(std::min<clock::duration>(until - now, slice));
    }
  }

 private:
  std::atomic<bool> flag_{false};
};

}  // namespace pihyst::driver
