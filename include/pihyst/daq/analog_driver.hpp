#pragma once
// An IoDriver over analog channels (docs/ffctl.md "DAQ backend"): one D/A output and one
// A/D input per axis, behind a ChannelLayer (channel_layer.hpp: IIO through libiio, or a
// test's fake). It converts volts -> codes on the way out and codes -> volts -> um on
// the way in (each channel's scale and offset from the stack, each input's um per volt
// and offset from the configuration), checks the configured output range against what
// the D/A can produce (configure() refuses a range beyond it), flags saturated readings
// (a code at either end of the A/D's range), stamps each reading with the time it
// arrived (CLOCK_MONOTONIC) and counts what happened.
//
// Faults latch until activate(): a read that times out (the layer waited its whole
// time-out), a device that is gone (connection closed, device removed), any other
// failure of the stack; read_all() and write_all() then return IoStatus::error, so the
// loop faults and ramps to its safe output within one period. A non-finite command is
// refused (error, nothing written).
//
// configure/activate/deactivate are not real-time and throw driver::DriverError; the
// rest is real-time as far as the layer is (noexcept, no allocation here; the layer's own
// stack may make system calls, bounded by its time-out).
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "pihyst/daq/channel_layer.hpp"
#include "pihyst/driver/driver.hpp"

namespace pihyst::daq {

constexpr std::size_t max_analog_axes = 8;

// One axis's configuration (the ffctl keys are "<prefix>.<name>", e.g. backend.iio.input_um_per_v).
struct AnalogAxisConfig {
  double output_min_v = 0.0;    // the usable D/A range (within the channel's)
  double output_max_v = 10.0;
  double input_um_per_v = 1.0;  // the sensor's gain: um = volts * gain + offset
  double input_um_offset = 0.0;
};

struct AnalogDriverConfig {
  std::string prefix = "backend.iio";  // the configuration section the errors name
  std::vector<AnalogAxisConfig> axes = {AnalogAxisConfig{}};
  // Throws driver::ConfigError naming "<prefix>.<key>" and the value.
  void validate() const;
};

enum class AnalogFault : std::uint8_t { none, read_timeout, device_lost, read_error, write_error };
const char* analog_fault_name(AnalogFault f) noexcept;

// Written by the real-time thread only; read them after the loop stopped.
struct AnalogCounters {
  std::uint64_t reads = 0;               // samples read (every axis at once)
  std::uint64_t writes = 0;              // samples written
  std::uint64_t read_timeouts = 0;
  std::uint64_t saturated_readings = 0;  // axis readings at an end of the A/D range
  std::uint64_t clamped_commands = 0;    // axis commands beyond the D/A's codes (clamped)
  std::uint64_t nonfinite_commands = 0;  // refused, nothing written
  std::uint64_t read_errors = 0;         // failed reads (time-outs included)
  std::uint64_t write_errors = 0;
};
std::vector<std::pair<std::string, std::uint64_t>> analog_counter_list(const AnalogCounters& c);

class AnalogDriver final : public driver::IoDriver {
 public:
  // Validates cfg (throws ConfigError). The layer must serve cfg.axes.size() axes.
  AnalogDriver(std::unique_ptr<ChannelLayer> layer, AnalogDriverConfig cfg);

  void configure(double period_s) override;  // opens the layer, checks the ranges
  void activate() override;
  void deactivate() override;

  [[nodiscard]] driver::IoStatus read(std::int64_t now_ns, driver::Reading& out) noexcept override;
  [[nodiscard]] driver::IoStatus write(const driver::Command& cmd) noexcept override;
  [[nodiscard]] driver::IoStatus disable_output() noexcept override;  // 0 V (clamped into the D/A) on every axis
  driver::OutputRange output_range() const noexcept override { return axis_output_range(0); }
  const char* name() const noexcept override { return layer_->kind(); }

  std::size_t axes() const noexcept override { return n_; }
  void read_all(std::int64_t now_ns, driver::Reading* out, driver::IoStatus* status) noexcept override;
  [[nodiscard]] driver::IoStatus write_all(const driver::Command* cmds) noexcept override;
  driver::OutputRange axis_output_range(std::size_t axis) const noexcept override {
    return {cfg_.axes[axis].output_min_v, cfg_.axes[axis].output_max_v};
  }

  const ChannelLayer& layer() const noexcept { return *layer_; }
  const AnalogCounters& counters() const noexcept { return c_; }
  AnalogFault fault() const noexcept { return fault_; }
  // The quantisation step of an axis's input, in um (one A/D code through the sensor gain).
  double input_step_um(std::size_t axis) const noexcept;

 private:
  void latch(AnalogFault f) noexcept {
    if (fault_ == AnalogFault::none) fault_ = f;
  }
  driver::IoStatus put(const double* volts) noexcept;

  std::unique_ptr<ChannelLayer> layer_;
  AnalogDriverConfig cfg_;
  std::size_t n_ = 1;
  bool configured_ = false;
  bool active_ = false;
  AnalogFault fault_ = AnalogFault::none;
  std::array<std::int64_t, max_analog_axes> codes_{};
  AnalogCounters c_;
};

}  // namespace pihyst::daq
