#pragma once
// Where the Comedi channel layer (comedi_channel_layer.hpp) finds its channels: the
// board's device file, and for the D/A and the A/D a subdevice (-1: the board's first
// analog output / input subdevice), a channel, a range (its index in the board's range
// table, as comedi_test and comedi_board_info list them) and an analog reference. Header
// only: ffctl's configuration reads and validates it also in a build without comedilib.
#include <cmath>
#include <string>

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

  static bool aref_known(const std::string& a) { return a == "ground" || a == "common" || a == "diff" || a == "other"; }
  // Throws driver::ConfigError naming "backend.comedi.<key>" and the value.
  void validate() const {
    using driver::ConfigError;
    if (device.empty()) throw ConfigError("backend.comedi.device", "\"\"", "must name the board's device file (/dev/comediN)");
    for (const auto& [key, a] : {std::pair<const char*, const std::string&>{"backend.comedi.output_aref", output_aref},
                                 std::pair<const char*, const std::string&>{"backend.comedi.input_aref", input_aref}})
      if (!aref_known(a))
        throw ConfigError(key, "\"" + a + "\"", "must be \"ground\", \"common\", \"diff\" or \"other\"");
  }
};

}  // namespace pihyst::comedi
