#include "pihyst/io/coupled_model_file.hpp"

#include <algorithm>
#include <locale>
#include <sstream>

#include <toml++/toml.h>

#include "pihyst/coupling_matrix.hpp"
#include "pihyst/io/input_file.hpp"
#include "pihyst/io/toml_text.hpp"
#include "pihyst/text/echo_text.hpp"
#include "pihyst/text/error_text.hpp"
#include "pihyst/text/number_text.hpp"

namespace pihyst::io {
namespace {

using toml_text::refuse_unknown_keys;
using toml_text::where;

constexpr std::size_t max_axes = 4;  // as ffctl's [[axis]] tables

std::string quote(const std::string& s) {
  std::string out = "\"";
  for (char ch : s) {
    if (ch == '"' || ch == '\\') out += '\\';
    out += ch;
  }
  return out + "\"";
}

std::string format_number(double v) {
  std::string s = text::exact_number_text(v);
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

std::string string_key(const toml::table& t, const std::string& source, const char* key, const std::string& field,
                       bool required) {
  const toml::node* n = t.get(key);
  if (!n) {
    if (required) throw InputError(source + ": missing " + field + " (a string)", field);
    return {};
  }
  if (auto v = n->value_exact<std::string>()) return *v;
  throw InputError(where(source, *n) + ": " + field + ": expected a string, got " + toml_text::type_name(*n), field);
}

}  // namespace

CoupledModelFile parse_coupled_model(std::string_view text, const std::string& source, const std::string& directory) {
  toml::table root;
  try {
    root = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    throw InputError(source + ":" + std::to_string(e.source().begin.line) + ": TOML syntax error: " +
                     std::string(e.description()));
  }
  refuse_unknown_keys(root, source, "", {"description", "axis", "coupling"});
  CoupledModelFile m;
  m.description = string_key(root, source, "description", "description", false);
  const toml::node* axes = root.get("axis");
  const toml::array* arr = axes ? axes->as_array() : nullptr;
  if (!arr || !arr->is_array_of_tables())
    throw InputError(source + ": missing [[axis]] tables (one per axis, each with name and [axis.model] file)", "axis");
  if (arr->size() < 1 || arr->size() > max_axes)
    throw InputError(source + ": " + std::to_string(arr->size()) + " [[axis]] tables: a coupled model has 1 to " +
                         std::to_string(max_axes),
                     "axes", no_index, static_cast<double>(arr->size()));
  for (std::size_t i = 0; i < arr->size(); ++i) {
    const toml::table& t = *(*arr)[i].as_table();
    const std::string p = "axis[" + std::to_string(i) + "].";
    refuse_unknown_keys(t, source, "axis.", {"name", "model"});  // (where() gives the line)
    const std::string name = string_key(t, source, "name", p + "name", true);
    if (std::find(m.names.begin(), m.names.end(), name) != m.names.end())
      throw InputError(where(source, *t.get("name")) + ": " + p + "name = \"" + text::echo_text(name) +
                           "\": another axis has that name (each axis's name is unique)",
                       p + "name");
    const toml::node* model = t.get("model");
    if (!model || !model->is_table()) throw InputError(source + ": missing [axis.model] of " + p + "name = \"" + name + "\"", p + "model");
    const toml::table& model_table = *model->as_table();
    refuse_unknown_keys(model_table, source, "axis.model.", {"file"});
    const std::string file = string_key(model_table, source, "file", p + "model.file", true);
    const std::string path = file.empty() || file[0] == '/' || directory.empty() ? file : directory + "/" + file;
    m.names.push_back(name);
    m.model_files.push_back(file);
    m.models.push_back(load_model_file(path));
  }
  const std::size_t a = m.names.size();
  const toml::node* c = root.get("coupling");
  if (c) {
    if (!c->is_table()) throw InputError(where(source, *c) + ": coupling: expected a table [coupling]", "coupling");
    const toml::table& coupling = *c->as_table();
    refuse_unknown_keys(coupling, source, "coupling.", {"matrix"});
    const toml::node* mat = coupling.get("matrix");
    const toml::array* rows = mat ? mat->as_array() : nullptr;
    if (!rows || rows->size() != a)
      throw InputError(source + ": coupling.matrix: expected " + std::to_string(a) + " rows of " + std::to_string(a) + " numbers",
                       "coupling.matrix");
    for (std::size_t i = 0; i < a; ++i) {
      const toml::array* row = (*rows)[i].as_array();
      if (!row || row->size() != a)
        throw InputError(where(source, (*rows)[i]) + ": coupling.matrix[" + std::to_string(i) + "]: expected a row of " +
                             std::to_string(a) + " numbers",
                         "coupling.matrix", i);
      for (std::size_t j = 0; j < a; ++j) {
        const toml::node& v = (*row)[j];
        double x = 0;
        if (auto d = v.value_exact<double>()) x = *d;
        else if (auto n = v.value_exact<int64_t>()) x = static_cast<double>(*n);
        else
          throw InputError(where(source, v) + ": coupling.matrix[" + std::to_string(i) + "][" + std::to_string(j) +
                               "]: expected a number, got " + toml_text::type_name(v),
                           "coupling.matrix", i * a + j);
        m.coupling.push_back(x);
      }
    }
    CouplingMatrix<double> k;
    if (Error e = k.configure(Span<const double>(m.coupling.data(), m.coupling.size()), a))
      throw InputError(source + ": " + text::to_string(e), e.field, e.index, e.value);
  }
  return m;
}

CoupledModelFile load_coupled_model_file(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  return parse_coupled_model(read_input_file(path, model_file_kind), path,
                             slash == std::string::npos ? "" : path.substr(0, slash));
}

std::string to_toml(const CoupledModelFile& m) {
  std::ostringstream o;
  o.imbue(std::locale::classic());
  o << "# A coupled stage, z = K Gamma(x) (docs/model-file.md \"Many axes\", math.md §9)\n";
  if (!m.description.empty()) o << "description = " << quote(m.description) << "\n";
  const std::size_t a = m.names.size();
  if (!m.coupling.empty()) {
    o << "\n[coupling]\nmatrix = [";
    for (std::size_t i = 0; i < a; ++i) {
      o << (i ? ",\n          [" : "[");
      for (std::size_t j = 0; j < a; ++j) o << (j ? ", " : "") << format_number(m.coupling[i * a + j]);
      o << "]";
    }
    o << "]\n";
  }
  for (std::size_t i = 0; i < a; ++i)
    o << "\n[[axis]]\nname = " << quote(m.names[i]) << "\n\n[axis.model]\nfile = " << quote(m.model_files[i]) << "\n";
  return o.str();
}

}  // namespace pihyst::io
