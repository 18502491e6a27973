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

#include "pihyst/driver/config_error.hpp"

namespace pihyst::runtime {

enum class TrajectoryKind : std::uint8_t { triangle, ramps, sines, csv, steps, raster };
const char* trajectory_kind_name(TrajectoryKind k) noexcept;

struct TriangleSpec {  // starts at z_min_um, rising
  double frequency_hz = 8.0;
  double z_min_um = 0.0;
  double z_max_um = 15.0;
  // The fraction of each half-period spent in a rounded turnaround, in [0, 1]: the speed
  // blends through zero along a quarter-sine on each side of a reversal (position and
  // velocity continuous), constant between. 0: the sharp triangle; 1: a sinusoid.
  double turnaround = 0.0;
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

struct StepsSpec {  // step-and-hold: levels_um[i] for holds_s[i], then the last level held
  static constexpr std::size_t max_holds = 64;
  std::vector<double> levels_um;
  std::vector<double> holds_s;  // > 0, one per level
};

// One axis of an XY raster (a pair of axes, each with its own RasterSpec: the same
// line_rate_hz and lines, one fast and one slow). A frame is 2 lines_ lines: the slow axis
// goes from z_min_um to z_max_um over `lines` lines and back over as many, so no full-range
// jump ends a frame; its period (both axes') is 2 lines / line_rate_hz.
//   fast: a triangle at the line rate (one trace and one retrace per line), its turnarounds
//         rounded (TriangleSpec::turnaround);
//   slow, staircase: level k of lines evenly spaced levels held for line k of each half
//         frame (one step per line, at the fast axis's z_min_um turnaround);
//   slow, ramp: a triangle over the frame (one line moves it one level).
enum class RasterAxis : std::uint8_t { fast, slow };
enum class RasterSlow : std::uint8_t { staircase, ramp };
struct RasterSpec {
  static constexpr long long max_lines = 4096;
  RasterAxis axis = RasterAxis::fast;
  double line_rate_hz = 50.0;
  long long lines = 16;  // in [2, max_lines]
  double z_min_um = 0.0;
  double z_max_um = 15.0;
  double turnaround = 0.2;  // fast axis: as TriangleSpec::turnaround
  RasterSlow slow = RasterSlow::staircase;
  double frame_period_s() const noexcept { return 2.0 * static_cast<double>(lines) / line_rate_hz; }
};

struct CsvSpec {  // columns t (s, strictly increasing), z (um); linear interpolation
  std::string file;
  bool repeat = false;  // false: hold the last value; true: repeat with period t_last - t_first
  std::vector<double> t, z;  // filled by load_csv_trajectory or given directly
};

// Bounds of every trajectory parameter (docs/ffctl.md "Running", "Bounded work per sample"): they keep one
// sample's work bounded and the set-points finite, whatever the configuration.
struct TrajectoryLimits {
  static constexpr double max_abs_um = 1e6;          // |z| of any set-point (1 m)
  static constexpr double min_frequency_hz = 1e-6;   // triangle, sines
  static constexpr double max_frequency_hz = 5e4;    // Nyquist of the fastest loop (100 kHz)
  static constexpr double max_sines_frequency_ratio = 100.0;  // bounds the extremum search
  static constexpr double min_velocity_um_s = 1e-6;  // ramps
  static constexpr double max_time_s = 1e7;          // csv t (116 days)
  // ramps: each ramp lasts at least one loop period (min_swing / velocity_max >= 1/rate);
  // triangle and sines: at most rate/2 (Nyquist); checked by validate_sampling(rate_hz).
};

struct TrajectorySpec {
  TrajectoryKind kind = TrajectoryKind::triangle;
  TriangleSpec triangle;
  RampsSpec ramps;
  SinesSpec sines;
  CsvSpec csv;
  StepsSpec steps;
  RasterSpec raster;
  // Throws ConfigError (config_error.hpp) naming the field ("trajectory.*") and the value.
  void validate() const;
  // validate() and the limits that depend on the loop rate (Nyquist, one ramp per sample).
  void validate_sampling(double rate_hz) const;
  // The lowest and highest set-point it can give (sines: offset -/+ the sum of |a_i|).
  void z_range(double& lo, double& hi) const;
  // The repetition period (s): triangle 1/f, sines the common period of the components
  // (0 when they have none within 1000 periods of the lowest), csv with repeat its span;
  // 0 for a non-periodic trajectory (ramps, csv without repeat).
  double period_s() const noexcept;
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
  // Fault injection only: no validation at all (the loop does not check it either), so a
  // test can give the loop the set-points a configuration can no longer produce (not
  // finite) and see its own defences act.
  static Trajectory without_validation(TrajectorySpec spec);

  Setpoint at(double t) noexcept;
  void restart() noexcept;
  // spec().validate_sampling(rate_hz) (nothing for the default constant): the loop calls it
  // for every trajectory it is given. Throws std::invalid_argument.
  void check_sampling(double rate_hz) const;
  const TrajectorySpec& spec() const noexcept { return spec_; }
  // Steps: the hold that trajectory time t is in and the time since it began (the last
  // hold lasts for ever); false for any other kind or t < 0. Binary search: bounded.
  bool hold_at(double t, std::size_t& index, double& since) const noexcept;

 private:
  Trajectory(TrajectorySpec spec, bool validated);
  Setpoint triangle_at(double t) const noexcept;
  static Setpoint triangle_point(const TriangleSpec& s, double t) noexcept;
  static double rounded_rise(double d, double r, double h) noexcept;
  Setpoint ramps_at(double t) noexcept;
  Setpoint sines_at(double t) noexcept;
  Setpoint csv_at(double t) noexcept;
  Setpoint steps_at(double t) const noexcept;
  Setpoint raster_at(double t) const noexcept;
  double sines_value(double t) const noexcept;
  double sines_slope(double t) const noexcept;
  void ramps_next_segment() noexcept;
  double ramps_uniform() noexcept;

  TrajectorySpec spec_;
  bool from_spec_ = false;  // false: the default constant 0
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
  // steps: start time of each hold (cumulative holds_s)
  std::vector<double> step_start_;
};

}  // namespace pihyst::runtime
