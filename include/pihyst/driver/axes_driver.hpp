#pragma once
// Many axes from one-axis drivers: axis a is the a-th driver (one device per axis, e.g. a
// CAN node per axis, each with its own identifiers). The loop reads and writes every axis
// of a sample through read_all()/write_all(), as with a driver that serves all axes
// itself (driver.hpp).
//
// configure/activate/deactivate go to every driver in order (not real-time; a throw
// leaves the drivers already activated to their destructors). read_all(), write_all() and
// disable_output() are real-time as each driver's calls are: noexcept, no allocation (the
// drivers are owned from construction). write_all() writes every axis even after one
// failed (each device gets this sample's command) and returns the worst status; the loop
// then makes every axis safe and writes again. disable_output() disables every axis.
#include <cstddef>
#include <memory>
#include <utility>
#include <vector>

#include "pihyst/driver/driver.hpp"

namespace pihyst::driver {

class AxesDriver final : public IoDriver {
 public:
  // Throws DriverError when `axes` is empty or holds a null driver.
  explicit AxesDriver(std::vector<std::unique_ptr<IoDriver>> axes) : axes_(std::move(axes)) {
    if (axes_.empty()) throw DriverError("AxesDriver: no axis");
    for (const auto& d : axes_)
      if (!d) throw DriverError("AxesDriver: a null axis driver");
  }

  void configure(double period_s) override {
    for (auto& d : axes_) d->configure(period_s);
  }
  void activate() override {
    for (auto& d : axes_) d->activate();
  }
  void deactivate() override {
    for (auto& d : axes_) d->deactivate();
  }

  std::size_t axes() const noexcept override { return axes_.size(); }
  void read_all(std::int64_t now_ns, Reading* out, IoStatus* status) noexcept override {
    for (std::size_t a = 0; a < axes_.size(); ++a) status[a] = axes_[a]->read(now_ns, out[a]);
  }
  [[nodiscard]] IoStatus write_all(const Command* cmds) noexcept override {
    IoStatus worst = IoStatus::ok;
    for (std::size_t a = 0; a < axes_.size(); ++a) worst = worse(worst, axes_[a]->write(cmds[a]));
    return worst;
  }
  OutputRange axis_output_range(std::size_t axis) const noexcept override { return axes_[axis]->output_range(); }

  // The one-axis calls serve axis 0 (driver.hpp); disable_output() every axis.
  [[nodiscard]] IoStatus read(std::int64_t now_ns, Reading& out) noexcept override { return axes_[0]->read(now_ns, out); }
  [[nodiscard]] IoStatus write(const Command& cmd) noexcept override { return axes_[0]->write(cmd); }
  [[nodiscard]] IoStatus disable_output() noexcept override {
    IoStatus worst = IoStatus::ok;
    for (auto& d : axes_) worst = worse(worst, d->disable_output());
    return worst;
  }
  OutputRange output_range() const noexcept override { return axes_[0]->output_range(); }
  const char* name() const noexcept override { return axes_[0]->name(); }

  IoDriver& axis(std::size_t a) noexcept { return *axes_[a]; }
  const IoDriver& axis(std::size_t a) const noexcept { return *axes_[a]; }

 private:
  // The status that says more is wrong: error over not_active over readback_mismatch over
  // no_data over ok.
  static constexpr int rank(IoStatus s) noexcept {
    switch (s) {
      case IoStatus::ok: return 0;
      case IoStatus::no_data: return 1;
      case IoStatus::readback_mismatch: return 2;
      case IoStatus::not_active: return 3;
      case IoStatus::error: return 4;
    }
    return 4;
  }
  static constexpr IoStatus worse(IoStatus a, IoStatus b) noexcept { return rank(b) > rank(a) ? b : a; }

  std::vector<std::unique_ptr<IoDriver>> axes_;
};

}  // namespace pihyst::driver
