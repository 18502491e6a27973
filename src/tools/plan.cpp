#include "pihyst/tools/plan.hpp"

#include <cmath>

#include "pihyst/text/error_text.hpp"
#include "pihyst/text/number_text.hpp"
#include "pihyst/offline/trajectory_tools.hpp"
#include "pihyst/tools/simulate.hpp"

namespace pihyst::tools {

namespace {
std::string model_name(const io::ModelFile& m) { return m.source.empty() ? "model" : m.source; }

// Any Compensator (constant or rate law) over the whole trajectory.
template <class Comp, class Params>
PlanResult plan_with(Comp& comp, const Params& params, const io::ModelFile& model, Method method,
                     const std::vector<double>& z_desired, const std::string& source,
                     const std::vector<std::size_t>& lines) {
  if (Error e = comp.configure(params, model.compensator_options(method)))
    throw io::InputError(model_name(model) + ": " + text::to_string(e) + " (method " + method_name(method) +
                         (Comp::rate_dependent() ? ", rate-dependent)" : ")"),
                     e.field, e.index, e.value);
  const double slack = 1e-9 * (model.input_max - model.input_min);
  PlanResult out;
  out.x.reserve(z_desired.size());
  out.z_model.reserve(z_desired.size());
  out.error.reserve(z_desired.size());
  out.flags.reserve(z_desired.size());
  offline::ExtremumTargets targets;
  if (method == Method::preview) targets = offline::next_extremum_targets(z_desired);
  double sum_sq = 0;
  for (std::size_t i = 0; i < z_desired.size(); ++i) {
    StepInput<double> in;
    in.z = model.model_z(z_desired[i]);  // set-points are in the sensor's coordinates (output.offset)
    if (method == Method::preview) {
      in.target = model.model_z(targets.value[i]);
      in.target_known = targets.known[i] != 0;
    }
    const StepResult<double> r = comp.step(in);
    if (r.flags & step_rejected) throw io::InputError(source + ": sample " + std::to_string(i) + " is not finite", "z", i, z_desired[i]);
    const std::string where = i < lines.size() ? " line " + std::to_string(lines[i]) : " sample " + std::to_string(i);
    if (r.flags & step_unreachable) {
      const ReachableRange<double> z = comp.reachable_z_now();
      throw io::InputError(source + where + ": z = " + text::number_text(z_desired[i]) +
                       " is outside the model's reachable range [" + text::number_text(model.sensor_z(z.lo)) + ", " +
                       text::number_text(model.sensor_z(z.hi)) +
                       "] (its major loop over input [" + text::number_text(model.input_min) + ", " +
                       text::number_text(model.input_max) + "]" +
                       (model.has_creep() ? ", shifted by the creep output of that sample" : "") + ")",
                       "z", i, z_desired[i]);
    }
    if (r.x_request < model.input_min - slack || r.x_request > model.input_max + slack || std::isnan(r.x_request))
      throw io::InputError(source + where + ": z = " + text::number_text(z_desired[i]) +
                       " is outside the model's reachable range from here: it needs x = " + text::number_text(r.x_request) +
                       " V, outside input [" + text::number_text(model.input_min) + ", " + text::number_text(model.input_max) + "]",
                       "z", i, z_desired[i]);
    if (!output_fits(r.z_model) || !output_fits(r.x))
      throw io::InputError(source + where + ": the model's output for the planned input, z = " +
                               text::number_text(r.z_model) + " (x = " + text::number_text(r.x) +
                               " V), is not finite or overflows: " + model_name(model) + " diverges there; nothing was written",
                           "z_model", i, r.z_model);
    if (r.flags != step_ok) ++out.clamped;
    out.x.push_back(r.x);
    const double z_model = model.sensor_z(r.z_model);
    out.z_model.push_back(z_model);
    out.flags.push_back(r.flags);
    const double e = z_model - z_desired[i];
    out.error.push_back(e);
    out.max_error = std::fmax(out.max_error, std::fabs(e));
  }
  out.preview = comp.preview_status();
  // rms scaled by the largest error, so no square overflows whatever the unit of z
  for (double e : out.error)
    if (out.max_error > 0) sum_sq += (e / out.max_error) * (e / out.max_error);
  out.rms_error =
      z_desired.empty() ? 0.0 : out.max_error * std::sqrt(sum_sq / static_cast<double>(z_desired.size()));
  return out;
}
}  // namespace

PlanResult plan_trajectory(const io::ModelFile& model, Method method, const std::vector<double>& z_desired,
                           const std::string& source, const std::vector<std::size_t>& lines, double sample_period) {
  if (model.rate_dependent()) {
    if (model.rate.source == RateSource::external)
      throw io::InputError(model_name(model) + ": rate.source = \"external\" needs the rate from a controller; plan uses "
                       "desired_output or input");
    RateCompensator<double> comp;
    return plan_with(comp, model.rate_params(sample_period), model, method, z_desired, source, lines);
  }
  Compensator<double> comp;
  return plan_with(comp, model.rate_params(sample_period), model, method, z_desired, source, lines);
}

}  // namespace pihyst::tools
