#pragma once
// The seam between the analog-channel driver (analog_driver.hpp) and a DAQ stack: one
// output (D/A) and one input (A/D) channel per axis, exchanged as raw converter codes,
// one sample of every axis per loop period. The IIO backend (pihyst/iio/) and the
// tests' fake layer implement it; the driver does the scaling, range checks, time-outs
// and timestamps above it, as can_driver does above can_socket.
//
// open() and start() are not real-time and throw driver::DriverError naming the device
// or the configuration key; write_codes() and read_codes() are real-time: noexcept,
// bounded by the layer's time-out, and report by LayerStatus.
#include <cstddef>
#include <cstdint>
#include <string>

#include "pihyst/daq/channel_scale.hpp"

namespace pihyst::daq {

enum class LayerStatus : std::uint8_t {
  ok,
  timeout,  // no sample within the time-out
  lost,     // the device (or the connection to it) is gone
  error,    // any other failure of the stack
};

// What a channel is, as the stack describes it (the summary and errors name it).
struct ChannelInfo {
  std::string device;   // "pihyst-dac" (IIO device name), "/dev/comedi0"
  std::string channel;  // "voltage0", "subdevice 1 channel 0"
  ChannelScale scale;
};

class ChannelLayer {
 public:
  virtual ~ChannelLayer() = default;
  // Finds the devices and channels and reads their scaling. Throws DriverError.
  virtual void open() = 0;
  // Starts the sample stream (e.g. creates the buffers). Throws DriverError.
  virtual void start() = 0;
  // Stops the stream (not real-time; never throws).
  virtual void stop() noexcept = 0;
  virtual std::size_t axes() const noexcept = 0;
  virtual const ChannelInfo& output(std::size_t axis) const noexcept = 0;
  virtual const ChannelInfo& input(std::size_t axis) const noexcept = 0;
  // Real-time. codes[0..axes()): one output sample of every axis.
  [[nodiscard]] virtual LayerStatus write_codes(const std::int64_t* codes) noexcept = 0;
  // Real-time. codes[0..axes()): one input sample of every axis, waiting at most the
  // layer's time-out.
  [[nodiscard]] virtual LayerStatus read_codes(std::int64_t* codes) noexcept = 0;
  virtual const char* kind() const noexcept = 0;  // "iio", "comedi", "fake"
};

}  // namespace pihyst::daq
