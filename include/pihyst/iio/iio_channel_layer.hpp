#pragma once
// The IIO backend's channel layer (docs/ffctl.md "DAQ backend"): a ChannelLayer over
// libiio. open() creates the context at the URI, finds the D/A and A/D devices and their
// buffered channels, and reads each channel's data format and its `scale` and `offset`
// attributes (volts = (raw + offset) * scale / 1000), one output and one input channel
// per axis. start() sets the context's time-out and creates one buffer of one sample per
// device, every axis's channel enabled in it: every period the loop pushes one D/A sample
// and refills one A/D sample, each holding every axis. Errors name the key and the device.
//
// Real time: write_codes() and read_codes() allocate nothing themselves and never throw;
// libiio's network client makes system calls per sample (send/recv, and for its
// zero-copy path pipe/splice/mmap), each bounded by the context's time-out. A refill that
// fails after waiting the whole time-out is a time-out; one that fails earlier (the
// connection closed) is a lost device.
#include <array>
#include <cstdint>
#include <string>

#include "pihyst/daq/channel_layer.hpp"
#include "pihyst/iio/iio_layer_config.hpp"

struct iio_context;
struct iio_device;
struct iio_channel;
struct iio_buffer;

namespace pihyst::iio {

class IioChannelLayer final : public daq::ChannelLayer {
 public:
  explicit IioChannelLayer(IioLayerConfig cfg);  // validates cfg (ConfigError)
  ~IioChannelLayer() override;
  IioChannelLayer(const IioChannelLayer&) = delete;
  IioChannelLayer& operator=(const IioChannelLayer&) = delete;

  void open() override;
  void start() override;
  void stop() noexcept override;
  std::size_t axes() const noexcept override { return n_; }
  const daq::ChannelInfo& output(std::size_t a) const noexcept override { return out_[a]; }
  const daq::ChannelInfo& input(std::size_t a) const noexcept override { return in_[a]; }
  [[nodiscard]] daq::LayerStatus write_codes(const std::int64_t* codes) noexcept override;
  [[nodiscard]] daq::LayerStatus read_codes(std::int64_t* codes) noexcept override;
  const char* kind() const noexcept override { return "iio"; }

 private:
  IioLayerConfig cfg_;
  iio_context* ctx_ = nullptr;
  iio_device* out_dev_ = nullptr;
  iio_device* in_dev_ = nullptr;
  static constexpr std::size_t max_axes = 8;  // daq::max_analog_axes
  std::size_t n_ = 1;
  std::array<iio_channel*, max_axes> out_ch_{}, in_ch_{};
  iio_buffer* out_buf_ = nullptr;
  iio_buffer* in_buf_ = nullptr;
  std::array<unsigned, max_axes> out_bytes_{}, in_bytes_{};  // sample sizes in the buffer
  std::array<bool, max_axes> in_signed_{};
  std::int64_t timeout_ns_ = 0;
  std::array<daq::ChannelInfo, max_axes> out_, in_;
};

}  // namespace pihyst::iio
