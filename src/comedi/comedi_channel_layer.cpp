#include "pihyst/comedi/comedi_channel_layer.hpp"

#include <comedilib.h>

#include <cerrno>
#include <cstdlib>
#include <utility>

#include "pihyst/driver/driver.hpp"
#include "pihyst/text/number_text.hpp"

namespace pihyst::comedi {
namespace {

std::string q(const std::string& s) { return "\"" + s + "\""; }
comedi_t* as_dev(void* p) { return static_cast<comedi_t*>(p); }

unsigned aref_of(const std::string& a) {
  return a == "common" ? AREF_COMMON : a == "diff" ? AREF_DIFF : a == "other" ? AREF_OTHER : AREF_GROUND;
}
unsigned aref_flag(const std::string& a) {
  return a == "common" ? SDF_COMMON : a == "diff" ? SDF_DIFF : a == "other" ? SDF_OTHER : SDF_GROUND;
}

}  // namespace

ComediChannelLayer::ComediChannelLayer(ComediLayerConfig cfg) : cfg_(std::move(cfg)) {
  cfg_.validate();
  n_ = cfg_.axes();
  if (n_ > max_axes)
    throw driver::ConfigError("axis", static_cast<double>(n_), "the Comedi layer takes at most " + std::to_string(max_axes) + " axes");
}

ComediChannelLayer::~ComediChannelLayer() {
  if (dev_) comedi_close(as_dev(dev_));
}

void ComediChannelLayer::open() {
  if (dev_) comedi_close(as_dev(dev_));
  dev_ = comedi_open(cfg_.device.c_str());
  if (!dev_)
    throw driver::DriverError("backend.comedi.device = " + q(cfg_.device) + ": cannot open it (" +
                              comedi_strerror(comedi_errno()) +
                              "); is the board's Comedi driver loaded and configured (comedi_config)?");
  comedi_t* d = as_dev(dev_);
  const std::string board = std::string(comedi_get_board_name(d)) + " at " + cfg_.device;
  auto side = [&](std::size_t axis, bool output, int subd_cfg, int chan, int range, const std::string& aref, Channel& out) {
    const char* dir = output ? "output" : "input";
    // the file's keys (one axis) or the axis's; the subdevice is always the file's
    const std::string sub_pre = std::string("backend.comedi.") + dir + "_";
    const std::string pre = (n_ == 1 ? std::string("backend.comedi.") : "axis[" + std::to_string(axis) + "].backend.comedi.") + dir + "_";
    const int type = output ? COMEDI_SUBD_AO : COMEDI_SUBD_AI;
    int subd = subd_cfg;
    if (subd < 0) {
      subd = comedi_find_subdevice_by_type(d, type, 0);
      if (subd < 0)
        throw driver::ConfigError(sub_pre + "subdevice", static_cast<double>(subd_cfg),
                                  board + " has no analog " + std::string(dir) + " subdevice");
    } else if (comedi_get_subdevice_type(d, static_cast<unsigned>(subd)) != type) {
      throw driver::ConfigError(sub_pre + "subdevice", static_cast<double>(subd),
                                "not an analog " + std::string(dir) + " subdevice of " + board);
    }
    const auto s = static_cast<unsigned>(subd);
    const int n_ch = comedi_get_n_channels(d, s);
    if (chan >= n_ch)
      throw driver::ConfigError(pre + "channel", static_cast<double>(chan),
                                "beyond the device's channels: subdevice " + std::to_string(subd) + " of " + board + " has " +
                                    std::to_string(n_ch) + ", numbered from 0");
    const auto c = static_cast<unsigned>(chan);
    const int n_r = comedi_get_n_ranges(d, s, c);
    if (range >= n_r) {
      std::string list;
      for (int r = 0; r < n_r; ++r) {
        const comedi_range* cr = comedi_get_range(d, s, c, static_cast<unsigned>(r));
        list += (list.empty() ? "" : ", ") + std::to_string(r) + ": [" + text::number_text(cr->min) + ", " +
                text::number_text(cr->max) + "]";
      }
      throw driver::ConfigError(pre + "range", static_cast<double>(range),
                                "not a range the board offers (" + board + " subdevice " + std::to_string(subd) + ": " + list + ")");
    }
    const int flags = comedi_get_subdevice_flags(d, s);
    if (flags >= 0 && !(static_cast<unsigned>(flags) & aref_flag(aref)))
      throw driver::ConfigError(pre + "aref", q(aref), "not a reference subdevice " + std::to_string(subd) + " of " + board + " offers");
    // The calibration: the software calibration file where the subdevice needs it, the
    // board's range table otherwise. ChannelScale is linear: the polynomial's first order
    // around its expansion origin.
    comedi_polynomial_t poly{};
    int got = -1;
    if (flags >= 0 && (static_cast<unsigned>(flags) & SDF_SOFT_CALIBRATED)) {
      char* path = comedi_get_default_calibration_path(d);
      comedi_calibration_t* cal = path ? comedi_parse_calibration_file(path) : nullptr;
      if (cal) {
        got = comedi_get_softcal_converter(s, c, static_cast<unsigned>(range), output ? COMEDI_FROM_PHYSICAL : COMEDI_TO_PHYSICAL,
                                           cal, &poly);
        comedi_cleanup_calibration(cal);
      }
      const std::string p = path ? path : "";
      std::free(path);
      if (got < 0)
        throw driver::DriverError(board + " subdevice " + std::to_string(subd) + " is soft-calibrated and has no calibration " +
                                  (p.empty() ? std::string("file") : "in " + p) + ": run comedi_soft_calibrate first");
    } else {
      got = comedi_get_hardcal_converter(d, s, c, static_cast<unsigned>(range), COMEDI_TO_PHYSICAL, &poly);
      if (got < 0) throw driver::DriverError(board + " subdevice " + std::to_string(subd) + ": no conversion for its range");
    }
    daq::ChannelInfo info;
    info.device = board + " subdevice " + std::to_string(subd);
    info.channel = "channel " + std::to_string(chan);
    const lsampl_t maxdata = comedi_get_maxdata(d, s, c);
    // from physical for the D/A (code = c0 + c1 (v - origin)), to physical for the A/D
    info.scale = daq::scale_from_polynomial(poly.coefficients[0], poly.coefficients[1], poly.expansion_origin, !output,
                                            static_cast<std::int64_t>(maxdata));
    out = Channel{s, c, static_cast<unsigned>(range), aref_of(aref)};
    return info;
  };
  for (std::size_t a = 0; a < n_; ++a) {
    const ComediLayerConfig::AxisChannels ch = cfg_.channels_of(a);
    out_[a] = side(a, true, cfg_.output_subdevice, ch.output_channel, ch.output_range, ch.output_aref, out_ch_[a]);
    in_[a] = side(a, false, cfg_.input_subdevice, ch.input_channel, ch.input_range, ch.input_aref, in_ch_[a]);
  }
}

namespace {
daq::LayerStatus status_of_errno() noexcept {
  const int e = comedi_errno();
  return e == ENODEV || e == EIO ? daq::LayerStatus::lost : e == ETIMEDOUT ? daq::LayerStatus::timeout : daq::LayerStatus::error;
}
}  // namespace

// One instruction per channel and axis (comedi_data_write / comedi_data_read), in the axes'
// order; the first failure ends the sample.
daq::LayerStatus ComediChannelLayer::write_codes(const std::int64_t* codes) noexcept {
  if (!dev_) return daq::LayerStatus::error;
  for (std::size_t a = 0; a < n_; ++a) {
    const Channel& c = out_ch_[a];
    if (comedi_data_write(as_dev(dev_), c.subd, c.chan, c.range, c.aref, static_cast<lsampl_t>(codes[a])) < 0)
      return status_of_errno();
  }
  return daq::LayerStatus::ok;
}

daq::LayerStatus ComediChannelLayer::read_codes(std::int64_t* codes) noexcept {
  if (!dev_) return daq::LayerStatus::error;
  for (std::size_t a = 0; a < n_; ++a) {
    const Channel& c = in_ch_[a];
    lsampl_t v = 0;
    if (comedi_data_read(as_dev(dev_), c.subd, c.chan, c.range, c.aref, &v) < 0) return status_of_errno();
    codes[a] = static_cast<std::int64_t>(v);
  }
  return daq::LayerStatus::ok;
}

}  // namespace pihyst::comedi
