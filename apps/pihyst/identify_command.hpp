#pragma once
#include <limits>
// pihyst identify: fit a model file to measured records (t,x,z).
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "pihyst/identify_tool/identify_model.hpp"

namespace pihyst::app {

// The fit's options (pihyst::identify_tool::IdentifySettings) and the files.
struct IdentifyOptions : pihyst::identify_tool::IdentifySettings {
  std::vector<std::string> data;  // REC.csv files, header t,x,z (s, V, µm)
  std::string out;
  std::string report;  // PNG
  // given (Hz, > 0): the records have no header and two columns x,z; t is built as i / sample_rate
  double sample_rate = std::numeric_limits<double>::quiet_NaN();
};

// Registers the subcommand; the options are filled when it is parsed.
CLI::App* add_identify_command(CLI::App& app, IdentifyOptions& o);

// Runs it: throws io::InputError for bad data (exit 2), std::exception otherwise.
int run_identify(const IdentifyOptions& o, const std::string& argv0);

}  // namespace pihyst::app
