#pragma once
// What the binding files share (python/src/*.cpp, one per concept; module.cpp calls each
// bind_* function): pihyst.Error and the translation of the library's errors, float64
// arrays in and out, JSON to Python objects, and the Model holder.
#include <cstddef>
#include <cstdint>
#include <limits>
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

#include "pihyst/error.hpp"
#include "pihyst/method.hpp"
#include "pihyst/io/model_file.hpp"

namespace pihyst::python {

namespace nb = nanobind;
namespace io = pihyst::io;
using nlohmann::json;
using namespace nb::literals;

// ---- errors -------------------------------------------------------------------------

extern PyObject* error_type;  // pihyst.Error (a ValueError)

// A refusal raised from the bindings themselves, with the shape of the library's errors.
struct BindingError : std::runtime_error {
  BindingError(const std::string& what, std::string f, std::size_t i = pihyst::no_index,
               double v = std::numeric_limits<double>::quiet_NaN())
      : std::runtime_error(what), field(std::move(f)), index(i), value(v) {}
  std::string field;
  std::size_t index;
  double value;
};

// The library's errors as pihyst.Error (field, index, value), a failed fit as RuntimeError.
void translate(const std::exception_ptr& p, void*);

// ---- arrays -------------------------------------------------------------------------

using InArray = nb::ndarray<const double, nb::ndim<1>, nb::device::cpu>;

// A 1-D float64 array (any stride), or a TypeError/ValueError that says what was given.
InArray as_array(nb::handle h, const char* name);
std::vector<double> to_vector(const InArray& a);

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
nb::object view_of(const std::vector<double>& v, nb::handle owner);

nb::object to_python(const json& j);

// ---- the model ------------------------------------------------------------------------

struct Model {
  io::ModelFile file;
};

pihyst::Method method_of(const std::string& text);

// The sample period of a run (NaN where the model needs none): the explicit
// `sample_period`, t's uniform step and the rate law's rate.sample_period reconciled by
// pihyst::tools::run_sample_period (every contradiction refused, naming both values), as
// the tool does for its time column.
double run_period(const io::ModelFile& m, nb::handle t_obj, std::optional<double> sample_period);

// ---- one function per concept, called by NB_MODULE ------------------------------------

void bind_model(nb::module_& m);
void bind_compensator(nb::module_& m);
void bind_bank(nb::module_& m);
void bind_identify(nb::module_& m);
void bind_plant(nb::module_& m);
void bind_control(nb::module_& m);
void bind_repro(nb::module_& m);

}  // namespace pihyst::python
