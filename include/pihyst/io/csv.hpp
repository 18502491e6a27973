#pragma once
// Plain numeric CSV with a header line: reading with named columns, and writing
// through a temporary file so a failed run never leaves a partial output.
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "pihyst/io/input_error.hpp"

namespace pihyst::io {

struct CsvTable {
  std::vector<std::string> header;
  std::vector<std::vector<double>> columns;  // one per header entry
  std::vector<std::size_t> lines;            // file line number of each row (1-based)

  std::size_t rows() const { return lines.size(); }
  // The column of that name; throws InputError if absent.
  const std::vector<double>& column(const std::string& name) const;
};

// Every field must be a finite number; every row must have as many fields as the
// header; `required` columns must be present (others are kept too).
CsvTable parse_csv(std::string_view text, const std::string& source, const std::vector<std::string>& required);
CsvTable read_csv(const std::string& path, const std::vector<std::string>& required);

// Checks that a time column strictly increases; the message names the line.
void require_increasing_time(const CsvTable& table, const std::string& source, const std::string& name = "t");

// Writes header + columns (equal lengths) to `path` atomically (temp file + rename).
void write_csv(const std::string& path, const std::vector<std::string>& header,
               const std::vector<const std::vector<double>*>& columns);

}  // namespace pihyst::io
