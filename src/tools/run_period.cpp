#include "pihyst/tools/run_period.hpp"

#include <cmath>
#include <limits>

#include "pihyst/io/input_error.hpp"
#include "pihyst/text/number_text.hpp"

namespace pihyst::tools {

namespace {
constexpr double agreement = 0.01;  // relative: the uniformity tolerance of a time column
bool agree(double a, double b) { return std::fabs(a - b) <= agreement * std::fmax(std::fabs(a), std::fabs(b)); }
std::string s_text(double v) { return text::number_text(v) + " s"; }
}  // namespace

bool needs_run_period(const io::ModelFile& model) noexcept { return model.rate_dependent() || model.has_creep(); }

double run_sample_period(const io::ModelFile& model, std::optional<double> t_col, std::optional<double> sample_period,
                         const std::string& source, const std::string& period_name) {
  const bool rate = model.rate_dependent(), creep = model.has_creep();
  const std::string model_name = model.source.empty() ? "the model" : model.source;
  if (sample_period && !(std::isfinite(*sample_period) && *sample_period > 0))
    throw io::InputError(period_name + " = " + text::number_text(*sample_period) + ": must be a finite number > 0 (s)",
                         period_name, std::numeric_limits<std::size_t>::max(), *sample_period);
  const double t_period = t_col ? *t_col : std::numeric_limits<double>::quiet_NaN();
  if (sample_period && std::isfinite(t_period) && !agree(*sample_period, t_period))
    throw io::InputError(period_name + " = " + s_text(*sample_period) + " contradicts the time column of " + source +
                             " (sample period " + s_text(t_period) + ")",
                         period_name, std::numeric_limits<std::size_t>::max(), *sample_period);
  if (rate) {
    const double model_period = model.rate.sample_period;
    const double run = sample_period ? *sample_period : t_period;
    if (std::isfinite(run) && !agree(run, model_period))
      throw io::InputError(model_name + ": rate.sample_period = " + s_text(model_period) + " contradicts " +
                               (sample_period ? period_name + " = " + s_text(run)
                                              : "the sample period of " + source + "'s time column, " + s_text(run)) +
                               ": the rate law's rates (math.md §5.2) would be off by their ratio " +
                               text::number_text(model_period / run),
                           "rate.sample_period", std::numeric_limits<std::size_t>::max(), model_period);
  }
  if (!rate && !creep) return std::numeric_limits<double>::quiet_NaN();
  if (sample_period) return *sample_period;
  if (std::isfinite(t_period)) return t_period;
  if (rate) return model.rate.sample_period;
  throw io::InputError("the model's creep ([creep]) needs the sample period: give t (uniform) or " + period_name,
                       period_name);
}

}  // namespace pihyst::tools
