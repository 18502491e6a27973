#pragma once
// The I/O driver interface of the feed-forward loop (ros2_control-style split).
// configure/activate/deactivate are not real-time and throw DriverError; read, write
// and disable_output are real-time: noexcept, no allocation, no blocking, and return
// an IoStatus. The simulated plant (sim_plant.hpp) is the default backend; the SocketCAN
// backend (can_driver.hpp) implements the same interface.
//
// Axes: a driver serves axes() axes (1 unless it says otherwise), and the loop
// reads and writes all of them once per sample, through read_all() and write_all(). A
// one-axis driver implements read(), write() and output_range() only; the defaults of the
// all-axes calls forward to them. A multi-axis driver overrides axes(), read_all(),
// write_all() and axis_output_range() (read()/write() then serve axis 0 alone).
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

namespace pihyst::driver {

enum class IoStatus : std::uint8_t {
  ok,
  no_data,            // no new reading this period (sensor dropout)
  readback_mismatch,  // the D/A did not take the written code (stuck D/A)
  error,              // the device reported an error
  not_active,         // read/write before activate() or after deactivate()
};

constexpr const char* io_status_name(IoStatus s) noexcept {
  switch (s) {
    case IoStatus::ok: return "ok";
    case IoStatus::no_data: return "no_data";
    case IoStatus::readback_mismatch: return "readback_mismatch";
    case IoStatus::error: return "error";
    case IoStatus::not_active: return "not_active";
  }
  return "unknown";
}

// Bits of Reading::flags.
enum ReadingFlag : std::uint32_t {
  reading_ok = 0,
  reading_saturated = 1u << 0,  // A/D at the end of its range
  // Taken before the last command written was applied (e.g. a CAN device answering an
  // older set-point late): a true position, but not the answer to that command.
  reading_before_last_command = 1u << 1,
};

// A position sample: when it was acquired (CLOCK_MONOTONIC ns on the loop's time
// base) and what it says. A late sample has t_ns older than the period it arrives in.
struct Reading {
  std::int64_t t_ns = 0;
  double position_um = 0.0;
  std::uint32_t flags = reading_ok;
};

// The command for one period: D/A volts, held until the next write.
struct Command {
  std::int64_t t_ns = 0;
  double volts = 0.0;
};

// What the D/A can do; the loop clamps to it (after the configured safety limits).
struct OutputRange {
  double min_v = 0.0;
  double max_v = 10.0;
};

class DriverError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class IoDriver {
 public:
  virtual ~IoDriver() = default;

  // Not real-time. `period_s` is the loop period the driver will be called at.
  virtual void configure(double period_s) = 0;
  virtual void activate() = 0;
  virtual void deactivate() = 0;

  // Real-time. `now_ns` is the nominal time of the period (the loop's deadline).
  [[nodiscard]] virtual IoStatus read(std::int64_t now_ns, Reading& out) noexcept = 0;
  [[nodiscard]] virtual IoStatus write(const Command& cmd) noexcept = 0;
  // Last resort when the D/A cannot be trusted: disables the amplifier output (0 V).
  [[nodiscard]] virtual IoStatus disable_output() noexcept = 0;

  virtual OutputRange output_range() const noexcept = 0;
  virtual const char* name() const noexcept = 0;

  // All axes of one sample at once (real-time, as read/write). The loop calls these, never
  // read()/write() directly.
  virtual std::size_t axes() const noexcept { return 1; }
  // Fills out[0..axes()) and status[0..axes()): each axis's reading and its status (an
  // axis's no_data is its own sensor dropout; the loop checks each axis apart).
  virtual void read_all(std::int64_t now_ns, Reading* out, IoStatus* status) noexcept { status[0] = read(now_ns, out[0]); }
  // Writes cmds[0..axes()) together; not ok: the write as a whole failed (the loop then
  // makes every axis safe and writes again).
  [[nodiscard]] virtual IoStatus write_all(const Command* cmds) noexcept { return write(cmds[0]); }
  // What axis `axis`'s D/A can do (a name of its own: an overload of output_range() would
  // be hidden in every driver that overrides the one-axis form).
  virtual OutputRange axis_output_range(std::size_t axis) const noexcept {
    (void)axis;
    return output_range();
  }
};

}  // namespace pihyst::driver
