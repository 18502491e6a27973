#pragma once
// Hold drift on a step trajectory (docs/ffctl.md "Hold drift"): per hold, the mean error
// over the hold's last 10 ms minus the mean error over 10..20 ms after its step, the
// creep a compensator leaves (math.md §8). Fed once per tracking sample; noexcept,
// fixed capacity (StepsSpec::max_holds), no allocation.
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

#include "pihyst/runtime/trajectory.hpp"

namespace pihyst::runtime {

class HoldDrift {
 public:
  static constexpr std::size_t capacity = StepsSpec::max_holds;
  static constexpr double settle_s = 0.01;  // the error is taken from 10 ms after the step
  static constexpr double window_s = 0.01;  // averaged over 10 ms (the sensor noise)

  void reset() noexcept { *this = HoldDrift{}; }

  // The error of the set-point at trajectory time t (the one the reading answers).
  void add(const Trajectory& traj, double t, double error) noexcept {
    std::size_t i = 0;
    double since = 0;
    if (!traj.hold_at(t, i, since) || i >= capacity) return;
    const auto& holds = traj.spec().steps.holds_s;
    const double d = holds[i];
    holds_ = holds.size() < capacity ? holds.size() : capacity;
    if (d < settle_s + 2 * window_s) return;  // too short to tell a drift from the step
    if (since >= settle_s && since < settle_s + window_s) {
      start_sum_[i] += error;
      ++start_n_[i];
    }
    if (since >= d - window_s && since < d) {
      end_sum_[i] += error;
      ++end_n_[i];
    }
  }

  // Holds of the trajectory seen (0: not a step trajectory).
  std::size_t holds() const noexcept { return holds_; }
  // Hold i's drift (um); NaN when the hold was too short or not both windows were seen.
  double drift(std::size_t i) const noexcept {
    if (i >= capacity || start_n_[i] == 0 || end_n_[i] == 0) return std::numeric_limits<double>::quiet_NaN();
    return end_sum_[i] / end_n_[i] - start_sum_[i] / start_n_[i];
  }

 private:
  std::size_t holds_ = 0;
  std::array<double, capacity> start_sum_{}, end_sum_{};
  std::array<std::uint32_t, capacity> start_n_{}, end_n_{};
};

}  // namespace pihyst::runtime
