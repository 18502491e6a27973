// pihyst._pihyst's shared pieces (bindings.hpp): errors, arrays, JSON.
#include <cmath>
#include <cstdlib>

#include "bindings.hpp"
#include "pihyst/driver/config_error.hpp"
#include "pihyst/identify/fit_error.hpp"
#include "pihyst/text/method_text.hpp"

namespace pihyst::python {

// ---- errors -------------------------------------------------------------------------

PyObject* error_type = nullptr;

namespace {

void raise_error(const char* what, const std::string& field, std::size_t index, double value) {
  nb::object err = nb::steal(PyObject_CallFunction(error_type, "s", what));
  if (!err.is_valid()) return;  // the call set its own exception
  nb::object none = nb::none();
  err.attr("field") = field.empty() ? none : nb::cast(field);
  err.attr("index") = index == pihyst::no_index ? none : nb::cast(index);
  err.attr("value") = field.empty() && std::isnan(value) ? none : nb::cast(value);
  PyErr_SetObject(error_type, err.ptr());
}

}  // namespace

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

namespace {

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

}  // namespace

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

pihyst::Method method_of(const std::string& text) {
  if (const auto m = pihyst::text::parse_method(text)) return *m;
  throw BindingError("method: '" + text + "' is not one of " + pihyst::text::method_choices_text(), "method");
}

}  // namespace pihyst::python
