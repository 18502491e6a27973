#include "compensator.hpp"

#include "pihyst/text/number_text.hpp"

namespace pihyst::python {

void bind_compensator(nb::module_& m) {
  // Plan
  nb::class_<Plan>(m, "Plan",
                   "The result of Compensator.plan: unpacks as (x, z_model, flags); also error, rms_error, max_error,\n"
                   "clamped_samples, samples, method and preview (the preview counters, or None).")
      .def_prop_ro("x", [](const Plan& p) { return p.x; }, nb::rv_policy::automatic, "Input (V), float64 array.")
      .def_prop_ro("z_model", [](const Plan& p) { return p.z_model; }, nb::rv_policy::automatic,
                   "Displacement the model predicts for x, float64 array.")
      .def_prop_ro("flags", [](const Plan& p) { return p.flags; }, nb::rv_policy::automatic,
                   "Each sample's step flags (uint32 array of pihyst.STEP_* bits).")
      .def_prop_ro("error", [](const Plan& p) { return p.error; }, nb::rv_policy::automatic, "z_model - z_desired, float64 array.")
      .def_ro("rms_error", &Plan::rms_error, "rms of error (as `pihyst plan` prints it).")
      .def_ro("max_error", &Plan::max_error, "max |error|.")
      .def_ro("clamped_samples", &Plan::clamped_samples, "Samples with any flag set (round-off clamps).")
      .def_ro("samples", &Plan::samples, "Number of samples.")
      .def_ro("method", &Plan::method, "The compensator method.")
      .def_ro("preview", &Plan::preview, "Preview counters (reversals, inexact_samples, ...), or None.")
      .def("__len__", [](const Plan&) { return 3; }, "3: (x, z_model, flags).")
      .def(
          "__iter__", [](const Plan& p) { return nb::iter(nb::make_tuple(p.x, p.z_model, p.flags)); },
          "Iterates over (x, z_model, flags).")
      .def(
          "__getitem__",
          [](const Plan& p, int i) -> nb::object {
            if (i < 0) i += 3;
            if (i == 0) return nb::cast(p.x);
            if (i == 1) return nb::cast(p.z_model);
            if (i == 2) return nb::cast(p.flags);
            throw nb::index_error("Plan unpacks as (x, z_model, flags)");
          },
          "i"_a, "(x, z_model, flags)[i].")
      .def("__repr__", [](const Plan& p) {
        return "pihyst.Plan(" + std::to_string(p.samples) + " samples, " + p.method +
               ", rms_error=" + pihyst::text::number_text(p.rms_error) + ", max_error=" + pihyst::text::number_text(p.max_error) + ")";
      });

  // Compensator
  nb::class_<PyCompensator>(m, "Compensator", "The feed-forward compensator: the inverse of a model (docs/library.md).")
      .def(nb::init<const Model&, const std::string&, std::optional<double>>(), "model"_a,
           "method"_a = "singularity-free", "sample_period"_a = nb::none(),
           "A compensator for `model` with method 'singularity-free' (default), 'classical' or 'preview'.\n"
           "A model with creep needs `sample_period` (s), the period of the samples step() and plan() get.\n"
           "The model's conditioning decides whether it exists: pihyst.Error names the field and value.")
      .def("plan", &PyCompensator::plan, "z_desired"_a, "t"_a = nb::none(),
           nb::sig("def plan(self, z_desired: numpy.typing.NDArray[numpy.float64], t: "
                   "numpy.typing.NDArray[numpy.float64] | None = None) -> Plan"),
           "The input for a whole desired trajectory (um), as `pihyst plan` computes it: a fresh compensator\n"
           "(this object's step() state is left alone); the preview method gets each sample's next turning\n"
           "point from the whole trajectory. Returns a Plan, which unpacks as (x, z_model, flags). A set-point\n"
           "that needs an input outside the range raises pihyst.Error (field 'z', index the sample). For a\n"
           "model with creep, `t` (uniform) gives the sample period, else the constructor's. The GIL is released.")
      .def("step", &PyCompensator::step, "z"_a, "target"_a = nb::none(), "rate"_a = nb::none(), "lo"_a = nb::none(),
           "hi"_a = nb::none(),
           "One sample: returns (x, z_model, flags). `target`: the next extremum (preview); `rate`: this\n"
           "sample's rate (rate laws; None: from the model's rate source); `lo`, `hi`: this sample's input\n"
           "window. Never fails: a non-finite z is rejected (STEP_REJECTED, previous x held).")
      .def("reset", &PyCompensator::reset, "Back to the state after construction (the model's initial states).")
      .def_prop_ro("method", &PyCompensator::method, "'singularity-free', 'classical' or 'preview'.")
      .def_prop_ro("model", [](const PyCompensator& c) { return Model{c.model()}; }, "A copy of the model.")
      .def_prop_ro("reachable_range", &PyCompensator::reachable,
                   "(lo, hi): the displacement range of the model's major loop over the input range.")
      .def_prop_ro("reachable_range_now", &PyCompensator::reachable_now,
                   "(lo, hi): what the last step() could reach, the range its STEP_UNREACHABLE flag checks: "
                   "reachable_range without creep; with creep the major loop shifted by that sample's creep "
                   "output K_k, S[y_range + K_k] (math.md §8.4).")
      .def_prop_ro("preview_status", &PyCompensator::preview_status,
                   "The preview counters of step() so far (reversals, inexact_samples, ...).");

  m.attr("STEP_OK") = static_cast<std::uint32_t>(pihyst::step_ok);
  m.attr("STEP_CLAMPED_LOW") = static_cast<std::uint32_t>(pihyst::step_clamped_low);
  m.attr("STEP_CLAMPED_HIGH") = static_cast<std::uint32_t>(pihyst::step_clamped_high);
  m.attr("STEP_REJECTED") = static_cast<std::uint32_t>(pihyst::step_rejected);
  m.attr("STEP_UNREACHABLE") = static_cast<std::uint32_t>(pihyst::step_unreachable);
  m.attr("STEP_WEIGHTS_HELD") = static_cast<std::uint32_t>(pihyst::step_weights_held);
  m.attr("STEP_RATE_BEYOND_RANGE") = static_cast<std::uint32_t>(pihyst::step_rate_beyond_range);
}

}  // namespace pihyst::python
