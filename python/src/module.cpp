// pihyst._pihyst: the Python bindings (docs/python.md), one file per concept (bindings.hpp).
// Every computation calls the function the pihyst tool calls (pihyst::tools::plan_trajectory,
// pihyst::tools::simulate_model, pihyst::identify_tool::identify_model,
// pihyst::tools::model_info_json, runtime::run_on_plant, repro::*), so Python and the tool
// agree to the last bit. Batch work releases the GIL; arrays in are float64 (checked, with a
// message that says what was given); arrays out own the C++ result (no copy).
#include "bindings.hpp"

namespace py = pihyst::python;

NB_MODULE(_pihyst, m) {
  m.doc() = "pihyst's C++ core: models, identification, compensators, the simulated plant, feedback and learning, the paper's reproductions";

  py::error_type = PyErr_NewExceptionWithDoc(
      "pihyst.Error",
      "Bad input refused by pihyst (a ValueError). str(e) is the pihyst tool's message; .field names the\n"
      "model-file field or option, .index the element or sample, .value the offending value (None when\n"
      "not known apart).",
      PyExc_ValueError, nullptr);
  for (const char* a : {"field", "index", "value"}) PyObject_SetAttrString(py::error_type, a, Py_None);
  m.attr("Error") = nanobind::handle(py::error_type);
  nanobind::register_exception_translator(py::translate);

  py::bind_model(m);
  py::bind_compensator(m);
  py::bind_bank(m);
  py::bind_identify(m);
  py::bind_plant(m);
  py::bind_control(m);
  py::bind_repro(m);
}
