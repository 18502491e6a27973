#pragma once
// Where the IIO channel layer (iio_channel_layer.hpp) finds its channels: a libiio
// context URI ("ip:HOST[:PORT]" for an iiod or iio-sim, "local:" for this kernel's IIO
// devices), the D/A and A/D devices (by name or id) and which of their buffered
// channels (the n-th output / input scan element) each axis uses. Header only: ffctl's
// configuration reads and validates it also in a build without libiio.
#include <cmath>
#include <string>
#include <vector>

#include "pihyst/driver/config_error.hpp"

namespace pihyst::iio {

struct IioLayerConfig {
  std::string uri = "ip:127.0.0.1";
  std::string output_device = "pihyst-dac";
  int output_channel = 0;  // the n-th buffered output channel of output_device
  std::string input_device = "pihyst-adc";
  int input_channel = 0;   // the n-th buffered input channel of input_device
  double timeout_s = 0.1;  // a read waits at most this long (libiio's resolution: 1 ms)
  // More than one axis: axis a's channels of the two devices (output_channel and
  // input_channel above are then not used); all in one buffer per device, so that one
  // push and one refill carry every axis's sample. Empty: one axis.
  std::vector<int> output_channels, input_channels;

  std::size_t axes() const noexcept { return output_channels.empty() ? 1 : output_channels.size(); }
  int output_channel_of(std::size_t a) const noexcept { return output_channels.empty() ? output_channel : output_channels[a]; }
  int input_channel_of(std::size_t a) const noexcept { return input_channels.empty() ? input_channel : input_channels[a]; }

  // Throws driver::ConfigError naming "backend.iio.<key>" and the value.
  void validate() const {
    using driver::ConfigError;
    if (uri.rfind("ip:", 0) != 0 && uri.rfind("local:", 0) != 0)
      throw ConfigError("backend.iio.uri", "\"" + uri + "\"",
                        "must be \"ip:HOST\" or \"ip:HOST:PORT\" (iiod, iio-sim) or \"local:\" (this kernel's IIO devices)");
    if (output_device.empty()) throw ConfigError("backend.iio.output_device", "\"\"", "must name the D/A device (name or id)");
    if (input_device.empty()) throw ConfigError("backend.iio.input_device", "\"\"", "must name the A/D device (name or id)");
    if (output_device == input_device)
      throw ConfigError("backend.iio.input_device", "\"" + input_device + "\"",
                        "must differ from backend.iio.output_device: libiio streams one direction per device buffer");
    if (!(std::isfinite(timeout_s) && timeout_s >= 0.001 && timeout_s <= 10.0))
      throw ConfigError("backend.iio.timeout_s", timeout_s, "must be in [0.001, 10] s (libiio's time-out is in whole ms)");
    if (output_channels.size() != input_channels.size())
      throw ConfigError("backend.iio.input_channel", std::to_string(input_channels.size()) + " axes",
                        "every axis needs an output and an input channel (" + std::to_string(output_channels.size()) +
                            " output channels)");
    // one channel serves one axis (a buffer holds each channel once)
    for (const auto* list : {&output_channels, &input_channels})
      for (std::size_t j = 1; j < list->size(); ++j)
        for (std::size_t i = 0; i < j; ++i)
          if ((*list)[i] == (*list)[j]) {
            const char* key = list == &output_channels ? "output_channel" : "input_channel";
            throw ConfigError("axis[" + std::to_string(j) + "].backend.iio." + key, static_cast<double>((*list)[j]),
                              "axis[" + std::to_string(i) + "] uses that channel: each axis needs its own");
          }
  }
};

}  // namespace pihyst::iio
