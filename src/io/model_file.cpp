#include "pihyst/io/model_file.hpp"

#include <cmath>
#include <cstdio>
#include <initializer_list>
#include <sstream>
#include <utility>
#include <type_traits>

#include <toml++/toml.h>

#include "pihyst/text/error_text.hpp"
#include "pihyst/text/echo_text.hpp"
#include "pihyst/io/input_file.hpp"
#include "pihyst/text/number_text.hpp"
#include "pihyst/io/toml_text.hpp"

namespace pihyst::io {
namespace {

using toml_text::refuse_unknown_keys;
using toml_text::type_name;
using toml_text::where;
// The model file's numbers are all in arrays: a lone one is "a single number".
constexpr const char* kLoneNumber = "a single number";

// A core validation error of the model, with its field, index and value kept apart.
[[noreturn]] void refuse(const std::string& source, const Error& e) {
  throw InputError(source + ": " + text::to_string(e), e.field, e.index, e.value);
}

// The value as the file spells it, for messages.
std::string show(const toml::node& n) { return toml_text::show(n, "[...]", "{...}"); }

double number(const toml::node& n, const std::string& source, const std::string& field) {
  if (auto v = n.value_exact<double>()) return *v;
  if (auto i = n.value_exact<int64_t>()) return static_cast<double>(*i);
  throw InputError(where(source, n) + ": " + field + " = " + show(n) + ": expected a number, got " + type_name(n, kLoneNumber), field);
}

const toml::table& section(const toml::table& root, const std::string& source, const char* name, bool required,
                           const toml::table& empty) {
  const toml::node* n = root.get(name);
  if (!n) {
    if (required) throw InputError(source + ": missing section [" + name + "]");
    return empty;
  }
  if (!n->is_table()) throw InputError(where(source, *n) + ": " + name + ": expected a table [" + name + "]");
  return *n->as_table();
}

std::vector<double> number_array(const toml::table& t, const std::string& source, const std::string& sec,
                                 const char* key, bool required) {
  const std::string field = sec + "." + key;
  const toml::node* n = t.get(key);
  if (!n) {
    if (required) throw InputError(source + ": missing " + field + " (an array of numbers in [" + sec + "])");
    return {};
  }
  const toml::array* a = n->as_array();
  if (!a)
    throw InputError(where(source, *n) + ": " + field + " = " + show(*n) + ": expected an array of numbers, got " +
                     type_name(*n, kLoneNumber));
  std::vector<double> out;
  for (std::size_t i = 0; i < a->size(); ++i) out.push_back(number((*a)[i], source, field + "[" + std::to_string(i) + "]"));
  return out;
}

bool optional_number(const toml::table& t, const std::string& source, const std::string& sec, const char* key,
                     double& out) {
  const toml::node* n = t.get(key);
  if (!n) return false;
  out = number(*n, source, sec + "." + key);
  return true;
}

std::string optional_string(const toml::table& t, const std::string& source, const char* key) {
  const toml::node* n = t.get(key);
  if (!n) return {};
  if (auto s = n->value_exact<std::string>()) return *s;
  throw InputError(where(source, *n) + ": " + key + " = " + show(*n) + ": expected a string, got " + type_name(*n, kLoneNumber));
}

// [rate]: source, sample_period (required), time_constant, initial, max_rate (the law's
// range, math.md §5.7; absent: unbounded). Only with
// play.rate_slopes, which must match play.weights.
void parse_rate_section(const toml::table& root, const std::string& source, ModelFile& m) {
  const toml::node* n = root.get("rate");
  if (!m.rate_dependent()) {
    if (n) throw InputError(where(source, *n) + ": [rate] needs play.rate_slopes (the weights' slopes in the rate)");
    return;
  }
  if (m.rate_slopes.size() != m.play_weights.size())
    refuse(source, make_error(Errc::size_mismatch, "play.rate_slopes", m.play_weights.size(),
                              static_cast<double>(m.rate_slopes.size())));
  for (std::size_t k = 0; k < m.rate_slopes.size(); ++k)
    if (!std::isfinite(m.rate_slopes[k]))
      refuse(source, make_error(Errc::not_finite, "play.rate_slopes", k, m.rate_slopes[k]));
  if (!n) throw InputError(source + ": missing section [rate] (play.rate_slopes needs rate.sample_period)");
  if (!n->is_table()) throw InputError(where(source, *n) + ": rate: expected a table [rate]");
  const toml::table& t = *n->as_table();
  refuse_unknown_keys(t, source, "rate.", {"source", "sample_period", "time_constant", "initial", "max_rate"});
  const std::string src = optional_string(t, source, "source");
  if (src.empty() || src == "desired_output") {
    m.rate.source = RateSource::desired_output;
  } else if (src == "input") {
    m.rate.source = RateSource::input;
  } else if (src == "external") {
    m.rate.source = RateSource::external;
  } else {
    throw InputError(where(source, *t.get("source")) + ": rate.source: '" + text::echo_text(src) +
                     "' is not one of desired_output, input, external");
  }
  if (!optional_number(t, source, "rate", "sample_period", m.rate.sample_period))
    throw InputError(source + ": missing rate.sample_period (s, the finite-difference step of the rate estimate)");
  optional_number(t, source, "rate", "time_constant", m.rate.time_constant);
  optional_number(t, source, "rate", "initial", m.rate.initial_rate);
  optional_number(t, source, "rate", "max_rate", m.rate.max_rate);
  // (validate_rate_options says "bad_constant" for all three; name what each must be)
  if (Error e = validate_rate_options(m.rate)) {
    const std::string f = e.field;
    const char* why = f == "rate.sample_period"
                          ? "must be a finite number > 0 (s, the finite-difference step of the rate estimate)"
                      : f == "rate.time_constant" ? "must be a finite number >= 0 (s, the rate filter's time constant; 0: none)"
                      : f == "rate.max_rate"
                          ? "must be a number > 0 (the rate law's range, in the rate's units: beyond it the weights are those at max_rate)"
                          : "must be a finite number >= 0 (um/s, the rate before the first sample)";
    throw InputError(source + ": " + (f == "rate.initial_rate" ? std::string("rate.initial") : f) + " = " +
                     text::number_text(e.value) + ": " + why);
  }
}

// [creep]: thresholds, time_constants, weights (math.md §8); all three required.
void parse_creep_section(const toml::table& root, const std::string& source, ModelFile& m) {
  const toml::node* n = root.get("creep");
  if (!n) return;
  if (!n->is_table()) throw InputError(where(source, *n) + ": creep: expected a table [creep]");
  const toml::table& t = *n->as_table();
  refuse_unknown_keys(t, source, "creep.", {"thresholds", "time_constants", "weights"});
  m.creep_thresholds = number_array(t, source, "creep", "thresholds", true);
  m.creep_time_constants = number_array(t, source, "creep", "time_constants", true);
  m.creep_weights = number_array(t, source, "creep", "weights", true);
  if (m.creep_thresholds.empty())
    throw InputError(source + ": " + text::to_string(make_error(Errc::empty, "creep.thresholds")));
  // everything but the sample period, which is the run's
  if (Error e = validate_creep(m.creep_params(1.0))) {
    std::string text = text::to_string(e);
    if (e.code == Errc::size_mismatch)
      text = std::string("creep.weights has ") + std::to_string(m.creep_weights.size()) + " elements, expected " +
             std::to_string(m.creep_thresholds.size()) + " (one per threshold, tau averaged) or " +
             std::to_string(m.creep_thresholds.size() * m.creep_time_constants.size()) +
             " (per threshold and time constant, thresholds-major)";
    throw InputError(source + ": " + text);
  }
}

}  // namespace

RateModelParams<double> ModelFile::rate_params(double creep_sample_period) const {
  RateModelParams<double> p;
  p.model = params();
  p.rate_slopes = rate_slopes;
  p.rate = rate;
  p.creep = creep_params(creep_sample_period);
  return p;
}

CompensatorOptions<double> ModelFile::compensator_options(Method method) const {
  CompensatorOptions<double> o;
  o.method = method;
  o.c = c;
  o.zero_tolerance = zero_tolerance;
  o.loop = loop;
  return o;
}

ModelFile parse_model(std::string_view text, const std::string& source) {
  toml::table root;
  try {
    root = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    throw InputError(source + ":" + std::to_string(e.source().begin.line) + ": TOML syntax error: " +
                     std::string(e.description()));
  }
  refuse_unknown_keys(root, source, "",
                     {"name", "description", "play", "dead_zone", "input", "output", "singularity_free", "rate", "creep"});
  const toml::table empty;
  ModelFile m;
  m.source = source;
  m.name = optional_string(root, source, "name");
  m.description = optional_string(root, source, "description");

  const toml::table& play = section(root, source, "play", true, empty);
  refuse_unknown_keys(play, source, "play.", {"thresholds", "weights", "initial", "rate_slopes"});
  m.play_thresholds = number_array(play, source, "play", "thresholds", true);
  m.play_weights = number_array(play, source, "play", "weights", true);
  m.play_initial = number_array(play, source, "play", "initial", false);
  m.rate_slopes = number_array(play, source, "play", "rate_slopes", false);

  const toml::table& dz = section(root, source, "dead_zone", true, empty);
  refuse_unknown_keys(dz, source, "dead_zone.", {"thresholds", "weights"});
  m.dz_thresholds = number_array(dz, source, "dead_zone", "thresholds", true);
  m.dz_weights = number_array(dz, source, "dead_zone", "weights", true);

  const toml::table& input = section(root, source, "input", true, empty);
  refuse_unknown_keys(input, source, "input.", {"min", "max"});
  if (!optional_number(input, source, "input", "min", m.input_min))
    throw InputError(source + ": missing input.min (volts, lowest input the actuator may receive)");
  if (!optional_number(input, source, "input", "max", m.input_max))
    throw InputError(source + ": missing input.max (volts, highest input the actuator may receive)");

  // [output] offset: what the sensor reads where the model's output is 0 (model-file.md)
  const toml::table& output = section(root, source, "output", false, empty);
  refuse_unknown_keys(output, source, "output.", {"offset"});
  if (optional_number(output, source, "output", "offset", m.output_offset) &&
      !(std::isfinite(m.output_offset) && std::fabs(m.output_offset) <= max_output_offset))
    throw InputError(where(source, *output.get("offset")) + ": output.offset = " + text::number_text(m.output_offset) +
                         ": must be a finite number within +-" + text::number_text(max_output_offset) +
                         " (the sensor's reading where the model's output is 0)",
                     "output.offset", no_index, m.output_offset);

  const toml::table& sf = section(root, source, "singularity_free", false, empty);
  refuse_unknown_keys(sf, source, "singularity_free.", {"c", "zero_tolerance", "loop_bottom", "loop_top"});
  optional_number(sf, source, "singularity_free", "c", m.c);
  optional_number(sf, source, "singularity_free", "zero_tolerance", m.zero_tolerance);
  // given, they must be numbers: nan is not "the default" (omit the key for that)
  for (auto [key, dest] : {std::pair<const char*, double*>{"loop_bottom", &m.loop.bottom}, {"loop_top", &m.loop.top}}) {
    if (optional_number(sf, source, "singularity_free", key, *dest) && !std::isfinite(*dest))
      throw InputError(where(source, *sf.get(key)) + ": singularity_free." + key + " = " + text::number_text(*dest) +
                       ": must be a finite number (V; leave the key out for the default)");
  }

  parse_rate_section(root, source, m);
  parse_creep_section(root, source, m);

  if (Error e = validate_model(m.params())) refuse(source, e);
  // the bounds of every other term of the sums (rate law, creep; the creep's sample period
  // is the run's, 1 s stands for it here). A stable rate feedback through the model's own
  // output (math.md §5.5) is the forward run's check (tools/simulate.cpp): a compensator
  // takes the rate of the desired output, which nothing feeds back into.
  if (Error e = validate_rate_model(m.rate_params(1.0))) refuse(source, e);
  if (Error e = check_reachable_initial(m.params())) refuse(source, e);
  if (!(std::isfinite(m.c) && m.c > 0)) refuse(source, make_error(Errc::bad_constant, "singularity_free.c", no_index, m.c));
  if (!(m.zero_tolerance >= 0 && m.zero_tolerance < 1))
    refuse(source, make_error(Errc::bad_tolerance, "singularity_free.zero_tolerance", no_index, m.zero_tolerance));
  return m;
}

ModelFile load_model_file(const std::string& path) {
  return parse_model(read_input_file(path, model_file_kind), path);
}

namespace {
std::string format_number(double v) {
  std::string s = text::exact_number_text(v);
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";  // keep it a TOML float
  return s;
}
std::string format_array(const std::vector<double>& v) {
  std::string s = "[";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + format_number(v[i]);
  return s + "]";
}
std::string quote(const std::string& s) {
  std::string out = "\"";
  static const char hex[] = "0123456789ABCDEF";
  for (char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    if (ch == '"' || ch == '\\') {
      out += '\\';
      out += ch;
    } else if (ch == '\n') {
      out += "\\n";
    } else if (ch == '\t') {
      out += "\\t";
    } else if (c < 0x20 || c == 0x7f) {  // TOML basic strings take no raw control characters
      out += "\\u00";
      out += hex[c >> 4];
      out += hex[c & 15];
    } else {
      out += ch;
    }
  }
  return out + "\"";
}
}  // namespace

std::string to_toml(const ModelFile& m) {
  std::ostringstream o;
  o.imbue(std::locale::classic());
  if (!m.name.empty()) o << "name = " << quote(m.name) << "\n";
  if (!m.description.empty()) o << "description = " << quote(m.description) << "\n";
  o << "\n[play]\nthresholds = " << format_array(m.play_thresholds) << "\nweights = " << format_array(m.play_weights)
    << "\n";
  if (!m.play_initial.empty()) o << "initial = " << format_array(m.play_initial) << "\n";
  if (m.rate_dependent()) o << "rate_slopes = " << format_array(m.rate_slopes) << "\n";
  o << "\n[dead_zone]\nthresholds = " << format_array(m.dz_thresholds)
    << "\nweights = " << format_array(m.dz_weights) << "\n";
  o << "\n[input]\nmin = " << format_number(m.input_min) << "\nmax = " << format_number(m.input_max) << "\n";
  if (m.output_offset != 0.0) o << "\n[output]\noffset = " << format_number(m.output_offset) << "\n";
  o << "\n[singularity_free]\nc = " << format_number(m.c) << "\nzero_tolerance = " << format_number(m.zero_tolerance)
    << "\nloop_bottom = " << format_number(m.loop.bottom) << "\n";
  if (!std::isnan(m.loop.top)) o << "loop_top = " << format_number(m.loop.top) << "\n";
  if (m.rate_dependent())
    o << "\n[rate]\nsource = " << quote(rate_source_name(m.rate.source))
      << "\nsample_period = " << format_number(m.rate.sample_period)
      << "\ntime_constant = " << format_number(m.rate.time_constant)
      << "\ninitial = " << format_number(m.rate.initial_rate) << "\n";
  if (m.rate_dependent() && std::isfinite(m.rate.max_rate)) o << "max_rate = " << format_number(m.rate.max_rate) << "\n";
  if (m.has_creep())
    o << "\n[creep]\nthresholds = " << format_array(m.creep_thresholds)
      << "\ntime_constants = " << format_array(m.creep_time_constants)
      << "\nweights = " << format_array(m.creep_weights) << "\n";
  return o.str();
}

}  // namespace pihyst::io
