#pragma once
// A configuration value that a runtime validator refuses (loop, safety, trajectory,
// simulated plant, CAN driver, LCM), in parts the caller can place: the field as the
// ffctl configuration names it ("safety.output_max_v"), the element of an array field,
// the value as the file spells it, and why. The TOML layer (ffctl_config.cpp) looks the
// field up and prefixes file:line; what() alone reads
//   "field[index] = value: reason"   ("field: reason" when there is no single value).
#include <cstddef>
#include <stdexcept>
#include <string>
#include <utility>

#include "pihyst/error.hpp"
#include "pihyst/text/number_text.hpp"

namespace pihyst::driver {

class ConfigError : public std::invalid_argument {
 public:
  static constexpr std::size_t no_index = static_cast<std::size_t>(-1);

  ConfigError(std::string field, std::string value, std::string reason, std::size_t index = no_index)
      : std::invalid_argument(text(field, index, value, reason)),
        field_(std::move(field)),
        value_(std::move(value)),
        reason_(std::move(reason)),
        index_(index) {}
  ConfigError(std::string field, double value, std::string reason, std::size_t index = no_index)
      : ConfigError(std::move(field), text::number_text(value), std::move(reason), index) {}

  const std::string& field() const noexcept { return field_; }  // "section.key"
  std::size_t index() const noexcept { return index_; }         // no_index: the whole field
  const std::string& value() const noexcept { return value_; }  // empty: none to show
  const std::string& reason() const noexcept { return reason_; }
  // A core Error (error.hpp: code, field, index, value) with the same parts.
  static ConfigError from(const Error& e) {
    if (e.code == Errc::size_mismatch)  // index: the count expected, value: the count found
      return ConfigError(e.field, "",
                         "has " + std::to_string(static_cast<long long>(e.value)) + " elements, expected " + std::to_string(e.index));
    return ConfigError(e.field, e.code == Errc::empty ? std::string() : text::number_text(e.value),
                       e.expected ? std::string("must be ") + e.expected : std::string(describe(e.code)),
                       e.index == pihyst::no_index ? no_index : e.index);
  }
  // The same error for a field named differently by the caller (e.g. an LCM command's
  // "command.frequency_hz" for the configuration's "trajectory.frequency_hz").
  ConfigError renamed(std::string field) const { return ConfigError(std::move(field), value_, reason_, index_); }

 private:
  static std::string text(const std::string& field, std::size_t index, const std::string& value, const std::string& reason) {
    std::string s = field;
    if (index != no_index) s += "[" + std::to_string(index) + "]";
    if (!value.empty()) s += " = " + value;
    return s + ": " + reason;
  }

  std::string field_, value_, reason_;
  std::size_t index_;
};

}  // namespace pihyst::driver
