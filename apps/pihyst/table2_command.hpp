#pragma once
// pihyst repro table2: the paper's Table II on the simulated plant (identification from
// the plant's records, then the loop without/with the mapping and with preview).
#include <cstdint>
#include <string>
#include <vector>

namespace pihyst::app {

struct Table2CommandOptions {
  std::uint64_t seed = 1;
  std::string csv;    // traces: motion,method,t,desired,measured
  std::string plot;   // PNG
  std::string model;  // write the identified rate-dependent model here (TOML)
  std::vector<double> thresholds;  // play thresholds (V); empty: Table2Options' default
};

// Prints the JSON report; returns the exit status.
int run_table2(const Table2CommandOptions& o, const std::string& argv0);

}  // namespace pihyst::app
