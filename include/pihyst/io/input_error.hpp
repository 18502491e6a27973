#pragma once
// The one exception type of the non-real-time loaders: its message names the file,
// the field or line, and the value.
#include <stdexcept>
#include <string>

namespace pihyst::io {

class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace pihyst::io
