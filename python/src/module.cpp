// pihyst._pihyst: the Python bindings (docs/python.md). Every computation calls the
// function the pihyst tool calls (pihyst::tools::plan_trajectory, pihyst::tools::simulate_model,
// pihyst::identify_tool::identify_model, pihyst::tools::model_info_json, repro::*), so Python and the tool agree to
// the last bit. Batch work releases the GIL; arrays in are float64 (checked here, with
// a message that says what was given); arrays out own the C++ result (no copy).
#include <cmath>
#include <cstdlib>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>
#include <nlohmann/json.hpp>

#include "pihyst/compensator.hpp"
#include "pihyst/text/error_text.hpp"
#include "pihyst/identify/fit_error.hpp"
#include "pihyst/io/atomic_file.hpp"
#include "pihyst/identify_tool/identify_model.hpp"
#include "pihyst/text/method_text.hpp"
#include "pihyst/io/model_file.hpp"
#include "pihyst/tools/model_info.hpp"
#include "pihyst/tools/plan.hpp"
#include "pihyst/io/preview_json.hpp"
#include "pihyst/tools/simulate.hpp"
#include "pihyst/tools/run_period.hpp"
#include "pihyst/tools/validate.hpp"
#include "pihyst/offline/trajectory_tools.hpp"
#include "pihyst/rate_model.hpp"
#include "pihyst/repro/repro.hpp"
#include "pihyst/repro/repro_json.hpp"
#include "pihyst/repro/table2.hpp"
#include "pihyst/text/sample_period.hpp"
#include "pihyst/driver/config_error.hpp"
#include "pihyst/runtime/plant_from_model.hpp"
#include "pihyst/runtime/plant_run.hpp"
#include "pihyst/runtime/sim_plant.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace {

namespace io = pihyst::io;
using nlohmann::json;

// ---- errors -------------------------------------------------------------------------

PyObject* error_type = nullptr;  // pihyst.Error (a ValueError)

// A refusal raised from the bindings themselves, with the shape of the library's errors.
struct BindingError : std::runtime_error {
  BindingError(const std::string& what, std::string f, std::size_t i = pihyst::no_index,
               double v = std::numeric_limits<double>::quiet_NaN())
      : std::runtime_error(what), field(std::move(f)), index(i), value(v) {}
  std::string field;
  std::size_t index;
  double value;
};

void raise_error(const char* what, const std::string& field, std::size_t index, double value) {
  nb::object err = nb::steal(PyObject_CallFunction(error_type, "s", what));
  if (!err.is_valid()) return;  // the call set its own exception
  nb::object none = nb::none();
  err.attr("field") = field.empty() ? none : nb::cast(field);
  err.attr("index") = index == pihyst::no_index ? none : nb::cast(index);
  err.attr("value") = field.empty() && std::isnan(value) ? none : nb::cast(value);
  PyErr_SetObject(error_type, err.ptr());
}

void translate(const std::exception_ptr& p, void*) {
  try {
    std::rethrow_exception(p);
  } catch (const io::InputError& e) {
    raise_error(e.what(), e.field(), e.index(), e.value());
  } catch (const pihyst::identify::FitError& e) {
    if (e.kind() == pihyst::identify::FitError::Kind::result) {
      PyErr_SetString(PyExc_RuntimeError, e.what());
    } else {
      raise_error(e.what(), e.field(), e.index(), e.value());
    }
  } catch (const BindingError& e) {
    raise_error(e.what(), e.field, e.index, e.value);
  } catch (const pihyst::driver::ConfigError& e) {  // the simulated plant's configuration
    raise_error(e.what(), e.field(), e.index(), std::strtod(e.value().c_str(), nullptr));
  }
}

// ---- arrays -------------------------------------------------------------------------

using InArray = nb::ndarray<const double, nb::ndim<1>, nb::device::cpu>;

std::string py_str(nb::handle h) {
  nb::object s = nb::steal(PyObject_Str(h.ptr()));
  if (!s.is_valid()) throw nb::python_error();
  return nb::cast<std::string>(s);
}

std::string describe(nb::handle h) {
  std::string s = nb::type_name(h.type()).c_str();
  if (nb::hasattr(h, "dtype") && nb::hasattr(h, "shape"))
    s = py_str(h.attr("dtype")) + " array of shape " + py_str(h.attr("shape"));
  return s;
}

// A 1-D float64 array (any stride), or a TypeError/ValueError that says what was given.
InArray as_array(nb::handle h, const char* name) {
  InArray a;
  if (nb::try_cast<InArray>(h, a, false)) return a;
  if (nb::hasattr(h, "dtype") && nb::hasattr(h, "ndim")) {
    const bool f64 = py_str(h.attr("dtype")) == "float64";
    if (f64 && nb::cast<int>(h.attr("ndim")) != 1)
      throw nb::value_error((std::string(name) + ": expected a 1-D array, got " + describe(h)).c_str());
    if (f64) throw nb::type_error((std::string(name) + ": expected a CPU float64 array, got " + describe(h)).c_str());
  }
  throw nb::type_error((std::string(name) + ": expected a 1-D float64 numpy array, got " + describe(h) +
                        " (convert with numpy.asarray(" + name + ", dtype=float))")
                           .c_str());
}

std::vector<double> to_vector(const InArray& a) {
  std::vector<double> v(a.shape(0));
  auto view = a.view();
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = view(i);
  return v;
}

template <class T>
using OutArray = nb::ndarray<nb::numpy, T, nb::ndim<1>>;

// A numpy array that owns `v` (moved, not copied).
template <class T>
OutArray<T> to_numpy(std::vector<T>&& v) {
  auto* owned = new std::vector<T>(std::move(v));
  nb::capsule owner(owned, [](void* p) noexcept { delete static_cast<std::vector<T>*>(p); });
  const std::size_t n = owned->size();
  return OutArray<T>(owned->data(), {n}, owner);
}

template <class T>
OutArray<T> to_numpy(const std::vector<T>& v) {
  return to_numpy(std::vector<T>(v));
}

// A read-only view of `v`, kept alive by `owner` (the Python object holding v).
nb::object view_of(const std::vector<double>& v, nb::handle owner) {
  return nb::cast(nb::ndarray<nb::numpy, const double, nb::ndim<1>>(v.data(), {v.size()}, owner), nb::rv_policy::reference);
}

nb::object to_python(const json& j) {
  switch (j.type()) {
    case json::value_t::null: return nb::none();
    case json::value_t::boolean: return nb::bool_(j.get<bool>());
    case json::value_t::number_integer: return nb::int_(j.get<std::int64_t>());
    case json::value_t::number_unsigned: return nb::int_(j.get<std::uint64_t>());
    case json::value_t::number_float: return nb::float_(j.get<double>());
    case json::value_t::string: return nb::str(j.get<std::string>().c_str());
    case json::value_t::array: {
      nb::list l;
      for (const json& e : j) l.append(to_python(e));
      return std::move(l);
    }
    case json::value_t::object: {
      nb::dict d;
      for (auto it = j.begin(); it != j.end(); ++it) d[it.key().c_str()] = to_python(it.value());
      return std::move(d);
    }
    default: return nb::none();
  }
}

// ---- Model ----------------------------------------------------------------------------

struct Model {
  io::ModelFile file;
};

pihyst::Method method_of(const std::string& text) {
  if (const auto m = pihyst::text::parse_method(text)) return *m;
  throw BindingError("method: '" + text + "' is not one of " + pihyst::text::method_choices_text(), "method");
}

pihyst::RateSource rate_source_of(const std::string& s) {
  if (s == "desired_output") return pihyst::RateSource::desired_output;
  if (s == "input") return pihyst::RateSource::input;
  if (s == "external") return pihyst::RateSource::external;
  throw BindingError("rate.source: '" + s + "' is not one of desired_output, input, external", "rate.source");
}

// From arrays: validated exactly as a model file is (the round trip through the loader,
// whose messages name the model file's fields).
Model model_from_arrays(std::vector<double> thresholds, std::vector<double> weights, std::vector<double> dz_thresholds,
                        std::vector<double> dz_weights, double input_min, double input_max,
                        std::optional<std::vector<double>> initial, std::optional<std::vector<double>> rate_slopes,
                        const std::string& rate_source, std::optional<double> sample_period, double time_constant,
                        double rate_initial, double c, std::optional<double> zero_tolerance, double loop_bottom,
                        std::optional<double> loop_top, const std::string& name, const std::string& description,
                        std::optional<std::vector<double>> creep_thresholds,
                        std::optional<std::vector<double>> creep_time_constants,
                        std::optional<std::vector<double>> creep_weights) {
  io::ModelFile m;
  if (creep_thresholds) m.creep_thresholds = std::move(*creep_thresholds);
  if (creep_time_constants) m.creep_time_constants = std::move(*creep_time_constants);
  if (creep_weights) m.creep_weights = std::move(*creep_weights);
  m.name = name;
  m.description = description;
  m.play_thresholds = std::move(thresholds);
  m.play_weights = std::move(weights);
  if (initial) m.play_initial = std::move(*initial);
  m.dz_thresholds = std::move(dz_thresholds);
  m.dz_weights = std::move(dz_weights);
  m.input_min = input_min;
  m.input_max = input_max;
  m.c = c;
  if (zero_tolerance) m.zero_tolerance = *zero_tolerance;
  m.loop.bottom = loop_bottom;
  if (loop_top) m.loop.top = *loop_top;
  if (rate_slopes) {
    if (rate_slopes->empty()) throw BindingError("Model: rate_slopes must not be empty (give None for no rate law)", "play.rate_slopes");
    m.rate_slopes = std::move(*rate_slopes);
    m.rate.source = rate_source_of(rate_source);
    m.rate.sample_period = sample_period ? *sample_period : std::numeric_limits<double>::quiet_NaN();
    m.rate.time_constant = time_constant;
    m.rate.initial_rate = rate_initial;
  } else if (sample_period) {
    throw BindingError("Model: sample_period needs rate_slopes (the weights' slopes in the rate)", "rate.sample_period");
  }
  Model out;
  out.file = io::parse_model(io::to_toml(m), "Model");
  return out;
}

// The sample period of a run (NaN where the model needs none): the explicit
// `sample_period`, t's uniform step and the rate law's rate.sample_period reconciled by
// pihyst::tools::run_sample_period (every contradiction refused, naming both values), as
// the tool does for its time column.
double run_period(const io::ModelFile& m, nb::handle t_obj, std::optional<double> sample_period) {
  std::optional<double> t_period;
  if (!t_obj.is_none() && (pihyst::tools::needs_run_period(m) || sample_period)) {
    const std::vector<double> t = to_vector(as_array(t_obj, "t"));
    const pihyst::text::UniformPeriod u = pihyst::text::uniform_period(t);
    const std::string why = pihyst::tools::needs_run_period(m)
                                ? std::string(m.rate_dependent() ? "the model's rate law" : "the model's creep ([creep])")
                                : "sample_period";
    if (!std::isfinite(u.period))
      throw BindingError("t: " + why + " needs at least two samples", "t");
    if (!u.uniform())
      throw BindingError("t sample " + std::to_string(u.bad) + ": the step " + pihyst::text::number_text(u.bad_step) +
                             " s differs from the mean sample period " + pihyst::text::number_text(u.period) +
                             " s by more than 1 % (" + why + " needs a uniform time column)",
                         "t", u.bad, u.bad_step);
    t_period = u.period;
  }
  return pihyst::tools::run_sample_period(m, t_period, sample_period, "t");
}

OutArray<double> simulate(const Model& m, nb::handle x_obj, nb::handle t_obj, std::optional<double> sample_period) {
  const InArray x = as_array(x_obj, "x");
  if (!t_obj.is_none()) {
    const InArray t = as_array(t_obj, "t");
    if (t.shape(0) != x.shape(0))
      throw nb::value_error(("t and x differ in length (" + std::to_string(t.shape(0)) + " and " +
                             std::to_string(x.shape(0)) + ")")
                                .c_str());
    auto tv = t.view();
    for (std::size_t i = 1; i < t.shape(0); ++i)
      if (!(tv(i) > tv(i - 1)))
        throw BindingError("t sample " + std::to_string(i) + ": " + pihyst::text::number_text_apart(tv(i), tv(i - 1)) +
                               " is not after the previous t = " + pihyst::text::number_text_apart(tv(i - 1), tv(i)) +
                               " (time must increase)",
                           "t", i, tv(i));
  }
  const double period = run_period(m.file, t_obj, sample_period);
  std::vector<double> z;
  {
    nb::gil_scoped_release release;
    if (x.stride(0) == 1) {
      z = pihyst::tools::simulate_model(m.file, x.data(), x.shape(0), "x", {}, period);
    } else {
      const std::vector<double> xv = to_vector(x);
      z = pihyst::tools::simulate_model(m.file, xv.data(), xv.size(), "x", {}, period);
    }
  }
  return to_numpy(std::move(z));
}

// What `pihyst validate` prints for one record (t may be None), and the model's z.
nb::object validate(const Model& m, nb::handle t_obj, nb::handle x_obj, nb::handle z_obj, std::optional<double> skip_start) {
  pihyst::tools::ValidationRecord r;
  r.x = to_vector(as_array(x_obj, "x"));
  r.z = to_vector(as_array(z_obj, "z"));
  if (!t_obj.is_none()) r.t = to_vector(as_array(t_obj, "t"));
  pihyst::tools::Validation v;
  {
    nb::gil_scoped_release release;
    v = pihyst::tools::validate_model(m.file, {r}, skip_start ? *skip_start : std::numeric_limits<double>::quiet_NaN());
  }
  nb::dict d = nb::borrow<nb::dict>(to_python(pihyst::tools::validation_json(v)));
  d["z_model"] = to_numpy(std::move(v.records[0].z_model));
  return std::move(d);
}

// ---- Compensator --------------------------------------------------------------------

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

// ---- identify -----------------------------------------------------------------------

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

// ---- the simulated plant ----------------------------------------------------------------

class Plant {
 public:
  Plant(pihyst::runtime::SimPlantConfig cfg, double rate_hz) : cfg_(std::move(cfg)), period_(1.0 / rate_hz) {
    if (!(std::isfinite(rate_hz) && rate_hz > 0))
      throw BindingError("sim.Plant: rate_hz = " + pihyst::text::number_text(rate_hz) + ": must be a finite number > 0",
                         "rate_hz", pihyst::no_index, rate_hz);
    reset();
  }

  void reset() {
    plant_ = std::make_unique<pihyst::runtime::OpenLoopSampler>(cfg_, period_);  // validates (ConfigError: ValueError)
    saturated_ = 0;
  }

  // One period: x held on the D/A, then the reading (as Table II's records are taken).
  pihyst::runtime::OpenLoopSample sample(double x) {
    pihyst::runtime::OpenLoopSample s;
    try {
      s = plant_->sample(x);
    } catch (const std::runtime_error& e) {
      throw std::runtime_error(std::string("sim.Plant: ") + e.what());
    }
    if (s.saturated) ++saturated_;
    return s;
  }

  std::tuple<OutArray<double>, OutArray<double>, OutArray<double>> run(nb::handle x_obj) {
    const std::vector<double> x = to_vector(as_array(x_obj, "x"));
    std::vector<double> z(x.size()), zt(x.size()), applied(x.size());
    {
      nb::gil_scoped_release release;
      for (std::size_t i = 0; i < x.size(); ++i) {
        if (!std::isfinite(x[i]))
          throw BindingError("x sample " + std::to_string(i) + " is not finite", "x", i, x[i]);
        const pihyst::runtime::OpenLoopSample smp = sample(x[i]);
        z[i] = smp.reading_um;
        zt[i] = smp.true_um;
        applied[i] = smp.dac_v;
      }
    }
    return {to_numpy(std::move(z)), to_numpy(std::move(zt)), to_numpy(std::move(applied))};
  }

  std::tuple<OutArray<double>, OutArray<double>, OutArray<double>> track(nb::handle z_obj, PyCompensator& comp) {
    const std::vector<double> zd = to_vector(as_array(z_obj, "z_desired"));
    std::vector<double> x(zd.size()), z(zd.size()), zt(zd.size());
    {
      nb::gil_scoped_release release;
      pihyst::offline::ExtremumTargets targets;
      const bool preview = comp.method_enum() == pihyst::Method::preview;
      if (preview) targets = pihyst::offline::next_extremum_targets(zd);
      for (std::size_t i = 0; i < zd.size(); ++i) {
        pihyst::StepInput<double> in;
        in.z = zd[i];
        if (preview) {
          in.target = targets.value[i];
          in.target_known = targets.known[i] != 0;
        }
        x[i] = comp.step_raw(in).x;
        const pihyst::runtime::OpenLoopSample smp = sample(x[i]);
        z[i] = smp.reading_um;
        zt[i] = smp.true_um;
      }
    }
    return {to_numpy(std::move(x)), to_numpy(std::move(z)), to_numpy(std::move(zt))};
  }

  double period() const { return period_; }
  std::uint64_t samples() const { return plant_->samples(); }
  std::uint64_t saturated_readings() const { return saturated_; }  // at an end of the A/D range
  const pihyst::runtime::SimPlantConfig& config() const { return cfg_; }
  std::vector<double> cumulative_weights_at(double v) const { return plant_->plant().cumulative_weights_at(v); }

 private:
  pihyst::runtime::SimPlantConfig cfg_;
  double period_;
  std::unique_ptr<pihyst::runtime::OpenLoopSampler> plant_;
  std::uint64_t saturated_ = 0;
};

// ---- repro --------------------------------------------------------------------------

nb::dict with_curves(const json& j, std::initializer_list<std::pair<const char*, const std::vector<double>*>> curves) {
  nb::dict d = nb::borrow<nb::dict>(to_python(j));
  nb::dict c;
  for (const auto& [name, v] : curves) c[name] = nb::cast(to_numpy(*v));
  d["curves"] = c;
  return d;
}

}  // namespace

NB_MODULE(_pihyst, m) {
  m.doc() = "pihyst's C++ core: models, identification, compensators, the simulated plant, the paper's reproductions";

  error_type = PyErr_NewExceptionWithDoc(
      "pihyst.Error",
      "Bad input refused by pihyst (a ValueError). str(e) is the pihyst tool's message; .field names the\n"
      "model-file field or option, .index the element or sample, .value the offending value (None when\n"
      "not known apart).",
      PyExc_ValueError, nullptr);
  for (const char* a : {"field", "index", "value"}) PyObject_SetAttrString(error_type, a, Py_None);
  m.attr("Error") = nb::handle(error_type);
  nb::register_exception_translator(translate);

  m.def(
      "_write_output",
      [](const std::string& path, nb::bytes data, const std::string& option) {
        std::string bytes(data.c_str(), data.size());
        nb::gil_scoped_release unlocked;  // a FIFO's reader may be this process's other thread
        io::write_file_atomically(path, bytes, option);
      },
      "path"_a, "data"_a, "option"_a = "path",
      "Write `data` to `path` by the project's one output rule (docs/cli.md, \"Outputs\"); pihyst.Error on failure.");

  // Model
  nb::class_<Model>(m, "Model", "A Prandtl-Ishlinskii model with dead zone (a model file's contents, docs/model-file.md).")
      .def("__init__", [](Model* self, std::vector<double> thresholds, std::vector<double> weights, std::vector<double> dz_thresholds,
                       std::vector<double> dz_weights, double input_min, double input_max,
                       std::optional<std::vector<double>> initial, std::optional<std::vector<double>> rate_slopes,
                       const std::string& rate_source, std::optional<double> sample_period, double time_constant,
                       double rate_initial, double c, std::optional<double> zero_tolerance, double loop_bottom,
                       std::optional<double> loop_top, const std::string& name, const std::string& description,
                       std::optional<std::vector<double>> creep_thresholds,
                       std::optional<std::vector<double>> creep_time_constants,
                       std::optional<std::vector<double>> creep_weights) {
             new (self) Model(model_from_arrays(std::move(thresholds), std::move(weights), std::move(dz_thresholds),
                                                std::move(dz_weights), input_min, input_max, std::move(initial),
                                                std::move(rate_slopes), rate_source, sample_period, time_constant,
                                                rate_initial, c, zero_tolerance, loop_bottom, loop_top, name, description,
                                                std::move(creep_thresholds), std::move(creep_time_constants),
                                                std::move(creep_weights)));
           },
           "thresholds"_a, "weights"_a, "dz_thresholds"_a = std::vector<double>{0.0},
           "dz_weights"_a = std::vector<double>{1.0}, "input_min"_a = 0.0, "input_max"_a = 10.0, nb::kw_only(),
           "initial"_a = nb::none(), "rate_slopes"_a = nb::none(), "rate_source"_a = "desired_output",
           "sample_period"_a = nb::none(), "time_constant"_a = 0.0, "rate_initial"_a = 0.0, "c"_a = 1.0,
           "zero_tolerance"_a = nb::none(), "loop_bottom"_a = 0.0, "loop_top"_a = nb::none(), "name"_a = "",
           "description"_a = "", "creep_thresholds"_a = nb::none(), "creep_time_constants"_a = nb::none(),
           "creep_weights"_a = nb::none(),
           "A model from its parameters: play thresholds r (V) and weights w, dead-zone thresholds d and\n"
           "weights ws (default: none, the identity), the input range (V); optionally initial play states,\n"
           "a rate law w_k(v) = weights_k + rate_slopes_k v with its rate estimate, and the singularity-free\n"
           "options; a creep operator (creep_thresholds r_c, creep_time_constants tau (s), creep_weights u: one\n"
           "per threshold, or per threshold and tau, thresholds-major; docs/math.md §8). Validated as a model\n"
           "file is; pihyst.Error names the model file's field.")
      .def_static("from_toml", [](const std::string& path) { return Model{io::load_model_file(path)}; }, "path"_a,
                  "Load a model file (TOML, docs/model-file.md).")
      .def_static("from_toml_text",
                  [](const std::string& text, const std::string& source) { return Model{io::parse_model(text, source)}; },
                  "text"_a, "source"_a = "<string>", "Parse model-file text; `source` names it in messages.")
      .def(
          "to_toml",
          [](const Model& self, std::optional<std::string> path) {
            std::string text = io::to_toml(self.file);
            if (path) {
              io::check_output_path(*path, "path");
              io::write_file_atomically(*path, text, "path");
            }
            return text;
          },
          "path"_a = nb::none(),
          "The model file's text (17 significant digits: it loads back to the same numbers); with `path`, also\n"
          "written there atomically (a temporary file renamed over it).")
      .def("simulate", &simulate, "x"_a, "t"_a = nb::none(), "sample_period"_a = nb::none(),
           nb::sig("def simulate(self, x: numpy.typing.NDArray[numpy.float64], t: numpy.typing.NDArray[numpy.float64] | "
                   "None = None, sample_period: float | None = None) -> numpy.typing.NDArray[numpy.float64]"),
           "z = Gamma[x] over a whole input record (V -> um) from the model's initial state, with its rate law\n"
           "and creep if it has them, as `pihyst simulate` computes it. `t` (optional, s) must increase; the\n"
           "rate law's sample period is the model's; creep needs the run's: `sample_period`, or t's uniform\n"
           "step (as the tool takes it from its time column). The GIL is released.")
      .def("validate", &validate, "t"_a.none(), "x"_a, "z"_a, "skip_start"_a = nb::none(),
           nb::sig("def validate(self, t: numpy.typing.NDArray[numpy.float64] | None, x: numpy.typing.NDArray[numpy.float64], "
                   "z: numpy.typing.NDArray[numpy.float64], skip_start: float | None = None) -> dict"),
           "What `pihyst validate` prints for one measured record (t, x, z as recorded: s, V, um): samples,\n"
           "rms_error, max_error, mean_error, straight_line_rms_error and records[0] (fit_from, skipped_s, rule,\n"
           "initial_turning_point), plus z_model (the model's displacement, sensor coordinates). `skip_start`\n"
           "(s): left out of the errors at the start; None: none from x = 0, else until the plays' memory is\n"
           "wiped. The GIL is released.")
      .def_prop_ro("output_offset", [](const Model& s) { return s.file.output_offset; },
                   "The sensor's reading (um) where the model's output is 0 (the model file's output.offset).")
      .def(
          "conditioning", [](const Model& self) { return to_python(pihyst::tools::model_info_json(self.file)); },
          "What `pihyst info` prints: cumulative_sums (S), sign_pattern, well_conditioned, and singularity_free\n"
          "{w2, x, a, b} (the transformed weights and Table I points), or the reason they do not exist.")
      .def_prop_ro("thresholds", [](nb::handle h) { return view_of(nb::cast<Model&>(h).file.play_thresholds, h); },
                   "Play thresholds r (V), a read-only view (no copy).")
      .def_prop_ro("weights", [](nb::handle h) { return view_of(nb::cast<Model&>(h).file.play_weights, h); },
                   "Play weights w (the weights at rate 0 for a rate law), a read-only view (no copy).")
      .def_prop_ro("initial", [](nb::handle h) { return view_of(nb::cast<Model&>(h).file.play_initial, h); },
                   "Initial play states (empty: all 0), a read-only view.")
      .def_prop_ro("dz_thresholds", [](nb::handle h) { return view_of(nb::cast<Model&>(h).file.dz_thresholds, h); },
                   "Dead-zone thresholds d, a read-only view.")
      .def_prop_ro("dz_weights", [](nb::handle h) { return view_of(nb::cast<Model&>(h).file.dz_weights, h); },
                   "Dead-zone weights ws, a read-only view.")
      .def_prop_ro("rate_slopes", [](nb::handle h) { return view_of(nb::cast<Model&>(h).file.rate_slopes, h); },
                   "Rate slopes beta (empty: rate-independent), a read-only view.")
      .def_prop_ro("creep_thresholds", [](nb::handle h) { return view_of(nb::cast<Model&>(h).file.creep_thresholds, h); },
                   "Creep thresholds (V; empty: no creep), a read-only view.")
      .def_prop_ro("creep_time_constants",
                   [](nb::handle h) { return view_of(nb::cast<Model&>(h).file.creep_time_constants, h); },
                   "Creep time constants tau (s), a read-only view.")
      .def_prop_ro("creep_weights", [](nb::handle h) { return view_of(nb::cast<Model&>(h).file.creep_weights, h); },
                   "Creep weights (per threshold, or per threshold and tau), a read-only view.")
      .def_prop_ro("has_creep", [](const Model& s) { return s.file.has_creep(); }, "True when the model has creep.")
      .def_prop_ro("input_min", [](const Model& s) { return s.file.input_min; }, "Lowest input (V).")
      .def_prop_ro("input_max", [](const Model& s) { return s.file.input_max; }, "Highest input (V).")
      .def_prop_ro("name", [](const Model& s) { return s.file.name; }, "The model's name (may be empty).")
      .def_prop_ro("description", [](const Model& s) { return s.file.description; }, "The model's description.")
      .def_prop_ro("source", [](const Model& s) { return s.file.source; }, "Where it was read from (messages).")
      .def_prop_ro("rate_dependent", [](const Model& s) { return s.file.rate_dependent(); },
                   "True when the model has a rate law.")
      .def_prop_ro(
          "rate",
          [](const Model& s) -> nb::object {
            if (!s.file.rate_dependent()) return nb::none();
            nb::dict d;
            d["source"] = pihyst::rate_source_name(s.file.rate.source);
            d["sample_period"] = s.file.rate.sample_period;
            d["time_constant"] = s.file.rate.time_constant;
            d["initial"] = s.file.rate.initial_rate;
            return std::move(d);
          },
          "The rate estimate {source, sample_period, time_constant, initial} of a rate law, or None.")
      .def_prop_ro(
          "singularity_free",
          [](const Model& s) {
            nb::dict d;
            d["c"] = s.file.c;
            d["zero_tolerance"] = s.file.zero_tolerance;
            d["loop_bottom"] = s.file.loop.bottom;
            d["loop_top"] = std::isnan(s.file.loop.top) ? nb::none() : nb::cast(s.file.loop.top);
            return d;
          },
          "The singularity-free options {c, zero_tolerance, loop_bottom, loop_top (None: the default)}.")
      .def("__repr__", [](const Model& s) {
        return "pihyst.Model(" + (s.file.name.empty() ? std::string() : "'" + s.file.name + "', ") +
               std::to_string(s.file.play_weights.size()) + " plays, " + std::to_string(s.file.dz_weights.size()) +
               " dead zones, input [" + pihyst::text::number_text(s.file.input_min) + ", " +
               pihyst::text::number_text(s.file.input_max) + "] V" + (s.file.rate_dependent() ? ", rate law)" : ")");
      });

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
      .def_rw("creep_hold_settle", &pihyst::identify_tool::IdentifySettings::creep_hold_settle);
  m.def("_identify", &identify, "records"_a, "sources"_a, "settings"_a, "progress"_a = nb::none(),
        "Fit (internal; use pihyst.identify): records as (t or None, x, z) tuples of float64 arrays. Returns\n"
        "(Model, report dict with `pihyst identify`'s keys). The GIL is released during the fit.");

  // the simulated plant
  nb::class_<pihyst::runtime::SimPlantConfig>(m, "_PlantConfig", "The simulated plant's configuration (internal).")
      .def(nb::init<>())
      .def_static("defaults", &pihyst::runtime::SimPlantConfig::defaults)
      .def_rw("seed", &pihyst::runtime::SimPlantConfig::seed)
      .def_rw("play_thresholds", &pihyst::runtime::SimPlantConfig::play_thresholds)
      .def_rw("weight_alpha", &pihyst::runtime::SimPlantConfig::weight_alpha)
      .def_rw("weight_beta", &pihyst::runtime::SimPlantConfig::weight_beta)
      .def_rw("dz_thresholds", &pihyst::runtime::SimPlantConfig::dz_thresholds)
      .def_rw("dz_weights", &pihyst::runtime::SimPlantConfig::dz_weights)
      .def_rw("velocity_filter_s", &pihyst::runtime::SimPlantConfig::velocity_filter_s)
      .def_rw("dynamics", &pihyst::runtime::SimPlantConfig::dynamics)
      .def_rw("natural_frequency_hz", &pihyst::runtime::SimPlantConfig::natural_frequency_hz)
      .def_rw("damping_ratio", &pihyst::runtime::SimPlantConfig::damping_ratio)
      .def_rw("sensor_resolution_um", &pihyst::runtime::SimPlantConfig::sensor_resolution_um)
      .def_rw("sensor_noise_um", &pihyst::runtime::SimPlantConfig::sensor_noise_um)
      .def("apply_model", [](pihyst::runtime::SimPlantConfig& c, const Model& m) { pihyst::runtime::apply_model(c, m.file, "model"); },
           "model"_a, "The plant becomes the model (runtime/plant_from_model.hpp).")
      .def_rw("dac_bits", &pihyst::runtime::SimPlantConfig::dac_bits)
      .def_rw("dac_min_v", &pihyst::runtime::SimPlantConfig::dac_min_v)
      .def_rw("dac_max_v", &pihyst::runtime::SimPlantConfig::dac_max_v)
      .def_rw("amplifier_gain", &pihyst::runtime::SimPlantConfig::amplifier_gain)
      .def_rw("amplifier_min_v", &pihyst::runtime::SimPlantConfig::amplifier_min_v)
      .def_rw("amplifier_max_v", &pihyst::runtime::SimPlantConfig::amplifier_max_v)
      .def_rw("sensor_delay_samples", &pihyst::runtime::SimPlantConfig::sensor_delay_samples)
      .def_rw("sensor_offset_um", &pihyst::runtime::SimPlantConfig::sensor_offset_um)
      .def_rw("adc_bits", &pihyst::runtime::SimPlantConfig::adc_bits)
      .def_rw("sensor_min_um", &pihyst::runtime::SimPlantConfig::sensor_min_um)
      .def_rw("sensor_max_um", &pihyst::runtime::SimPlantConfig::sensor_max_um)
      // [backend.sim.creep] (math.md §8.6), flat: the nested struct is a member by value
      .def_prop_rw(
          "creep_enabled", [](const pihyst::runtime::SimPlantConfig& c) { return c.creep.enabled; },
          [](pihyst::runtime::SimPlantConfig& c, bool v) { c.creep.enabled = v; })
      .def_prop_rw(
          "creep_percent_per_decade", [](const pihyst::runtime::SimPlantConfig& c) { return c.creep.percent_per_decade; },
          [](pihyst::runtime::SimPlantConfig& c, double v) { c.creep.percent_per_decade = v; })
      .def_prop_rw(
          "creep_min_time_s", [](const pihyst::runtime::SimPlantConfig& c) { return c.creep.min_time_s; },
          [](pihyst::runtime::SimPlantConfig& c, double v) { c.creep.min_time_s = v; })
      .def_prop_rw(
          "creep_max_time_s", [](const pihyst::runtime::SimPlantConfig& c) { return c.creep.max_time_s; },
          [](pihyst::runtime::SimPlantConfig& c, double v) { c.creep.max_time_s = v; })
      .def_prop_rw(
          "creep_per_decade", [](const pihyst::runtime::SimPlantConfig& c) { return c.creep.per_decade; },
          [](pihyst::runtime::SimPlantConfig& c, int v) { c.creep.per_decade = v; });
  nb::class_<Plant>(m, "_Plant", "The simulated plant (internal; use pihyst.sim.Plant).")
      .def(nb::init<pihyst::runtime::SimPlantConfig, double>(), "config"_a, "rate_hz"_a)
      .def("reset", &Plant::reset, "Back to time 0, the virgin state and the seed's noise.")
      .def("run", &Plant::run, "x"_a,
           nb::sig("def run(self, x: numpy.typing.NDArray[numpy.float64]) -> tuple[numpy.typing.NDArray[numpy.float64], "
                   "numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]"), "Drive x (V); returns (z_measured, z_true, x_applied).")
      .def("track", &Plant::track, "z_desired"_a, "compensator"_a,
           nb::sig("def track(self, z_desired: numpy.typing.NDArray[numpy.float64], compensator: Compensator) -> "
                   "tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64], "
                   "numpy.typing.NDArray[numpy.float64]]"),
           "Feed-forward: returns (x, z_measured, z_true).")
      .def_prop_ro("period", &Plant::period, "The sample period (s).")
      .def_prop_ro("samples", &Plant::samples, "Samples run since the last reset.")
      .def_prop_ro("sensor_range", [](const Plant& p) { return std::make_tuple(p.config().sensor_min_um, p.config().sensor_max_um); },
                   "The A/D range (sensor_min_um, sensor_max_um), in um.")
      .def_prop_ro("saturated_readings", &Plant::saturated_readings,
                   "Readings at an end of the A/D range since the last reset.")
      .def("cumulative_weights_at", &Plant::cumulative_weights_at, "v"_a, "S_k of the plant at input velocity v (V/s).");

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
