#pragma once
// Set-point sources of the feed-forward loop. Each gives, for a time t (s, from the
// trajectory's start), the desired displacement and a preview of the next extremum
// (value and time), which a preview inverse needs. Construction validates and may
// allocate (CSV); at() is noexcept and allocation-free and expects t non-decreasing
// (a smaller t restarts the sequence, which for ramps means recomputing from 0).
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "pihyst/runtime/config_error.hpp"

namespace pihyst::runtime {

enum class TrajectoryKind : std::uint8_t { triangle, ramps, sines, csv };
const char* trajectory_kind_name(TrajectoryKind k) noexcept;

struct TriangleSpec {  // starts at z_min_um, rising
  double frequency_hz = 8.0;
  double z_min_um = 0.0;
  double z_max_um = 15.0;
};

struct RampsSpec {  // non-periodic linear ramps between seeded random extrema
  std::uint64_t seed = 1;
  double z_min_um = 1.0;
  double z_max_um = 14.0;
  double velocity_min_um_s = 50.0;
  double velocity_max_um_s = 300.0;
  double min_swing_um = 1.0;  // each ramp moves at least this far
};

struct SinesSpec {  // offset + sum a_i sin(2 pi f_i t + phi_i)
  static constexpr std::size_t max_components = 16;
  double offset_um = 7.5;
  std::vector<double> amplitudes_um;
  std::vector<double> frequencies_hz;
  std::vector<double> phases_rad;  // empty: all 0
};

struct CsvSpec {  // columns t (s, strictly increasing), z (um); linear interpolation
  std::string file;
  bool repeat = false;  // false: hold the last value; true: repeat with period t_last - t_first
  std::vector<double> t, z;  // filled by load_csv_trajectory or given directly
};

struct TrajectorySpec {
  TrajectoryKind kind = TrajectoryKind::triangle;
  TriangleSpec triangle;
  RampsSpec ramps;
  SinesSpec sines;
  CsvSpec csv;
  // Throws ConfigError (config_error.hpp) naming the field ("trajectory.*") and the value.
  void validate() const;
  std::string describe() const;
};

// Reads spec.csv.file into spec.csv.t/z (io::InputError on a bad file).
void load_csv_trajectory(CsvSpec& spec);

struct Setpoint {
  double z_um = 0.0;
  double next_extremum_um = 0.0;  // preview: the next turning point at or after t
  double next_extremum_t = 0.0;   // and when it comes (s, trajectory time)
};

class Trajectory {
 public:
  Trajectory();  // a constant 0 um (triangle of zero height) until assigned
  explicit Trajectory(TrajectorySpec spec);  // validates; throws ConfigError

  Setpoint at(double t) noexcept;
  void restart() noexcept;
  const TrajectorySpec& spec() const noexcept { return spec_; }

 private:
  Setpoint triangle_at(double t) const noexcept;
  Setpoint ramps_at(double t) noexcept;
  Setpoint sines_at(double t) noexcept;
  Setpoint csv_at(double t) noexcept;
  double sines_value(double t) const noexcept;
  double sines_slope(double t) const noexcept;
  void ramps_next_segment() noexcept;
  double ramps_uniform() noexcept;

  TrajectorySpec spec_;
  // ramps: current segment [t0, t1] from z0 to z1
  std::uint64_t rng_ = 0;
  double seg_t0_ = 0, seg_t1_ = 0, seg_z0_ = 0, seg_z1_ = 0;
  bool ramp_rise_ = false;
  // sines: cached next extremum
  double sine_ext_t_ = -1.0, sine_ext_z_ = 0.0, sine_h_ = 0.0;
  std::size_t sine_max_steps_ = 0;
  // csv
  std::size_t csv_i_ = 0;
  std::vector<std::size_t> csv_next_ext_;  // per row: index of the next turning point after it
  std::vector<unsigned char> csv_turning_;  // per row: is a turning point
};

}  // namespace pihyst::runtime
