#pragma once
// Shared by the tests that run ffctl as a process: configs/sim.toml made usable from a
// scratch directory, and an ffctl LCM log decoded (traces and status messages).
#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <lcm/lcm-cpp.hpp>
#include <pihyst_lcm/axis_status_t.hpp>
#include <pihyst_lcm/axis_trace_batch_t.hpp>
#include <pihyst_lcm/loop_status_t.hpp>
#include <pihyst_lcm/trace_batch_t.hpp>

#include "config_text.hpp"
#include "process_support.hpp"

namespace pihyst::test {

inline std::string sim_config_text(const std::vector<std::pair<std::string, std::string>>& replacements = {}) {
  return config_text("sim.toml", replacements);
}

// The [trajectory] section of sim.toml replaced by `section` (which must end in a blank line).
inline std::string sim_config_with_trajectory(const std::string& section,
                                              std::vector<std::pair<std::string, std::string>> replacements = {}) {
  std::string text = sim_config_text(std::move(replacements));
  const auto a = text.find("[trajectory]"), b = text.find("[loop]");
  if (a == std::string::npos || b == std::string::npos || b < a) {
    ADD_FAILURE() << "configs/sim.toml: no [trajectory] before [loop]";
    return text;
  }
  text.replace(a, b - a, section);
  return text;
}

// Every trace sample and status message of an ffctl LCM log, in log order.
struct TraceLog {
  bool opened = false;
  std::vector<std::int64_t> sample;  // run-wide sample index
  std::vector<double> desired_um, command_v, measured_um;
  std::vector<int> flags;
  std::vector<pihyst_lcm::loop_status_t> status;
};

inline TraceLog read_trace_log(const std::string& path, const std::string& trace_channel = "PIHYST_TRACE",
                               const std::string& status_channel = "PIHYST_STATUS") {
  TraceLog out;
  ::lcm::LogFile lf(path, "r");
  if (!lf.good()) return out;
  out.opened = true;
  while (const ::lcm::LogEvent* ev = lf.readNextEvent()) {
    if (ev->channel == trace_channel) {
      pihyst_lcm::trace_batch_t m;
      if (m.decode(ev->data, 0, ev->datalen) < 0) {
        ADD_FAILURE() << path << ": undecodable trace batch";
        continue;
      }
      for (std::int32_t k = 0; k < m.n; ++k) out.sample.push_back(m.first_sample + k);
      out.desired_um.insert(out.desired_um.end(), m.desired_um.begin(), m.desired_um.end());
      out.command_v.insert(out.command_v.end(), m.command_v.begin(), m.command_v.end());
      out.measured_um.insert(out.measured_um.end(), m.measured_um.begin(), m.measured_um.end());
      out.flags.insert(out.flags.end(), m.flags.begin(), m.flags.end());
    } else if (ev->channel == status_channel) {
      pihyst_lcm::loop_status_t st;
      if (st.decode(ev->data, 0, ev->datalen) < 0) {
        ADD_FAILURE() << path << ": undecodable status message";
        continue;
      }
      out.status.push_back(st);
    }
  }
  return out;
}

// Every per-axis message of an ffctl LCM log (a loop of more than one axis), in log order.
struct AxisTraceLog {
  std::vector<pihyst_lcm::axis_trace_batch_t> batches;
  std::vector<pihyst_lcm::axis_status_t> status;
};

inline AxisTraceLog read_axis_trace_log(const std::string& path, const std::string& trace_channel = "PIHYST_AXIS_TRACE",
                                        const std::string& status_channel = "PIHYST_AXIS_STATUS") {
  AxisTraceLog out;
  ::lcm::LogFile lf(path, "r");
  if (!lf.good()) return out;
  while (const ::lcm::LogEvent* ev = lf.readNextEvent()) {
    if (ev->channel == trace_channel) {
      pihyst_lcm::axis_trace_batch_t m;
      if (m.decode(ev->data, 0, ev->datalen) < 0) ADD_FAILURE() << path << ": undecodable axis trace batch";
      else out.batches.push_back(std::move(m));
    } else if (ev->channel == status_channel) {
      pihyst_lcm::axis_status_t st;
      if (st.decode(ev->data, 0, ev->datalen) < 0) ADD_FAILURE() << path << ": undecodable axis status";
      else out.status.push_back(std::move(st));
    }
  }
  return out;
}

}  // namespace pihyst::test
