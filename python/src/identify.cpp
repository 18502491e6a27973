// pihyst.identify's fit (pihyst/__init__.py wraps it).
#include <functional>

#include "bindings.hpp"
#include "pihyst/identify_tool/coupled_identify.hpp"
#include "pihyst/identify_tool/identify_model.hpp"

namespace pihyst::python {
namespace {

nb::tuple identify(nb::list records, std::vector<std::string> sources, pihyst::identify_tool::IdentifySettings s, nb::object progress) {
  if (records.size() == 0) throw BindingError("identify: no records given", "records");
  if (sources.size() != records.size()) throw nb::value_error("identify: one source name per record");
  pihyst::identify_tool::check_identify_settings(s);  // the options first, as the tool does
  std::vector<pihyst::identify::Record> recs;
  for (std::size_t r = 0; r < records.size(); ++r) {
    nb::handle rec = records[r];
    if (!nb::isinstance<nb::tuple>(rec) || nb::len(rec) != 3)
      throw nb::type_error("identify: each record must be a (t, x, z) tuple");
    const std::string& src = sources[r];
    std::vector<double> t;
    if (!rec[0].is_none()) t = to_vector(as_array(rec[0], (src + " t").c_str()));
    std::vector<double> x = to_vector(as_array(rec[1], (src + " x").c_str()));
    std::vector<double> z = to_vector(as_array(rec[2], (src + " z").c_str()));
    recs.push_back(pihyst::identify_tool::identify_record(src, std::move(t), std::move(x), std::move(z), {}, s));
  }
  std::string data;
  for (const auto& src : sources) data += (data.empty() ? "" : ", ") + src;
  // The callback is called with the GIL taken for it. It captures a handle (no reference
  // counting: the fit copies the std::function without the GIL; `progress` outlives the
  // fit); an exception it raises is kept, later calls are skipped, and it is raised after
  // the fit (never thrown through the solver's C code).
  std::optional<nb::python_error> callback_error;
  if (!progress.is_none()) {
    nb::handle callback = progress;
    s.progress = [callback, &callback_error](double f) {
      nb::gil_scoped_acquire acquire;
      if (callback_error) return;
      try {
        callback(f);
      } catch (nb::python_error& e) {
        callback_error.emplace(std::move(e));
      }
    };
  }
  pihyst::identify_tool::IdentifiedModel im;
  {
    nb::gil_scoped_release release;
    im = pihyst::identify_tool::identify_model(recs, s, data);
  }
  s.progress = nullptr;
  if (callback_error) {
    callback_error->restore();
    throw nb::python_error();
  }
  json j = pihyst::identify_tool::identify_json(im, s, recs.size());
  const auto& rep = im.fit.report;
  j["equation_error_max"] = rep.equation_max;
  j["rank"] = rep.rank;
  if (!im.fit.has_creep())
    for (const char* k : {"creep_thresholds", "creep_time_constants", "creep_weights", "creep_weight_form", "creep_source",
                          "creep_holds", "creep_hold_seconds"})
      j[k] = nullptr;
  if (s.method != "rate") {
    j["rate_slopes"] = nullptr;
    j["record_velocities"] = nullptr;
    j["sign_change_velocity"] = nullptr;
  }
  Model m;
  m.file = io::parse_model(io::to_toml(im.model), "identified model");
  return nb::make_tuple(std::move(m), to_python(j));
}
// Records of many axes: each a (t or None, [x0, x1, ...], [z0, z1, ...]) tuple; the coupled
// identification of `pihyst identify` (coupled_identify.hpp). Returns ([Model per axis],
// the report dict with the tool's keys).
nb::tuple identify_axes(nb::list records, std::vector<std::string> sources, pihyst::identify_tool::IdentifySettings s) {
  if (records.size() == 0) throw BindingError("identify: no records given", "records");
  if (sources.size() != records.size()) throw nb::value_error("identify: one source name per record");
  pihyst::identify_tool::check_identify_settings(s);
  std::vector<pihyst::identify_tool::AxesRecord> recs;
  for (std::size_t r = 0; r < records.size(); ++r) {
    nb::handle rec = records[r];
    if (!nb::isinstance<nb::tuple>(rec) || nb::len(rec) != 3)
      throw nb::type_error("identify: each record of many axes must be a (t, [x0, ...], [z0, ...]) tuple");
    const std::string& src = sources[r];
    pihyst::identify_tool::AxesRecord a;
    a.source = src;
    if (!rec[0].is_none()) a.t = to_vector(as_array(rec[0], (src + " t").c_str()));
    nb::list xs = nb::borrow<nb::list>(rec[1]), zs = nb::borrow<nb::list>(rec[2]);
    for (std::size_t i = 0; i < xs.size(); ++i)
      a.x.push_back(to_vector(as_array(xs[i], (src + " x" + std::to_string(i)).c_str())));
    for (std::size_t i = 0; i < zs.size(); ++i)
      a.z.push_back(to_vector(as_array(zs[i], (src + " z" + std::to_string(i)).c_str())));
    recs.push_back(std::move(a));
  }
  std::string data;
  for (const auto& src : sources) data += (data.empty() ? "" : ", ") + src;
  pihyst::identify_tool::CoupledIdentified im;
  {
    nb::gil_scoped_release release;
    im = pihyst::identify_tool::identify_coupled(recs, s, data);
  }
  nb::list models;
  for (const auto& ax : im.axes) {
    Model m;
    m.file = io::parse_model(io::to_toml(ax.model), "identified model");
    models.append(std::move(m));
  }
  return nb::make_tuple(models, to_python(pihyst::identify_tool::coupled_identify_json(im, s, recs.size())));
}

}  // namespace

void bind_identify(nb::module_& m) {
  // identify (pihyst/__init__.py wraps it: records as arrays or mappings, the report as a dataclass)
  nb::class_<pihyst::identify_tool::IdentifySettings>(m, "_IdentifySettings", "The options of `pihyst identify` (internal).")
      .def(nb::init<>())
      .def_rw("plays", &pihyst::identify_tool::IdentifySettings::plays)
      .def_rw("dead_zones", &pihyst::identify_tool::IdentifySettings::dead_zones)
      .def_rw("plays_given", &pihyst::identify_tool::IdentifySettings::plays_given)
      .def_rw("dead_zones_given", &pihyst::identify_tool::IdentifySettings::dead_zones_given)
      .def_rw("method", &pihyst::identify_tool::IdentifySettings::method)
      .def_rw("layout", &pihyst::identify_tool::IdentifySettings::layout)
      .def_rw("thresholds", &pihyst::identify_tool::IdentifySettings::thresholds)
      .def_rw("dz_thresholds", &pihyst::identify_tool::IdentifySettings::dz_thresholds)
      .def_rw("constraints", &pihyst::identify_tool::IdentifySettings::constraints)
      .def_rw("dead_zone_weight", &pihyst::identify_tool::IdentifySettings::dead_zone_weight)
      .def_rw("free_thresholds", &pihyst::identify_tool::IdentifySettings::free_thresholds)
      .def_rw("rate_signal", &pihyst::identify_tool::IdentifySettings::rate_signal)
      .def_rw("input_min", &pihyst::identify_tool::IdentifySettings::input_min)
      .def_rw("input_max", &pihyst::identify_tool::IdentifySettings::input_max)
      .def_rw("z_offset", &pihyst::identify_tool::IdentifySettings::z_offset)
      .def_rw("skip_start", &pihyst::identify_tool::IdentifySettings::skip_start)
      .def_rw("max_evaluations", &pihyst::identify_tool::IdentifySettings::max_evaluations)
      .def_rw("name", &pihyst::identify_tool::IdentifySettings::name)
      .def_rw("creep", &pihyst::identify_tool::IdentifySettings::creep)
      .def_rw("creep_time_constants", &pihyst::identify_tool::IdentifySettings::creep_time_constants)
      .def_rw("creep_weights", &pihyst::identify_tool::IdentifySettings::creep_weights)
      .def_rw("creep_ridge", &pihyst::identify_tool::IdentifySettings::creep_ridge)
      .def_rw("auto_structure", &pihyst::identify_tool::IdentifySettings::auto_structure)
      .def_rw("creep_source", &pihyst::identify_tool::IdentifySettings::creep_source)
      .def_rw("creep_hold_settle", &pihyst::identify_tool::IdentifySettings::creep_hold_settle)
      .def_rw("dynamics", &pihyst::identify_tool::IdentifySettings::dynamics);
  m.def("_identify_axes", &identify_axes, "records"_a, "sources"_a, "settings"_a,
        "Coupled fit (internal; use pihyst.identify): records as (t or None, [x0, ...], [z0, ...]) tuples. Returns\n"
        "([Model per axis], report dict with `pihyst identify`'s keys for records of many axes).");
  m.def("_identify", &identify, "records"_a, "sources"_a, "settings"_a, "progress"_a = nb::none(),
        "Fit (internal; use pihyst.identify): records as (t or None, x, z) tuples of float64 arrays. Returns\n"
        "(Model, report dict with `pihyst identify`'s keys). The GIL is released during the fit.");
}

}  // namespace pihyst::python
