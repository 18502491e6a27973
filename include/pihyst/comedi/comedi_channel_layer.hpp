#pragma once
// The Comedi backend's channel layer (docs/ffctl.md "DAQ backend"): a ChannelLayer over
// comedilib for NI boards (ni_pcimio, ...) and the others Comedi drives. open() opens the
// device file, checks the subdevices' types, the channel, range and reference against
// what the board offers (each refusal names the key), and takes each channel's
// code <-> volt conversion from the board's calibration: the software calibration file
// (comedi_calibrate, comedi_soft_calibrate) where the subdevice is soft-calibrated, the
// board's own range table otherwise (comedi_get_softcal_converter /
// comedi_get_hardcal_converter: their linear part). write_codes() and read_codes() are one
// comedi_data_write / comedi_data_read instruction per sample (synchronous: the kernel
// driver bounds it); a command-driven stream is not implemented.
#include <array>
#include <cstdint>
#include <string>

#include "pihyst/comedi/comedi_layer_config.hpp"
#include "pihyst/daq/channel_layer.hpp"

namespace pihyst::comedi {

class ComediChannelLayer final : public daq::ChannelLayer {
 public:
  explicit ComediChannelLayer(ComediLayerConfig cfg);  // validates cfg (ConfigError)
  ~ComediChannelLayer() override;
  ComediChannelLayer(const ComediChannelLayer&) = delete;
  ComediChannelLayer& operator=(const ComediChannelLayer&) = delete;

  void open() override;
  void start() override {}
  void stop() noexcept override {}
  std::size_t axes() const noexcept override { return n_; }
  const daq::ChannelInfo& output(std::size_t a) const noexcept override { return out_[a]; }
  const daq::ChannelInfo& input(std::size_t a) const noexcept override { return in_[a]; }
  [[nodiscard]] daq::LayerStatus write_codes(const std::int64_t* codes) noexcept override;
  [[nodiscard]] daq::LayerStatus read_codes(std::int64_t* codes) noexcept override;
  const char* kind() const noexcept override { return "comedi"; }

 private:
  ComediLayerConfig cfg_;
  void* dev_ = nullptr;  // comedi_t*
  static constexpr std::size_t max_axes = 8;  // daq::max_analog_axes
  std::size_t n_ = 1;
  // per axis: subdevice, channel, range, reference of its D/A and A/D channel
  struct Channel {
    unsigned subd = 0, chan = 0, range = 0, aref = 0;
  };
  std::array<Channel, max_axes> out_ch_{}, in_ch_{};
  std::array<daq::ChannelInfo, max_axes> out_, in_;
};

}  // namespace pihyst::comedi
