#pragma once
// Plain numeric CSV with a header line: reading with named columns, and writing
// through io::write_file_atomically so a failed run never leaves a partial output.
// Reading: a UTF-8 byte-order mark is skipped; the required columns must hold finite
// numbers (locale-independent, text::parse_number); other columns may hold anything and
// are ignored, but every row must have as many fields as the header.
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "pihyst/io/input_error.hpp"

namespace pihyst::io {

struct CsvTable {
  std::vector<std::string> header;           // every column of the file, in order
  std::vector<std::string> names;            // the required columns, in the order asked for
  std::vector<std::vector<double>> columns;  // one per entry of names
  std::vector<std::size_t> lines;            // file line number of each row (1-based)

  std::size_t rows() const { return lines.size(); }
  // The column of that name; throws InputError if absent.
  const std::vector<double>& column(const std::string& name) const;
};

// `required` columns must be present and hold finite numbers; every row must have as
// many fields as the header. read_csv reads through io::read_input_file (csv_file_kind).
CsvTable parse_csv(std::string_view text, const std::string& source, const std::vector<std::string>& required);
CsvTable read_csv(const std::string& path, const std::vector<std::string>& required);
// A file without a header line (identify --sample-rate: two columns x,z): every row has
// exactly names.size() numeric fields, separated by a comma or by tabs/spaces; the table's
// header is `names`.
CsvTable parse_columns(std::string_view text, const std::string& source, const std::vector<std::string>& names);
CsvTable read_columns(const std::string& path, const std::vector<std::string>& names);

// Checks that a time column strictly increases; the message names the line.
void require_increasing_time(const CsvTable& table, const std::string& source, const std::string& name = "t");

// The sample period of a time column that must be uniform to 1 % (math.md §8.1: creep's
// coefficients need one period per run); `why` says who needs it. Otherwise refused
// with the line of the first step that is off.
double require_uniform_period(const CsvTable& table, const std::string& source, const std::string& why,
                              const std::string& name = "t");

// Writes header + columns (equal lengths) to `path` by the output rule of atomic_file.hpp
// (a file atomically, a device or FIFO in place); errors name `option` and the path.
void write_csv(const std::string& path, const std::vector<std::string>& header,
               const std::vector<const std::vector<double>*>& columns, const std::string& option = "output");

}  // namespace pihyst::io
