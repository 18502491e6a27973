#pragma once
// The ffctl configuration file (docs/ffctl.md "The configuration (TOML)"): model, compensator,
// backend, trajectory, loop, lcm and safety sections; or, for many axes, [[axis]] tables
// holding each axis's sections and a [coupling] matrix (docs/ffctl.md "Many axes"). Every field is validated once,
// unknown keys are refused, and every error (io::InputError) names the file, the line,
// the field and the value.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "pihyst/compensator.hpp"
#include "pihyst/can/can_driver.hpp"
#include "pihyst/comedi/comedi_layer_config.hpp"
#include "pihyst/daq/analog_driver.hpp"
#include "pihyst/iio/iio_layer_config.hpp"
#include "pihyst/io/input_error.hpp"
#include "pihyst/lcm/lcm_publisher.hpp"
#include "pihyst/runtime/loop.hpp"
#include "pihyst/io/model_file.hpp"
#include "pihyst/runtime/sim_plant.hpp"
#include "pihyst/runtime/trajectory.hpp"

namespace pihyst::ffctl {

// backend.kind: what the loop drives.
enum class BackendKind : std::uint8_t {
  sim,  // the simulated plant, in process
  can,  // a SocketCAN device (docs/can-protocol.md)
  iio,     // analog channels through libiio (docs/ffctl.md "DAQ backend")
  comedi,  // analog channels through comedilib (the same section)
};
constexpr const char* backend_kind_name(BackendKind k) noexcept {
  return k == BackendKind::can ? "can" : k == BackendKind::iio ? "iio" : k == BackendKind::comedi ? "comedi" : "sim";
}
// Whether this build has the IIO backend (libiio found by pkg-config when it was built).
bool iio_backend_built() noexcept;
bool comedi_backend_built() noexcept;  // the same for comedilib

// One [[axis]] table of a file with many axes (docs/ffctl.md "Many axes"): the per-axis
// sections of a one-axis file (model, compensator, backend.sim, trajectory, safety,
// control, ilc), each validated as there, errors named "axis[i].<field>".
struct FfctlAxis {
  std::string name;
  std::string model_path;
  io::ModelFile model;
  Method method = Method::singularity_free;
  bool allow_ill_conditioned = false;
  runtime::SimPlantConfig sim = runtime::SimPlantConfig::defaults();
  std::string sim_model_path;
  can::CanDriverConfig can;  // backend.kind = "can": the axis's node ([axis.backend.can] over [backend.can])
  iio::IioLayerConfig iio;   // backend.kind = "iio": its output_channel and input_channel ([axis.backend.iio])
  daq::AnalogAxisConfig iio_axis;  // ... and its ranges and scaling
  comedi::ComediLayerConfig comedi;  // backend.kind = "comedi": its channels, ranges, references ([axis.backend.comedi])
  daq::AnalogAxisConfig comedi_axis;  // ... and its D/A range and sensor scaling
  runtime::TrajectorySpec trajectory;
  runtime::SafetyConfig safety;
  runtime::ControlConfig control;
};

struct FfctlConfig {
  std::string source;      // the file, or "<embedded configs/sim.toml>"
  std::string model_path;  // as resolved
  io::ModelFile model;
  Method method = Method::singularity_free;
  bool allow_ill_conditioned = false;
  BackendKind backend = BackendKind::sim;
  runtime::SimPlantConfig sim = runtime::SimPlantConfig::defaults();  // the plant (kind = "sim"; ffcan-sim serves it for "can")
  std::string sim_model_path;  // backend.sim.model_file as resolved ("": the plant's own arrays)
  can::CanDriverConfig can;                           // [backend.can]
  iio::IioLayerConfig iio;                            // [backend.iio]: where the channels are
  daq::AnalogAxisConfig iio_axis;                     // [backend.iio]: their ranges and the sensor's scaling
  comedi::ComediLayerConfig comedi;                   // [backend.comedi]: where the channels are
  daq::AnalogAxisConfig comedi_axis;                  // [backend.comedi]: their ranges and the sensor's scaling
  runtime::TrajectorySpec trajectory;
  runtime::LoopConfig loop;
  lcm::LcmConfig lcm;
  // A file with [[axis]] tables: every axis, in the file's order (the fields above are
  // axis 0's); empty for a one-axis file.
  std::vector<FfctlAxis> axes;
  std::vector<double> coupling;      // [coupling] matrix: the K the compensator decouples (row-major); empty: none
  std::vector<double> sim_coupling;  // [backend.sim.coupling] matrix: the simulated stage's K; empty: none
};

// Relative paths (model.file, trajectory.file, lcm.log_file stays relative to the
// working directory) resolve against base_dir; an embedded config resolves
// model.file "models/tan2009-sec3d.toml" to the embedded copy.
FfctlConfig parse_ffctl_config(std::string_view text, const std::string& source, const std::string& base_dir,
                               bool embedded = false);
FfctlConfig load_ffctl_config(const std::string& path);
// The D/A range of the configured backend (what the safety clamp defaults to).
driver::OutputRange backend_output_range(const FfctlConfig& cfg) noexcept;
FfctlConfig embedded_default_config();
const char* embedded_default_text() noexcept;

// Every key of the configuration file, from the one table the parser reads with
// (`ffctl --list-config-keys` prints it; the docs test checks docs/ffctl.md against it).
struct ConfigKey {
  enum class Type : std::uint8_t { number, integer, boolean, string, numbers, table, matrix, tables };
  std::string name;  // "backend.sim.dac_bits"; a section ("backend.sim") has Type::table
  Type type;
  std::string when;  // "" or the condition it belongs to, e.g. trajectory.kind = "ramps"
  long long min = 0, max = 0;  // Type::integer: the accepted range
};
std::vector<ConfigKey> config_keys();
const char* config_key_type_name(ConfigKey::Type t) noexcept;  // "number", "array of numbers", ...

// SIGHUP: the [trajectory] section of the file alone, validated (and CSV loaded).
runtime::TrajectorySpec load_trajectory_section(const std::string& path);

// SIGHUP with [[axis]] tables: each axis's [axis.trajectory], in the file's order, each
// validated on its own (and CSV loaded); `text` is the table as the file has it, so that a
// caller sees which axes changed. Throws io::InputError.
struct AxisTrajectory {
  std::string name;
  runtime::TrajectorySpec spec;
  std::string text;
};
std::vector<AxisTrajectory> load_axis_trajectories(const std::string& path);

}  // namespace pihyst::ffctl
