#include "pihyst/iio/iio_channel_layer.hpp"

#include <iio.h>
#include <signal.h>
#include <time.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <utility>

#include "pihyst/driver/driver.hpp"
#include "pihyst/text/number_text.hpp"

namespace pihyst::iio {
namespace {

std::int64_t mono_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

std::string err_text(int e) {
  char b[256];
  iio_strerror(e < 0 ? -e : e, b, sizeof b);
  return b;
}

std::string q(const std::string& s) { return "\"" + s + "\""; }

std::string device_list(const iio_context* ctx) {
  std::string s;
  for (unsigned i = 0; i < iio_context_get_devices_count(ctx); ++i) {
    const iio_device* d = iio_context_get_device(ctx, i);
    const char* name = iio_device_get_name(d);
    s += (s.empty() ? "" : ", ") + std::string(name ? name : iio_device_get_id(d));
  }
  return s.empty() ? "none" : s;
}

// The n-th buffered channel of `dev` in the direction asked for; throws naming the key.
iio_channel* find_channel(iio_device* dev, bool output, int n, const std::string& key, const std::string& dev_name) {
  std::string ids;
  int k = 0;
  for (unsigned i = 0; i < iio_device_get_channels_count(dev); ++i) {
    iio_channel* ch = iio_device_get_channel(dev, i);
    if (iio_channel_is_output(ch) != output || !iio_channel_is_scan_element(ch)) continue;
    if (k == n) return ch;
    ids += (ids.empty() ? "" : ", ") + std::string(iio_channel_get_id(ch));
    ++k;
  }
  throw driver::ConfigError(key, static_cast<double>(n),
                            "beyond the device's channels: " + dev_name + " has " + std::to_string(k) + " buffered " +
                                (output ? "output" : "input") + " channel(s)" + (ids.empty() ? "" : " (" + ids + ")") +
                                ", numbered from 0");
}

daq::ChannelInfo describe(iio_channel* ch, const std::string& dev_name, const std::string& key) {
  const iio_data_format* f = iio_channel_get_data_format(ch);
  if (f->length != 8 && f->length != 16 && f->length != 32)
    throw driver::ConfigError(key, std::string(iio_channel_get_id(ch)),
                              dev_name + ": sample storage of " + std::to_string(f->length) + " bits is not supported (8, 16 or 32)");
  double scale_mv = 1.0, offset = 0.0;
  if (iio_channel_find_attr(ch, "scale")) {
    const int r = iio_channel_attr_read_double(ch, "scale", &scale_mv);
    if (r < 0) throw driver::DriverError(dev_name + " " + iio_channel_get_id(ch) + ": cannot read its scale: " + err_text(r));
  }
  if (iio_channel_find_attr(ch, "offset")) {
    const int r = iio_channel_attr_read_double(ch, "offset", &offset);
    if (r < 0) throw driver::DriverError(dev_name + " " + iio_channel_get_id(ch) + ": cannot read its offset: " + err_text(r));
  }
  if (!(std::isfinite(scale_mv) && scale_mv != 0.0) || !std::isfinite(offset))
    throw driver::DriverError(dev_name + " " + iio_channel_get_id(ch) + ": scale " + text::number_text(scale_mv) + ", offset " +
                              text::number_text(offset) + ": not a usable conversion");
  daq::ChannelInfo info;
  info.device = dev_name;
  info.channel = iio_channel_get_id(ch);
  info.scale = daq::scale_for_bits(f->bits, f->is_signed, scale_mv * 1e-3, offset);
  return info;
}

}  // namespace

IioChannelLayer::IioChannelLayer(IioLayerConfig cfg) : cfg_(std::move(cfg)) {
  cfg_.validate();
  n_ = cfg_.axes();
  if (n_ > max_axes)
    throw driver::ConfigError("axis", static_cast<double>(n_), "the IIO layer takes at most " + std::to_string(max_axes) + " axes");
}

IioChannelLayer::~IioChannelLayer() {
  stop();
  if (ctx_) iio_context_destroy(ctx_);
}

void IioChannelLayer::open() {
  // libiio's network client sends without MSG_NOSIGNAL: a device that disappears must be
  // an error return (EPIPE), not a SIGPIPE that ends the program.
  struct sigaction old {};
  if (sigaction(SIGPIPE, nullptr, &old) == 0 && old.sa_handler == SIG_DFL) signal(SIGPIPE, SIG_IGN);
  if (ctx_) iio_context_destroy(ctx_);
  // A copy: libiio 0.24's network backend cuts "HOST:PORT" apart in the string it is given.
  std::string uri = cfg_.uri;
  ctx_ = iio_create_context_from_uri(uri.c_str());
  if (!ctx_) {
    const int e = errno;
    throw driver::DriverError("backend.iio.uri = " + q(cfg_.uri) + ": no IIO context at the URI (" + err_text(e) +
                              "); is an iiod (or iio-sim) serving it?");
  }
  auto device = [&](const std::string& name, const char* key) {
    iio_device* d = iio_context_find_device(ctx_, name.c_str());
    if (!d)
      throw driver::ConfigError(key, q(name), "no such device at " + cfg_.uri + " (its devices: " + device_list(ctx_) + ")");
    return d;
  };
  out_dev_ = device(cfg_.output_device, "backend.iio.output_device");
  in_dev_ = device(cfg_.input_device, "backend.iio.input_device");
  for (std::size_t a = 0; a < n_; ++a) {
    // one axis: the file's keys; more: each axis's own
    const std::string p = n_ == 1 ? "backend.iio." : "axis[" + std::to_string(a) + "].backend.iio.";
    out_ch_[a] = find_channel(out_dev_, true, cfg_.output_channel_of(a), p + "output_channel", cfg_.output_device);
    in_ch_[a] = find_channel(in_dev_, false, cfg_.input_channel_of(a), p + "input_channel", cfg_.input_device);
    out_[a] = describe(out_ch_[a], cfg_.output_device, p + "output_channel");
    in_[a] = describe(in_ch_[a], cfg_.input_device, p + "input_channel");
    out_bytes_[a] = iio_channel_get_data_format(out_ch_[a])->length / 8;
    in_bytes_[a] = iio_channel_get_data_format(in_ch_[a])->length / 8;
    in_signed_[a] = iio_channel_get_data_format(in_ch_[a])->is_signed;
  }
}

void IioChannelLayer::start() {
  if (!ctx_) throw driver::DriverError("backend.iio: start() before open()");
  stop();
  const auto ms = static_cast<unsigned>(std::ceil(cfg_.timeout_s * 1e3));
  if (const int r = iio_context_set_timeout(ctx_, ms); r < 0)
    throw driver::DriverError("backend.iio.timeout_s = " + text::number_text(cfg_.timeout_s) + ": " + cfg_.uri +
                              " refused the time-out: " + err_text(r));
  timeout_ns_ = static_cast<std::int64_t>(ms) * 1000000;
  for (iio_device* d : {out_dev_, in_dev_})
    for (unsigned i = 0; i < iio_device_get_channels_count(d); ++i) iio_channel_disable(iio_device_get_channel(d, i));
  for (std::size_t a = 0; a < n_; ++a) {
    iio_channel_enable(out_ch_[a]);
    iio_channel_enable(in_ch_[a]);
  }
  out_buf_ = iio_device_create_buffer(out_dev_, 1, false);
  if (!out_buf_) {
    const int e = errno;
    throw driver::DriverError("backend.iio.output_device = " + q(cfg_.output_device) + ": cannot open its buffer: " + err_text(e));
  }
  in_buf_ = iio_device_create_buffer(in_dev_, 1, false);
  if (!in_buf_) {
    const int e = errno;
    stop();
    throw driver::DriverError("backend.iio.input_device = " + q(cfg_.input_device) + ": cannot open its buffer: " + err_text(e));
  }
}

void IioChannelLayer::stop() noexcept {
  if (in_buf_) iio_buffer_destroy(in_buf_);
  if (out_buf_) iio_buffer_destroy(out_buf_);
  in_buf_ = out_buf_ = nullptr;
}

daq::LayerStatus IioChannelLayer::write_codes(const std::int64_t* codes) noexcept {
  if (!out_buf_) return daq::LayerStatus::error;
  for (std::size_t a = 0; a < n_; ++a) {
    void* p = iio_buffer_first(out_buf_, out_ch_[a]);
    const std::int64_t c = codes[a];
    if (out_bytes_[a] == 1) {
      const auto v = static_cast<std::uint8_t>(c);
      iio_channel_convert_inverse(out_ch_[a], p, &v);
    } else if (out_bytes_[a] == 2) {
      const auto v = static_cast<std::uint16_t>(c);
      iio_channel_convert_inverse(out_ch_[a], p, &v);
    } else {
      const auto v = static_cast<std::uint32_t>(c);
      iio_channel_convert_inverse(out_ch_[a], p, &v);
    }
  }
  const ssize_t r = iio_buffer_push(out_buf_);
  if (r >= 0) return daq::LayerStatus::ok;
  return r == -EPIPE || r == -ECONNRESET || r == -ENODEV || r == -EBADF ? daq::LayerStatus::lost : daq::LayerStatus::error;
}

daq::LayerStatus IioChannelLayer::read_codes(std::int64_t* codes) noexcept {
  if (!in_buf_) return daq::LayerStatus::error;
  const std::int64_t t0 = mono_ns();
  const ssize_t r = iio_buffer_refill(in_buf_);
  if (r < 0) {
    // libiio's network client reports both a poll time-out and a closed connection as
    // EPIPE: the time waited tells them apart.
    if (r == -ETIMEDOUT || mono_ns() - t0 >= timeout_ns_ * 9 / 10) return daq::LayerStatus::timeout;
    return r == -EPIPE || r == -ECONNRESET || r == -ENODEV || r == -EBADF ? daq::LayerStatus::lost : daq::LayerStatus::error;
  }
  if (r == 0) return daq::LayerStatus::timeout;
  for (std::size_t a = 0; a < n_; ++a) {
    const void* p = iio_buffer_first(in_buf_, in_ch_[a]);
    if (in_bytes_[a] == 1) {
      std::uint8_t v = 0;
      iio_channel_convert(in_ch_[a], &v, p);
      codes[a] = in_signed_[a] ? static_cast<std::int8_t>(v) : v;
    } else if (in_bytes_[a] == 2) {
      std::uint16_t v = 0;
      iio_channel_convert(in_ch_[a], &v, p);
      codes[a] = in_signed_[a] ? static_cast<std::int16_t>(v) : v;
    } else {
      std::uint32_t v = 0;
      iio_channel_convert(in_ch_[a], &v, p);
      codes[a] = in_signed_[a] ? static_cast<std::int32_t>(v) : static_cast<std::int64_t>(v);
    }
  }
  return daq::LayerStatus::ok;
}

}  // namespace pihyst::iio
