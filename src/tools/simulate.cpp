#include "pihyst/tools/simulate.hpp"

#include "pihyst/text/error_text.hpp"
#include "pihyst/text/input_range_text.hpp"
#include "pihyst/rate_model.hpp"
#include "pihyst/text/number_text.hpp"

namespace pihyst::tools {

std::vector<double> simulate_model(const io::ModelFile& model, const double* x, std::size_t n, const std::string& source,
                                   const std::vector<std::size_t>& lines, double sample_period) {
  const std::string model_name = model.source.empty() ? "model" : model.source;
  RateDependentPiModel<double> g;  // rate-independent when the model has no rate_slopes
  const RateModelParams<double> rp = model.rate_params(sample_period);
  if (Error e = g.configure(rp)) throw io::InputError(model_name + ": " + text::to_string(e), e.field, e.index, e.value);
  // g.step(x) takes a desired_output rate from the model's own output: that loop must be
  // stable (math.md §5.5), else the run is refused before it starts
  if (Error e = validate_forward_run(rp); e.code == Errc::unstable_rate_feedback)
    throw io::InputError(model_name + ": rate.time_constant = " + text::number_text(model.rate.time_constant) +
                             " s: with rate.source = \"desired_output\" a forward run takes the rate from the model's own "
                             "output, a loop of gain up to G = " + text::number_text(rate_feedback_gain(rp)) +
                             " (largest dead-zone slope x largest |sum rate_slopes_k p_k| / rate.sample_period), so it "
                             "can diverge; it needs G < 1, or rate.time_constant >= " +
                             text::number_text(rate_feedback_min_time_constant(rp)) +
                             " s (math.md §5.5); nothing was written",
                         "rate.time_constant", no_index, model.rate.time_constant);
  std::vector<double> z(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (!(x[i] >= model.input_min && x[i] <= model.input_max)) {
      const std::string where = i < lines.size() ? " line " + std::to_string(lines[i]) : " sample " + std::to_string(i);
      throw io::InputError(text::outside_input_range_text(source + where, x[i], model.input_min, model.input_max,
                                                "the model's input range") +
                           " (" + model_name + ")",
                       "x", i, x[i]);
    }
    z[i] = model.sensor_z(g.step(x[i]));  // in the sensor's coordinates (output.offset)
    if (!output_fits(z[i])) {
      const std::string where = i < lines.size() ? " line " + std::to_string(lines[i]) : " sample " + std::to_string(i);
      throw io::InputError(source + where + ": the model's output z = " + text::number_text(z[i]) +
                               " is not finite or overflows (its square is not a finite number): " + model_name +
                               " diverges there; nothing was written",
                           "z", i, z[i]);
    }
  }
  return z;
}

}  // namespace pihyst::tools
