#pragma once
// The ffctl configuration file (README "ffctl configuration"): model, compensator,
// backend, trajectory, loop, lcm and safety sections. Every field is validated once,
// unknown keys are refused, and every error (io::InputError) names the file, the line,
// the field and the value.
#include <string>
#include <string_view>

#include "pihyst/compensator.hpp"
#include "pihyst/runtime/can_driver.hpp"
#include "pihyst/io/input_error.hpp"
#include "pihyst/runtime/lcm_publisher.hpp"
#include "pihyst/runtime/loop.hpp"
#include "pihyst/io/model_file.hpp"
#include "pihyst/runtime/sim_plant.hpp"
#include "pihyst/runtime/trajectory.hpp"

namespace pihyst::runtime {

struct FfctlConfig {
  std::string source;      // the file, or "<embedded configs/sim.toml>"
  std::string model_path;  // as resolved
  io::ModelFile model;
  Method method = Method::singularity_free;
  bool allow_ill_conditioned = false;
  std::string backend = "sim";                  // "sim" or "can"
  SimPlantConfig sim = SimPlantConfig::defaults();  // the plant (kind = "sim"; ffcan-sim serves it for "can")
  CanDriverConfig can;                           // [backend.can]
  TrajectorySpec trajectory;
  LoopConfig loop;
  LcmConfig lcm;
};

// Relative paths (model.file, trajectory.file, lcm.log_file stays relative to the
// working directory) resolve against base_dir; an embedded config resolves
// model.file "models/tan2009-sec3d.toml" to the embedded copy.
FfctlConfig parse_ffctl_config(std::string_view text, const std::string& source, const std::string& base_dir,
                               bool embedded = false);
FfctlConfig load_ffctl_config(const std::string& path);
// The D/A range of the configured backend (what the safety clamp defaults to).
OutputRange backend_output_range(const FfctlConfig& cfg) noexcept;
FfctlConfig embedded_default_config();
const char* embedded_default_text() noexcept;

// SIGHUP: the [trajectory] section of the file alone, validated (and CSV loaded).
TrajectorySpec load_trajectory_section(const std::string& path);

}  // namespace pihyst::runtime
