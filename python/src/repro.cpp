// pihyst.repro's reproductions (python/pihyst/repro.py wraps them).
#include <initializer_list>

#include "bindings.hpp"
#include "pihyst/repro/feedback.hpp"
#include "pihyst/repro/xy.hpp"
#include "pihyst/repro/repro.hpp"
#include "pihyst/repro/repro_json.hpp"
#include "pihyst/repro/table2.hpp"

namespace pihyst::python {
namespace {

nb::dict with_curves(const json& j, std::initializer_list<std::pair<const char*, const std::vector<double>*>> curves) {
  nb::dict d = nb::borrow<nb::dict>(to_python(j));
  nb::dict c;
  for (const auto& [name, v] : curves) c[name] = nb::cast(to_numpy(*v));
  d["curves"] = c;
  return d;
}
}  // namespace

void bind_repro(nb::module_& m) {
  // repro
  m.def(
      "_repro_eq9",
      [](const std::string& figure) {
        pihyst::repro::Eq9Result r;
        {
          nb::gil_scoped_release release;
          r = pihyst::repro::eq9();
        }
        return with_curves(pihyst::repro::eq9_json(figure, r), {{"x", &r.x}, {"y", &r.y}, {"x_recovered", &r.x_recovered}});
      },
      "figure"_a, "`pihyst repro eq9|fig5` (internal; use pihyst.repro).");
  m.def(
      "_repro_fig11",
      []() {
        pihyst::repro::Fig11Result r;
        {
          nb::gil_scoped_release release;
          r = pihyst::repro::fig11();
        }
        return with_curves(pihyst::repro::fig11_json(r), {{"sample", &r.t},
                                                          {"x_path", &r.x_path},
                                                          {"z_desired", &r.z_desired},
                                                          {"x_with", &r.x_with},
                                                          {"z_with", &r.z_with},
                                                          {"x_without", &r.x_without},
                                                          {"z_without", &r.z_without}});
      },
      "`pihyst repro fig11` (internal; use pihyst.repro).");
  m.def(
      "_repro_nonperiodic",
      [](std::uint64_t seed) {
        pihyst::repro::NonperiodicResult r;
        {
          nb::gil_scoped_release release;
          r = pihyst::repro::nonperiodic(seed);
        }
        return with_curves(pihyst::repro::nonperiodic_json(seed, r), {{"sample", &r.sample},
                                                                      {"z_desired", &r.z_desired},
                                                                      {"z_classical", &r.z_classical},
                                                                      {"z_singularity_free", &r.z_singularity_free},
                                                                      {"z_preview", &r.z_preview},
                                                                      {"x_preview", &r.x_preview}});
      },
      "seed"_a, "`pihyst repro nonperiodic` (internal; use pihyst.repro).");
  m.def(
      "_feedback_plant_config", [](std::uint64_t seed) { return pihyst::repro::feedback_plant(seed); }, "seed"_a,
      "The feedback study's plant (internal; use pihyst.repro.feedback_plant).");
  m.def(
      "_repro_feedback",
      [](std::uint64_t seed) {
        pihyst::repro::FeedbackStudyOptions opt;
        opt.seed = seed;
        pihyst::repro::FeedbackStudy st;
        {
          nb::gil_scoped_release release;
          st = pihyst::repro::feedback_study(opt);
        }
        nb::dict d = nb::borrow<nb::dict>(to_python(pihyst::repro::feedback_json(seed, st)));
        d["model"] = Model{st.model};
        return d;
      },
      "seed"_a, "`pihyst repro feedback` (internal; use pihyst.repro).");
  m.def(
      "_repro_xy",
      [](std::uint64_t seed) {
        pihyst::repro::XyStudyOptions opt;
        opt.seed = seed;
        pihyst::repro::XyStudy st;
        {
          nb::gil_scoped_release release;
          st = pihyst::repro::xy_study(opt);
        }
        nb::dict d = nb::borrow<nb::dict>(to_python(pihyst::repro::xy_json(seed, st)));
        nb::list models;
        for (const pihyst::io::ModelFile& m : st.models) models.append(Model{m});
        d["models"] = models;
        return d;
      },
      "seed"_a, "`pihyst repro xy` (internal; use pihyst.repro).");
  m.def(
      "_repro_table2",
      [](std::uint64_t seed, std::optional<std::vector<double>> thresholds) {
        pihyst::repro::Table2Options opt;
        opt.seed = seed;
        if (thresholds) opt.play_thresholds = *thresholds;
        pihyst::repro::Table2Result r;
        {
          nb::gil_scoped_release release;
          r = pihyst::repro::table2(opt);
        }
        nb::dict d = nb::borrow<nb::dict>(to_python(pihyst::repro::table2_json(opt, r)));
        d["model"] = Model{r.model};
        return d;
      },
      "seed"_a, "thresholds"_a = nb::none(), "`pihyst repro table2` (internal; use pihyst.repro).");
}

}  // namespace pihyst::python
