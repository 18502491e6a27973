#pragma once
// One analog channel's conversion between converter codes and volts, as Linux DAQ
// stacks state it: IIO's `scale` and `offset` attributes (volts = (raw + offset) * scale,
// scale in mV per code for voltage channels), or a Comedi range's linear polynomial.
// The code range is what the converter takes or gives ([code_min, code_max]); a code at
// either end of an input is a saturated reading. Real-time parts are noexcept.
#include <cmath>
#include <cstdint>

namespace pihyst::daq {

struct ChannelScale {
  double volts_per_code = 1.0;  // IIO: scale / 1000 (mV -> V)
  double offset_codes = 0.0;    // IIO: offset (added to the raw code before scaling)
  std::int64_t code_min = 0;
  std::int64_t code_max = 65535;

  double volts(std::int64_t code) const noexcept { return (static_cast<double>(code) + offset_codes) * volts_per_code; }
  // The nearest code for `v`, clamped to the code range; `clamped` says it was.
  std::int64_t code(double v, bool& clamped) const noexcept {
    const double c = std::nearbyint(v / volts_per_code - offset_codes);
    clamped = !(c >= static_cast<double>(code_min) && c <= static_cast<double>(code_max));
    if (!(c >= static_cast<double>(code_min))) return code_min;  // NaN too: the low end
    if (c > static_cast<double>(code_max)) return code_max;
    return static_cast<std::int64_t>(c);
  }
  double min_v() const noexcept { return std::fmin(volts(code_min), volts(code_max)); }
  double max_v() const noexcept { return std::fmax(volts(code_min), volts(code_max)); }
  bool saturated(std::int64_t c) const noexcept { return c <= code_min || c >= code_max; }
  // The quantisation step (one code), in volts.
  double step_v() const noexcept { return std::fabs(volts_per_code); }
};

// The code range of a converter of `bits` bits, signed (two's complement) or not.
inline ChannelScale scale_for_bits(unsigned bits, bool is_signed, double volts_per_code, double offset_codes) {
  ChannelScale s;
  s.volts_per_code = volts_per_code;
  s.offset_codes = offset_codes;
  const std::int64_t span = std::int64_t{1} << bits;
  s.code_min = is_signed ? -span / 2 : 0;
  s.code_max = is_signed ? span / 2 - 1 : span - 1;
  return s;
}

// A linear calibration polynomial (Comedi's comedi_polynomial_t, first order: coefficients
// c0, c1 around expansion_origin) as a ChannelScale. to_physical: volts = c0 + c1 (code - origin)
// (an input's); otherwise code = c0 + c1 (volts - origin) (an output's, from physical).
inline ChannelScale scale_from_polynomial(double c0, double c1, double origin, bool to_physical, std::int64_t code_max) {
  ChannelScale s;
  if (to_physical) {
    s.volts_per_code = c1;
    s.offset_codes = c0 / c1 - origin;
  } else {
    s.volts_per_code = 1.0 / c1;
    s.offset_codes = origin * c1 - c0;
  }
  s.code_min = 0;
  s.code_max = code_max;
  return s;
}

}  // namespace pihyst::daq
