#include "pihyst/io/csv.hpp"

#include "pihyst/io/atomic_file.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

namespace pihyst::io {
namespace {

std::string trim(std::string_view s) {
  std::size_t b = 0, e = s.size();
  while (b < e && (s[b] == ' ' || s[b] == '\t' || s[b] == '\r')) ++b;
  while (e > b && (s[e - 1] == ' ' || s[e - 1] == '\t' || s[e - 1] == '\r')) --e;
  return std::string(s.substr(b, e - b));
}

std::vector<std::string> split(std::string_view line) {
  std::vector<std::string> out;
  std::size_t start = 0;
  for (std::size_t i = 0; i <= line.size(); ++i) {
    if (i == line.size() || line[i] == ',') {
      out.push_back(trim(line.substr(start, i - start)));
      start = i + 1;
    }
  }
  return out;
}

std::string line_ref(const std::string& source, std::size_t line) { return source + " line " + std::to_string(line); }

}  // namespace

const std::vector<double>& CsvTable::column(const std::string& name) const {
  for (std::size_t i = 0; i < header.size(); ++i)
    if (header[i] == name) return columns[i];
  throw InputError("no column '" + name + "'");
}

CsvTable parse_csv(std::string_view text, const std::string& source, const std::vector<std::string>& required) {
  CsvTable t;
  std::size_t line_no = 0, pos = 0;
  bool have_header = false;
  while (pos < text.size()) {
    std::size_t nl = text.find('\n', pos);
    if (nl == std::string_view::npos) nl = text.size();
    const std::string_view line = text.substr(pos, nl - pos);
    pos = nl + 1;
    ++line_no;
    if (trim(line).empty()) continue;
    auto fields = split(line);
    if (!have_header) {
      t.header = fields;
      for (std::size_t i = 0; i < fields.size(); ++i) {
        if (fields[i].empty()) throw InputError(line_ref(source, line_no) + ": header field " + std::to_string(i + 1) + " is empty");
        for (std::size_t j = 0; j < i; ++j)
          if (fields[j] == fields[i]) throw InputError(line_ref(source, line_no) + ": header repeats column '" + fields[i] + "'");
      }
      for (const auto& r : required) {
        bool found = false;
        for (const auto& h : fields) found = found || h == r;
        if (!found) {
          std::string want, got;
          for (const auto& x : required) want += (want.empty() ? "" : ",") + x;
          for (const auto& x : fields) got += (got.empty() ? "" : ",") + x;
          throw InputError(line_ref(source, line_no) + ": header must have the columns " + want + " (found: " + got + ")");
        }
      }
      t.columns.assign(fields.size(), {});
      have_header = true;
      continue;
    }
    if (fields.size() != t.header.size())
      throw InputError(line_ref(source, line_no) + ": " + std::to_string(fields.size()) + " fields, expected " +
                       std::to_string(t.header.size()) + " (as in the header)");
    for (std::size_t i = 0; i < fields.size(); ++i) {
      const std::string& f = fields[i];
      char* end = nullptr;
      errno = 0;
      const double v = f.empty() ? 0.0 : std::strtod(f.c_str(), &end);
      if (f.empty() || end != f.c_str() + f.size())
        throw InputError(line_ref(source, line_no) + ", column " + t.header[i] + ": '" + f + "' is not a number");
      if (!std::isfinite(v) || errno == ERANGE)
        throw InputError(line_ref(source, line_no) + ", column " + t.header[i] + ": " + f + " is not a finite number");
      t.columns[i].push_back(v);
    }
    t.lines.push_back(line_no);
  }
  if (!have_header) throw InputError(source + ": empty file (expected a header line and data rows)");
  if (t.rows() == 0) throw InputError(source + ": no data rows after the header");
  return t;
}

CsvTable read_csv(const std::string& path, const std::vector<std::string>& required) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_csv(ss.str(), path, required);
}

void require_increasing_time(const CsvTable& t, const std::string& source, const std::string& name) {
  const auto& c = t.column(name);
  for (std::size_t i = 1; i < c.size(); ++i)
    if (!(c[i] > c[i - 1])) {
      char buf[96];
      std::snprintf(buf, sizeof buf, "%.10g is not after the previous %s = %.10g", c[i], name.c_str(), c[i - 1]);
      throw InputError(line_ref(source, t.lines[i]) + ", column " + name + ": " + buf + " (time must increase)");
    }
}

void write_csv(const std::string& path, const std::vector<std::string>& header,
               const std::vector<const std::vector<double>*>& columns) {
  std::string text;
  for (std::size_t i = 0; i < header.size(); ++i) text += (i ? "," : "") + header[i];
  text += '\n';
  const std::size_t rows = columns.empty() ? 0 : columns[0]->size();
  char num[32];
  for (std::size_t r = 0; r < rows; ++r) {
    for (std::size_t c = 0; c < columns.size(); ++c) {
      std::snprintf(num, sizeof num, "%s%.17g", c ? "," : "", (*columns[c])[r]);
      text += num;
    }
    text += '\n';
  }
  write_file_atomically(path, text);
}

}  // namespace pihyst::io
