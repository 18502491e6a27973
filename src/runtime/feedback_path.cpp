#include "pihyst/runtime/feedback_path.hpp"

#include <string>

#include "pihyst/driver/config_error.hpp"
#include "pihyst/text/error_text.hpp"

namespace pihyst::runtime {

void FeedbackPath::configure(const ControlConfig& cc, double rate_hz, double period_s) {
  control::PidOptions<double> po = cc.pid;
  po.sample_period_s = period_s;
  if (Error e = pid_.configure(po)) throw driver::ConfigError::from(e).renamed(std::string("control.") + e.field);
  notches_ = cc.notch.frequencies_hz.size();
  for (std::size_t i = 0; i < notches_; ++i) {
    control::BiquadCoefficients<double> c;
    if (Error e = control::design_notch<double>(
            {cc.notch.frequencies_hz[i], cc.notch.depths_db[i], cc.notch.widths_hz[i]}, rate_hz, c))
      throw driver::ConfigError("control.notch.frequencies_hz", e.value, text::reason(e), i);
    notch_[i].set(c);
  }
  low_pass_on_ = cc.low_pass_hz > 0;
  if (low_pass_on_)
    if (Error e = low_pass_.configure(cc.low_pass_hz, rate_hz)) throw driver::ConfigError("control.low_pass_hz", e.value, text::reason(e));
}

}  // namespace pihyst::runtime
