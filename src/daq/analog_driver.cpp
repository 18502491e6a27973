#include "pihyst/daq/analog_driver.hpp"

#include <time.h>

#include <cmath>

#include "pihyst/driver/config_error.hpp"
#include "pihyst/text/number_text.hpp"

namespace pihyst::daq {
namespace {

std::int64_t mono_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

std::string describe(const ChannelInfo& ch) { return ch.device + " " + ch.channel; }

}  // namespace

const char* analog_fault_name(AnalogFault f) noexcept {
  switch (f) {
    case AnalogFault::none: return "none";
    case AnalogFault::read_timeout: return "read_timeout";
    case AnalogFault::device_lost: return "device_lost";
    case AnalogFault::read_error: return "read_error";
    case AnalogFault::write_error: return "write_error";
  }
  return "unknown";
}

std::vector<std::pair<std::string, std::uint64_t>> analog_counter_list(const AnalogCounters& c) {
  return {{"reads", c.reads},
          {"writes", c.writes},
          {"read_timeouts", c.read_timeouts},
          {"saturated_readings", c.saturated_readings},
          {"clamped_commands", c.clamped_commands},
          {"nonfinite_commands", c.nonfinite_commands},
          {"read_errors", c.read_errors},
          {"write_errors", c.write_errors}};
}

void AnalogDriverConfig::validate() const {
  using driver::ConfigError;
  if (axes.empty() || axes.size() > max_analog_axes)
    throw ConfigError(prefix, std::to_string(axes.size()) + " axes", "must have 1 to " + std::to_string(max_analog_axes) + " axes");
  for (const AnalogAxisConfig& a : axes) {
    if (!std::isfinite(a.output_min_v)) throw ConfigError(prefix + ".output_min_v", a.output_min_v, "must be finite");
    if (!(std::isfinite(a.output_max_v) && a.output_max_v > a.output_min_v))
      throw ConfigError(prefix + ".output_max_v", a.output_max_v,
                        "must be finite and greater than output_min_v (" + text::number_text(a.output_min_v) + ")");
    if (!(std::isfinite(a.input_um_per_v) && a.input_um_per_v != 0.0))
      throw ConfigError(prefix + ".input_um_per_v", a.input_um_per_v, "must be a finite, non-zero sensor gain (um per V)");
    if (!std::isfinite(a.input_um_offset)) throw ConfigError(prefix + ".input_um_offset", a.input_um_offset, "must be finite");
  }
}

AnalogDriver::AnalogDriver(std::unique_ptr<ChannelLayer> layer, AnalogDriverConfig cfg)
    : layer_(std::move(layer)), cfg_(std::move(cfg)), n_(cfg_.axes.size()) {
  cfg_.validate();
  if (!layer_) throw driver::DriverError(cfg_.prefix + ": no channel layer");
}

void AnalogDriver::configure(double /*period_s*/) {
  layer_->open();
  if (layer_->axes() != n_)
    throw driver::DriverError(cfg_.prefix + ": the " + layer_->kind() + " layer serves " + std::to_string(layer_->axes()) +
                              " axes, the configuration has " + std::to_string(n_));
  // The usable output range must be one the D/A can produce: the loop clamps to it, and a
  // range beyond the converter's would be clamped again, silently, by the device.
  for (std::size_t a = 0; a < n_; ++a) {
    const ChannelInfo& out = layer_->output(a);
    const double lo = out.scale.min_v(), hi = out.scale.max_v();
    const double tol = 1e-9 * (hi - lo);
    if (cfg_.axes[a].output_min_v < lo - tol)
      throw driver::ConfigError(cfg_.prefix + ".output_min_v", cfg_.axes[a].output_min_v,
                                "below what the D/A " + describe(out) + " can produce ([" + text::number_text(lo) + ", " +
                                    text::number_text(hi) + "] V from its scale and offset)");
    if (cfg_.axes[a].output_max_v > hi + tol)
      throw driver::ConfigError(cfg_.prefix + ".output_max_v", cfg_.axes[a].output_max_v,
                                "beyond what the D/A " + describe(out) + " can produce ([" + text::number_text(lo) + ", " +
                                    text::number_text(hi) + "] V from its scale and offset)");
  }
  configured_ = true;
}

void AnalogDriver::activate() {
  if (!configured_) throw driver::DriverError(cfg_.prefix + ": activate() before configure()");
  layer_->start();
  fault_ = AnalogFault::none;
  active_ = true;
}

void AnalogDriver::deactivate() {
  active_ = false;
  layer_->stop();
}

double AnalogDriver::input_step_um(std::size_t axis) const noexcept {
  return layer_->input(axis).scale.step_v() * std::fabs(cfg_.axes[axis].input_um_per_v);
}

void AnalogDriver::read_all(std::int64_t /*now_ns*/, driver::Reading* out, driver::IoStatus* status) noexcept {
  driver::IoStatus st = driver::IoStatus::ok;
  if (!active_) st = driver::IoStatus::not_active;
  else if (fault_ != AnalogFault::none) st = driver::IoStatus::error;
  else {
    const LayerStatus ls = layer_->read_codes(codes_.data());
    if (ls != LayerStatus::ok) {
      ++c_.read_errors;
      if (ls == LayerStatus::timeout) ++c_.read_timeouts;
      latch(ls == LayerStatus::timeout ? AnalogFault::read_timeout
            : ls == LayerStatus::lost  ? AnalogFault::device_lost
                                       : AnalogFault::read_error);
      st = driver::IoStatus::error;
    } else {
      ++c_.reads;
      const std::int64_t t = mono_ns();
      for (std::size_t a = 0; a < n_; ++a) {
        const ChannelScale& s = layer_->input(a).scale;
        out[a].t_ns = t;
        out[a].position_um = s.volts(codes_[a]) * cfg_.axes[a].input_um_per_v + cfg_.axes[a].input_um_offset;
        out[a].flags = driver::reading_ok;
        if (s.saturated(codes_[a])) {
          out[a].flags |= driver::reading_saturated;
          ++c_.saturated_readings;
        }
      }
    }
  }
  for (std::size_t a = 0; a < n_; ++a) status[a] = st;
}

driver::IoStatus AnalogDriver::read(std::int64_t now_ns, driver::Reading& out) noexcept {
  std::array<driver::Reading, max_analog_axes> r{};
  std::array<driver::IoStatus, max_analog_axes> st{};
  read_all(now_ns, r.data(), st.data());
  out = r[0];
  return st[0];
}

driver::IoStatus AnalogDriver::put(const double* volts) noexcept {
  if (!active_) return driver::IoStatus::not_active;
  if (fault_ != AnalogFault::none) return driver::IoStatus::error;
  for (std::size_t a = 0; a < n_; ++a)
    if (!std::isfinite(volts[a])) {
      ++c_.nonfinite_commands;
      return driver::IoStatus::error;
    }
  for (std::size_t a = 0; a < n_; ++a) {
    bool clamped = false;
    codes_[a] = layer_->output(a).scale.code(volts[a], clamped);
    if (clamped) ++c_.clamped_commands;
  }
  const LayerStatus ls = layer_->write_codes(codes_.data());
  if (ls != LayerStatus::ok) {
    ++c_.write_errors;
    latch(ls == LayerStatus::lost ? AnalogFault::device_lost : AnalogFault::write_error);
    return driver::IoStatus::error;
  }
  ++c_.writes;
  return driver::IoStatus::ok;
}

driver::IoStatus AnalogDriver::write_all(const driver::Command* cmds) noexcept {
  std::array<double, max_analog_axes> v{};
  for (std::size_t a = 0; a < n_; ++a) v[a] = cmds[a].volts;
  return put(v.data());
}

driver::IoStatus AnalogDriver::write(const driver::Command& cmd) noexcept {
  std::array<driver::Command, max_analog_axes> c{};
  for (std::size_t a = 0; a < n_; ++a) c[a] = cmd;
  return write_all(c.data());
}

driver::IoStatus AnalogDriver::disable_output() noexcept {
  std::array<double, max_analog_axes> v{};  // 0 V, clamped into each D/A's range
  return put(v.data());
}

}  // namespace pihyst::daq
