#pragma once
// The one exception type of the non-real-time loaders: its message names the file,
// the field or line, and the value. Where a loader knows them apart, field(), index()
// and value() say the same for programs (the Python module's pihyst.Error).
#include <cstddef>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

namespace pihyst::io {

class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
  // index: the element or sample (no_index, i.e. size_t max, when none)
  InputError(const std::string& what, std::string field, std::size_t index = std::numeric_limits<std::size_t>::max(),
             double value = std::numeric_limits<double>::quiet_NaN())
      : std::runtime_error(what), field_(std::move(field)), index_(index), value_(value) {}

  const std::string& field() const noexcept { return field_; }  // empty: not known apart
  std::size_t index() const noexcept { return index_; }
  double value() const noexcept { return value_; }  // NaN if none

 private:
  std::string field_;
  std::size_t index_ = std::numeric_limits<std::size_t>::max();
  double value_ = std::numeric_limits<double>::quiet_NaN();
};

}  // namespace pihyst::io
