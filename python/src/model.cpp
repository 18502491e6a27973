// pihyst.Model: a model from arrays or a model file, its views, simulate and validate.
#include <cmath>
#include <filesystem>

#include <nanobind/stl/filesystem.h>

#include "bindings.hpp"
#include "pihyst/io/atomic_file.hpp"
#include "pihyst/rate_model.hpp"
#include "pihyst/text/error_text.hpp"
#include "pihyst/text/number_text.hpp"
#include "pihyst/text/sample_period.hpp"
#include "pihyst/tools/model_info.hpp"
#include "pihyst/tools/run_period.hpp"
#include "pihyst/tools/simulate.hpp"
#include "pihyst/tools/validate.hpp"

namespace pihyst::python {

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
      throw BindingError("t sample " + std::to_string(u.bad) + ", " + pihyst::text::nonuniform_step_text(u, why), "t", u.bad,
                         u.bad_step);
    t_period = u.period;
  }
  return pihyst::tools::run_sample_period(m, t_period, sample_period, "t");
}

namespace {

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
        throw BindingError("t sample " + std::to_string(i) + ", " + pihyst::text::time_not_after_text(tv(i), tv(i - 1)), "t", i,
                           tv(i));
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
}  // namespace

void bind_model(nb::module_& m) {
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
      .def_static("from_toml", [](const std::filesystem::path& path) { return Model{io::load_model_file(path.string())}; },
                  "path"_a, "Load a model file (TOML, docs/model-file.md); `path` a str or os.PathLike.")
      .def_static("from_toml_text",
                  [](const std::string& text, const std::string& source) { return Model{io::parse_model(text, source)}; },
                  "text"_a, "source"_a = "<string>", "Parse model-file text; `source` names it in messages.")
      .def(
          "to_toml",
          [](const Model& self, std::optional<std::filesystem::path> path) {
            std::string text = io::to_toml(self.file);
            if (path) {
              io::check_output_path(path->string(), "path");
              io::write_file_atomically(path->string(), text, "path");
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
}

}  // namespace pihyst::python
