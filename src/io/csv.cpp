#include "pihyst/io/csv.hpp"

#include "pihyst/text/sample_period.hpp"

#include "pihyst/io/atomic_file.hpp"

#include <cmath>
#include <unordered_set>

#include "pihyst/text/echo_text.hpp"
#include "pihyst/io/input_file.hpp"
#include "pihyst/text/number_parse.hpp"
#include "pihyst/text/number_text.hpp"

namespace pihyst::io {
namespace {

std::string trim(std::string_view s) {
  std::size_t b = 0, e = s.size();
  while (b < e && (s[b] == ' ' || s[b] == '\t' || s[b] == '\r')) ++b;
  while (e > b && (s[e - 1] == ' ' || s[e - 1] == '\t' || s[e - 1] == '\r')) --e;
  return std::string(s.substr(b, e - b));
}

void split(std::string_view line, std::vector<std::string>& out) {
  out.clear();
  std::size_t start = 0;
  for (std::size_t i = 0; i <= line.size(); ++i) {
    if (i == line.size() || line[i] == ',') {
      out.push_back(trim(line.substr(start, i - start)));
      start = i + 1;
    }
  }
}

// A headerless row: fields separated by a comma or by runs of tabs and spaces.
void split_any(std::string_view line, std::vector<std::string>& out) {
  if (line.find(',') != std::string_view::npos) return split(line, out);
  out.clear();
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
    const std::size_t b = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t' && line[i] != '\r') ++i;
    if (i > b) out.emplace_back(line.substr(b, i - b));
  }
}

std::string line_ref(const std::string& source, std::size_t line) { return source + " line " + std::to_string(line); }

CsvTable parse_table(std::string_view text, const std::string& source, const std::vector<std::string>& required,
                     bool headerless);

}  // namespace

CsvTable parse_csv(std::string_view text, const std::string& source, const std::vector<std::string>& required) {
  return parse_table(text, source, required, false);
}

CsvTable parse_columns(std::string_view text, const std::string& source, const std::vector<std::string>& names) {
  return parse_table(text, source, names, true);
}

CsvTable read_columns(const std::string& path, const std::vector<std::string>& names) {
  return parse_columns(read_input_file(path, csv_file_kind), path, names);
}

const std::vector<double>& CsvTable::column(const std::string& name) const {
  for (std::size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return columns[i];
  throw InputError("no column '" + text::echo_text(name) + "'");
}

namespace {

CsvTable parse_table(std::string_view text, const std::string& source, const std::vector<std::string>& required,
                     bool headerless) {
  CsvTable t;
  const std::string src = path_text(source);
  // A UTF-8 byte-order mark (spreadsheet exports) is not part of the first column's name.
  if (text.size() >= 3 && text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
  std::size_t line_no = 0, pos = 0;
  bool have_header = false;
  std::vector<std::size_t> take;  // header index of each required column
  std::vector<std::string> fields;
  while (pos < text.size()) {
    std::size_t nl = text.find('\n', pos);
    if (nl == std::string_view::npos) nl = text.size();
    const std::string_view line = text.substr(pos, nl - pos);
    pos = nl + 1;
    ++line_no;
    if (trim(line).empty()) continue;
    if (headerless) {
      split_any(line, fields);
      if (!have_header) {
        t.header = t.names = required;
        for (std::size_t c = 0; c < required.size(); ++c) take.push_back(c);
        t.columns.assign(take.size(), {});
        have_header = true;
      }
    } else {
      split(line, fields);
    }
    if (!have_header) {
      t.header = fields;
      // linear in the number of columns (a hash set, not a pairwise comparison)
      std::unordered_set<std::string_view> seen;
      seen.reserve(fields.size());
      for (std::size_t i = 0; i < fields.size(); ++i) {
        if (fields[i].empty()) throw InputError(line_ref(src, line_no) + ": header field " + std::to_string(i + 1) + " is empty");
        if (!seen.insert(t.header[i]).second)
          throw InputError(line_ref(src, line_no) + ": header repeats column '" + text::echo_text(fields[i]) + "'");
      }
      for (const auto& r : required) {
        std::size_t at = fields.size();
        for (std::size_t i = 0; i < fields.size() && at == fields.size(); ++i)
          if (fields[i] == r) at = i;
        if (at == fields.size()) {
          std::string want, got;
          for (const auto& x : required) want += (want.empty() ? "" : ",") + x;
          for (std::size_t i = 0; i < fields.size() && got.size() <= text::echo_max_bytes; ++i) got += (i ? "," : "") + fields[i];
          throw InputError(line_ref(src, line_no) + ": header must have the columns " + want + " (found: " +
                           text::echo_text(got) + (got.size() > text::echo_max_bytes ? ", " + std::to_string(fields.size()) + " columns" : "") +
                           ")");
        }
        take.push_back(at);
        t.names.push_back(r);
      }
      t.columns.assign(take.size(), {});
      have_header = true;
      continue;
    }
    if (fields.size() != t.header.size())
      throw InputError(line_ref(src, line_no) + ": " + std::to_string(fields.size()) + " fields, expected " +
                       std::to_string(t.header.size()) + (headerless ? " (a record without a header: x,z)" : " (as in the header)"));
    for (std::size_t c = 0; c < take.size(); ++c) {
      const std::string& f = fields[take[c]];
      const std::string where = line_ref(src, line_no) + ", column " + t.names[c] + ": ";
      double v = 0.0;
      switch (text::parse_number(f, v)) {
        case text::NumberParse::ok: break;
        case text::NumberParse::not_a_number: throw InputError(where + "'" + text::echo_text(f) + "' is not a number");
        case text::NumberParse::out_of_range:
          throw InputError(where + text::echo_text(f) + " is not a finite number (beyond the range of a double)");
      }
      if (!std::isfinite(v)) throw InputError(where + text::echo_text(f) + " is not a finite number");
      t.columns[c].push_back(v);
    }
    t.lines.push_back(line_no);
  }
  if (!have_header) throw InputError(src + (headerless ? ": empty file (expected data rows)" : ": empty file (expected a header line and data rows)"));
  if (t.rows() == 0) throw InputError(src + ": empty: no data rows after the header");
  return t;
}

}  // namespace

CsvTable read_csv(const std::string& path, const std::vector<std::string>& required) {
  return parse_csv(read_input_file(path, csv_file_kind), path, required);
}

void require_increasing_time(const CsvTable& t, const std::string& source, const std::string& name) {
  const auto& c = t.column(name);
  for (std::size_t i = 1; i < c.size(); ++i)
    if (!(c[i] > c[i - 1])) {
      throw InputError(line_ref(path_text(source), t.lines[i]) + ", " + text::time_not_after_text(c[i], c[i - 1], name));
    }
}

double require_uniform_period(const CsvTable& t, const std::string& source, const std::string& why,
                              const std::string& name) {
  const auto& c = t.column(name);
  const text::UniformPeriod u = text::uniform_period(c);
  if (!std::isfinite(u.period))
    throw InputError(path_text(source) + ": column " + name + ": " + why + " needs at least two samples");
  if (!u.uniform())
    throw InputError(line_ref(path_text(source), t.lines[u.bad]) + ", " + text::nonuniform_step_text(u, why, name));
  return u.period;
}

void write_csv(const std::string& path, const std::vector<std::string>& header,
               const std::vector<const std::vector<double>*>& columns, const std::string& option) {
  std::string text;
  for (std::size_t i = 0; i < header.size(); ++i) text += (i ? "," : "") + header[i];
  text += '\n';
  const std::size_t rows = columns.empty() ? 0 : columns[0]->size();
  for (std::size_t r = 0; r < rows; ++r) {
    for (std::size_t c = 0; c < columns.size(); ++c) {
      if (c) text += ',';
      text += text::exact_number_text((*columns[c])[r]);
    }
    text += '\n';
  }
  write_file_atomically(path, text, option);
}

}  // namespace pihyst::io
