// libFuzzer target: command frames off the LCM bus, decoded and validated as ffctl's
// publisher thread does. Nothing may crash or allocate what a frame merely claims.
#include <cstddef>
#include <cstdint>
#include <exception>
#include <string>
#include <vector>

#include <pihyst/lcm/lcm_publisher.hpp>
#include <pihyst/runtime/trajectory.hpp>
#include <pihyst_lcm/command_t.hpp>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  pihyst_lcm::command_t cmd;
  if (!pihyst::lcm::decode_command(data, size, cmd).empty()) return 0;
  pihyst::runtime::TrajectorySpec spec;
  static const std::vector<std::string> axes = {"x", "y"};  // an [[axis]] file's, as ffctl passes them
  std::size_t axis = 99;
  if (!pihyst::lcm::validate_command(cmd, &spec, axes, &axis).empty()) return 0;
  if (cmd.action == "trajectory" && axis >= axes.size()) __builtin_trap();
  if (cmd.action != "trajectory") return 0;
  try {
    pihyst::runtime::Trajectory t(spec);  // as the publisher does; it may refuse with a reason
  } catch (const std::exception& e) {
    if (e.what()[0] == '\0') __builtin_trap();
  }
  return 0;
}
