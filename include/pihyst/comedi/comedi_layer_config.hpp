#pragma once
// Where the Comedi channel layer (comedi_channel_layer.hpp) finds its channels: the
// board's device file, and for the D/A and the A/D a subdevice (-1: the board's first
// analog output / input subdevice), a channel, a range (its index in the board's range
// table, as comedi_test and comedi_board_info list them) and an analog reference. Header
// only: ffctl's configuration reads and validates it also in a build without comedilib.
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "pihyst/driver/config_error.hpp"

namespace pihyst::comedi {

struct ComediLayerConfig {
  std::string device = "/dev/comedi0";
  int output_subdevice = -1;
  int output_channel = 0;
  int output_range = 0;
  std::string output_aref = "ground";  // "ground", "common", "diff" or "other"
  int input_subdevice = -1;
  int input_channel = 0;
  int input_range = 0;
  std::string input_aref = "ground";

  // More than one axis: each axis's channels of the two subdevices (the channel, range and
  // reference fields above are then not used). Empty: one axis.
  struct AxisChannels {
    int output_channel = 0, output_range = 0;
    std::string output_aref = "ground";
    int input_channel = 0, input_range = 0;
    std::string input_aref = "ground";
  };
  std::vector<AxisChannels> axes_channels;

  std::size_t axes() const noexcept { return axes_channels.empty() ? 1 : axes_channels.size(); }
  AxisChannels channels_of(std::size_t a) const {
    if (!axes_channels.empty()) return axes_channels[a];
    return {output_channel, output_range, output_aref, input_channel, input_range, input_aref};
  }

  static bool aref_known(const std::string& a) { return a == "ground" || a == "common" || a == "diff" || a == "other"; }
  // Throws driver::ConfigError naming "backend.comedi.<key>" and the value.
  void validate() const {
    using driver::ConfigError;
    if (device.empty()) throw ConfigError("backend.comedi.device", "\"\"", "must name the board's device file (/dev/comediN)");
    for (const auto& [key, a] : {std::pair<const char*, const std::string&>{"backend.comedi.output_aref", output_aref},
                                 std::pair<const char*, const std::string&>{"backend.comedi.input_aref", input_aref}})
      if (!aref_known(a))
        throw ConfigError(key, "\"" + a + "\"", "must be \"ground\", \"common\", \"diff\" or \"other\"");
    // one channel serves one axis
    for (std::size_t j = 1; j < axes_channels.size(); ++j)
      for (std::size_t i = 0; i < j; ++i) {
        const std::string p = "axis[" + std::to_string(j) + "].backend.comedi.";
        const std::string why = "axis[" + std::to_string(i) + "] uses that channel: each axis needs its own";
        if (axes_channels[j].output_channel == axes_channels[i].output_channel)
          throw ConfigError(p + "output_channel", static_cast<double>(axes_channels[j].output_channel), why);
        if (axes_channels[j].input_channel == axes_channels[i].input_channel)
          throw ConfigError(p + "input_channel", static_cast<double>(axes_channels[j].input_channel), why);
      }
    for (std::size_t j = 0; j < axes_channels.size(); ++j)
      for (const auto& [key, a] : {std::pair<const char*, const std::string&>{"output_aref", axes_channels[j].output_aref},
                                   std::pair<const char*, const std::string&>{"input_aref", axes_channels[j].input_aref}})
        if (!aref_known(a))
          throw ConfigError("axis[" + std::to_string(j) + "].backend.comedi." + key, "\"" + a + "\"",
                            "must be \"ground\", \"common\", \"diff\" or \"other\"");
  }
};

}  // namespace pihyst::comedi
