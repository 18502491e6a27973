#pragma once
// pihyst.Compensator and its Plan (the plant's track() steps it too).
#include <memory>
#include <tuple>

#include "bindings.hpp"
#include "pihyst/compensator.hpp"
#include "pihyst/rate_model.hpp"
#include "pihyst/io/preview_json.hpp"
#include "pihyst/text/error_text.hpp"
#include "pihyst/tools/plan.hpp"

namespace pihyst::python {

struct Plan {
  OutArray<double> x, z_model, error;
  OutArray<std::uint32_t> flags;
  double rms_error = 0, max_error = 0;
  std::size_t clamped_samples = 0, samples = 0;
  std::string method;
  nb::object preview;
};

class PyCompensator {
 public:
  PyCompensator(const Model& model, const std::string& method, std::optional<double> sample_period)
      : model_(model.file), method_(method_of(method)), explicit_period_(sample_period) {
    period_ = run_period(model_, nb::none(), sample_period);
    reset();
  }

  void reset() {
    const std::string what = (model_.source.empty() ? std::string("model") : model_.source);
    const auto opt = model_.compensator_options(method_);
    if (model_.rate_dependent()) {
      rate_ = std::make_unique<pihyst::RateCompensator<double>>();
      if (pihyst::Error e = rate_->configure(model_.rate_params(period_), opt))
        throw BindingError(what + ": " + pihyst::text::to_string(e) + " (method " + pihyst::method_name(method_) +
                               ", rate-dependent)",
                           e.field, e.index, e.value);
    } else {
      comp_ = std::make_unique<pihyst::Compensator<double>>();
      if (pihyst::Error e = comp_->configure(model_.rate_params(period_), opt))
        throw BindingError(what + ": " + pihyst::text::to_string(e) + " (method " + pihyst::method_name(method_) + ")", e.field,
                           e.index, e.value);
    }
  }

  pihyst::StepResult<double> step_raw(const pihyst::StepInput<double>& in) noexcept {
    return rate_ ? rate_->step(in) : comp_->step(in);
  }

  std::tuple<double, double, std::uint32_t> step(double z, std::optional<double> target, std::optional<double> rate,
                                                 std::optional<double> lo, std::optional<double> hi) {
    pihyst::StepInput<double> in;
    in.z = z;
    if (target) {
      in.target = *target;
      in.target_known = true;
    }
    if (rate) in.rate = *rate;
    if (lo) in.lo = *lo;
    if (hi) in.hi = *hi;
    const pihyst::StepResult<double> r = step_raw(in);
    return {r.x, r.z_model, r.flags};
  }

  Plan plan(nb::handle z_obj, nb::handle t_obj) const {
    const std::vector<double> z = to_vector(as_array(z_obj, "z_desired"));
    const double period = t_obj.is_none() ? period_ : run_period(model_, t_obj, explicit_period_);
    pihyst::tools::PlanResult r;
    {
      nb::gil_scoped_release release;
      r = pihyst::tools::plan_trajectory(model_, method_, z, "z_desired", {}, period);
    }
    Plan p;
    p.samples = z.size();
    p.rms_error = r.rms_error;
    p.max_error = r.max_error;
    p.clamped_samples = r.clamped;
    p.method = pihyst::method_name(method_);
    p.preview = method_ == pihyst::Method::preview ? to_python(io::preview_json(r.preview)) : nb::none();
    p.x = to_numpy(std::move(r.x));
    p.z_model = to_numpy(std::move(r.z_model));
    p.flags = to_numpy(std::move(r.flags));
    p.error = to_numpy(std::move(r.error));
    return p;
  }

  std::tuple<double, double> reachable() const {
    const auto& z = rate_ ? rate_->reachable_z() : comp_->reachable_z();
    return {z.lo, z.hi};
  }
  std::tuple<double, double> reachable_now() const {
    const auto& z = rate_ ? rate_->reachable_z_now() : comp_->reachable_z_now();
    return {z.lo, z.hi};
  }
  nb::object preview_status() const {
    return to_python(io::preview_json(rate_ ? rate_->preview_status() : comp_->preview_status()));
  }
  std::string method() const { return pihyst::method_name(method_); }
  pihyst::Method method_enum() const { return method_; }
  const io::ModelFile& model() const { return model_; }

 private:
  io::ModelFile model_;
  pihyst::Method method_;
  std::optional<double> explicit_period_;  // the sample_period given, checked against a plan's t
  double period_ = std::numeric_limits<double>::quiet_NaN();  // creep's sample period (s)
  std::unique_ptr<pihyst::Compensator<double>> comp_;
  std::unique_ptr<pihyst::RateCompensator<double>> rate_;
};

}  // namespace pihyst::python
