#include "pihyst/runtime/trajectory.hpp"

#include "pihyst/text/whole_number.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "pihyst/io/csv.hpp"
#include "pihyst/text/number_text.hpp"
#include "pihyst/driver/config_error.hpp"

namespace pihyst::runtime {
namespace {

constexpr double kTwoPi = 6.283185307179586476925286766559;

[[noreturn]] void bad(const std::string& field, double value, const std::string& why,
                      std::size_t index = driver::ConfigError::no_index) {
  throw driver::ConfigError("trajectory." + field, value, why, index);
}

void finite(const std::string& f, double v, std::size_t index = driver::ConfigError::no_index) {
  if (!std::isfinite(v)) bad(f, v, "must be a finite number", index);
}
void positive(const std::string& f, double v, std::size_t index = driver::ConfigError::no_index) {
  if (!(std::isfinite(v) && v > 0)) bad(f, v, "must be a finite number > 0", index);
}

// An array field whose length does not match: no single value to show.
[[noreturn]] void bad_length(const std::string& field, std::size_t have, const std::string& expected) {
  throw driver::ConfigError("trajectory." + field, "", "has " + std::to_string(have) + " elements, " + expected);
}
using L = TrajectoryLimits;
void position(const std::string& f, double v, std::size_t index = driver::ConfigError::no_index) {
  if (!(std::isfinite(v) && std::fabs(v) <= L::max_abs_um))
    bad(f, v, "must be a finite number in [-" + text::number_text(L::max_abs_um) + ", " + text::number_text(L::max_abs_um) + "] um", index);
}
void frequency(const std::string& f, double v, std::size_t index = driver::ConfigError::no_index) {
  if (!(std::isfinite(v) && v >= L::min_frequency_hz && v <= L::max_frequency_hz))
    bad(f, v, "must be a number in [" + text::number_text(L::min_frequency_hz) + ", " + text::number_text(L::max_frequency_hz) + "] Hz", index);
}
void velocity(const std::string& f, double v, std::size_t index = driver::ConfigError::no_index) {
  if (!(std::isfinite(v) && v >= L::min_velocity_um_s))
    bad(f, v, "must be a finite number >= " + text::number_text(L::min_velocity_um_s) + " um/s", index);
}

}  // namespace

const char* trajectory_kind_name(TrajectoryKind k) noexcept {
  switch (k) {
    case TrajectoryKind::triangle: return "triangle";
    case TrajectoryKind::ramps: return "ramps";
    case TrajectoryKind::sines: return "sines";
    case TrajectoryKind::csv: return "csv";
    case TrajectoryKind::steps: return "steps";
    case TrajectoryKind::raster: return "raster";
  }
  return "unknown";
}

void TrajectorySpec::validate() const {
  switch (kind) {
    case TrajectoryKind::raster:
      frequency("line_rate_hz", raster.line_rate_hz);
      if (raster.lines < 2 || raster.lines > RasterSpec::max_lines)
        bad("lines", static_cast<double>(raster.lines),
            "must be an integer in [2, " + std::to_string(RasterSpec::max_lines) + "]");
      position("z_min_um", raster.z_min_um);
      position("z_max_um", raster.z_max_um);
      if (!(raster.z_max_um > raster.z_min_um)) bad("z_max_um", raster.z_max_um, "must be > z_min_um");
      if (!(std::isfinite(raster.turnaround) && raster.turnaround >= 0.0 && raster.turnaround <= 1.0))
        bad("turnaround", raster.turnaround,
            "must be a finite number in [0, 1] (the fraction of each half-line spent turning around)");
      break;
    case TrajectoryKind::triangle:
      frequency("frequency_hz", triangle.frequency_hz);
      position("z_min_um", triangle.z_min_um);
      position("z_max_um", triangle.z_max_um);
      if (!(triangle.z_max_um > triangle.z_min_um)) bad("z_max_um", triangle.z_max_um, "must be > z_min_um");
      if (!(std::isfinite(triangle.turnaround) && triangle.turnaround >= 0.0 && triangle.turnaround <= 1.0))
        bad("turnaround", triangle.turnaround,
            "must be a finite number in [0, 1] (the fraction of each half-period spent turning around)");
      break;
    case TrajectoryKind::ramps:
      position("z_min_um", ramps.z_min_um);
      position("z_max_um", ramps.z_max_um);
      if (!(ramps.z_max_um > ramps.z_min_um)) bad("z_max_um", ramps.z_max_um, "must be > z_min_um");
      velocity("velocity_min_um_s", ramps.velocity_min_um_s);
      velocity("velocity_max_um_s", ramps.velocity_max_um_s);
      if (ramps.velocity_max_um_s < ramps.velocity_min_um_s)
        bad("velocity_max_um_s", ramps.velocity_max_um_s, "must be >= velocity_min_um_s");
      positive("min_swing_um", ramps.min_swing_um);
      if (!(ramps.min_swing_um <= 0.5 * (ramps.z_max_um - ramps.z_min_um)))
        bad("min_swing_um", ramps.min_swing_um, "must be <= half of z_max_um - z_min_um");
      break;
    case TrajectoryKind::sines: {
      finite("offset_um", sines.offset_um);
      const std::size_t n = sines.amplitudes_um.size();
      if (n == 0) throw driver::ConfigError("trajectory.amplitudes_um", "", "must not be empty");
      if (n > SinesSpec::max_components)
        bad_length("amplitudes_um", n, "at most " + std::to_string(SinesSpec::max_components) + " allowed");
      if (sines.frequencies_hz.size() != n)
        bad_length("frequencies_hz", sines.frequencies_hz.size(), "expected " + std::to_string(n) + " (one per amplitude)");
      if (!sines.phases_rad.empty() && sines.phases_rad.size() != n)
        bad_length("phases_rad", sines.phases_rad.size(), "expected " + std::to_string(n) + " (one per amplitude) or none");
      position("offset_um", sines.offset_um);
      for (std::size_t i = 0; i < n; ++i) {
        position("amplitudes_um", sines.amplitudes_um[i], i);
        frequency("frequencies_hz", sines.frequencies_hz[i], i);
        if (!sines.phases_rad.empty()) finite("phases_rad", sines.phases_rad[i], i);
      }
      {
        const auto [fmin, fmax] = std::minmax_element(sines.frequencies_hz.begin(), sines.frequencies_hz.end());
        if (*fmax > L::max_sines_frequency_ratio * *fmin)
          bad("frequencies_hz", *fmax,
              "the fastest component may be at most " + text::number_text(L::max_sines_frequency_ratio) +
                  " times the slowest (" + text::number_text(*fmin) + " Hz): that bounds the search for the next extremum");
        double lo = 0, hi = 0;
        z_range(lo, hi);
        if (!(lo >= -L::max_abs_um && hi <= L::max_abs_um))
          bad("amplitudes_um", hi - sines.offset_um,
              "offset_um -/+ the sum of |amplitudes_um| must stay within [-" + text::number_text(L::max_abs_um) + ", " +
                  text::number_text(L::max_abs_um) + "] um");
      }
      break;
    }
    case TrajectoryKind::steps: {
      const std::size_t n = steps.levels_um.size();
      if (n == 0) throw driver::ConfigError("trajectory.levels_um", "", "must not be empty");
      if (n > StepsSpec::max_holds)
        bad_length("levels_um", n, "at most " + std::to_string(StepsSpec::max_holds) + " allowed");
      if (steps.holds_s.size() != n)
        bad_length("holds_s", steps.holds_s.size(), "expected " + std::to_string(n) + " (one per level)");
      double total = 0;
      for (std::size_t i = 0; i < n; ++i) {
        position("levels_um", steps.levels_um[i], i);
        if (!(std::isfinite(steps.holds_s[i]) && steps.holds_s[i] > 0 && steps.holds_s[i] <= L::max_time_s))
          bad("holds_s", steps.holds_s[i], "must be a finite number in (0, " + text::number_text(L::max_time_s) + "] s", i);
        total += steps.holds_s[i];
      }
      if (!(total <= L::max_time_s))
        bad("holds_s", total, "the holds must sum to at most " + text::number_text(L::max_time_s) + " s");
      break;
    }
    case TrajectoryKind::csv: {
      // The file's rows (load_csv_trajectory refuses a bad file with its line first).
      const std::string file = "\"" + csv.file + "\"";
      auto bad_row = [&](const char* column, std::size_t i, double v, const std::string& why) {
        throw driver::ConfigError("trajectory.file", file,
                          std::string(column) + "[" + std::to_string(i) + "] = " + text::number_text(v) + ": " + why);
      };
      if (csv.t.size() < 2)
        throw driver::ConfigError("trajectory.file", file, "needs at least 2 rows of t,z, has " + std::to_string(csv.t.size()));
      if (csv.z.size() != csv.t.size()) throw driver::ConfigError("trajectory.file", file, "t and z differ in length");
      if (!(csv.t[0] >= 0)) bad_row("t", 0, csv.t[0], "the first time must be >= 0");
      for (std::size_t i = 0; i < csv.t.size(); ++i) {
        if (!(std::isfinite(csv.t[i]) && csv.t[i] <= L::max_time_s))
          bad_row("t", i, csv.t[i], "must be a finite number <= " + text::number_text(L::max_time_s) + " s");
        if (!(std::isfinite(csv.z[i]) && std::fabs(csv.z[i]) <= L::max_abs_um))
          bad_row("z", i, csv.z[i], "must be a finite number in [-" + text::number_text(L::max_abs_um) + ", " + text::number_text(L::max_abs_um) + "] um");
        if (i > 0 && !(csv.t[i] > csv.t[i - 1])) bad_row("t", i, csv.t[i], "time must strictly increase");
      }
      break;
    }
  }
}

void TrajectorySpec::validate_sampling(double rate_hz) const {
  // (allocates only to say what is wrong: the loop's hand-over calls it)
  const double nyquist = 0.5 * rate_hz;
  auto at = [rate_hz] { return " at loop.rate_hz = " + text::number_text(rate_hz) + ")"; };
  switch (kind) {
    case TrajectoryKind::raster:
      if (raster.line_rate_hz > nyquist)
        bad("line_rate_hz", raster.line_rate_hz, "must be at most half the loop rate (" + text::number_text(nyquist) + " Hz" + at());
      break;
    case TrajectoryKind::triangle:
      if (triangle.frequency_hz > nyquist)
        bad("frequency_hz", triangle.frequency_hz, "must be at most half the loop rate (" + text::number_text(nyquist) + " Hz" + at());
      break;
    case TrajectoryKind::sines:
      for (std::size_t i = 0; i < sines.frequencies_hz.size(); ++i)
        if (sines.frequencies_hz[i] > nyquist)
          bad("frequencies_hz", sines.frequencies_hz[i], "must be at most half the loop rate (" + text::number_text(nyquist) + " Hz" + at(),
              i);
      break;
    case TrajectoryKind::ramps:
      // the shortest ramp (min_swing at velocity_max) lasts at least one period, so one
      // sample never walks through more than one ramp
      if (ramps.velocity_max_um_s > ramps.min_swing_um * rate_hz)
        bad("velocity_max_um_s", ramps.velocity_max_um_s,
            "must be at most min_swing_um x loop.rate_hz = " + text::number_text(ramps.min_swing_um * rate_hz) +
                " um/s (the shortest ramp must last one loop period" + at());
      break;
    case TrajectoryKind::steps:
      // one hold per sample at most: the loop's hold bookkeeping sees every hold
      for (std::size_t i = 0; i < steps.holds_s.size(); ++i)
        if (steps.holds_s[i] * rate_hz < 1.0)
          bad("holds_s", steps.holds_s[i], "must last at least one loop period (" + text::number_text(1.0 / rate_hz) + " s" + at(), i);
      break;
    case TrajectoryKind::csv: break;
  }
}

void TrajectorySpec::z_range(double& lo, double& hi) const {
  switch (kind) {
    case TrajectoryKind::triangle: lo = triangle.z_min_um; hi = triangle.z_max_um; return;
    case TrajectoryKind::raster: lo = raster.z_min_um; hi = raster.z_max_um; return;
    case TrajectoryKind::ramps: lo = ramps.z_min_um; hi = ramps.z_max_um; return;
    case TrajectoryKind::sines: {
      double sum = 0;
      for (double a : sines.amplitudes_um) sum += std::fabs(a);
      lo = sines.offset_um - sum;
      hi = sines.offset_um + sum;
      return;
    }
    case TrajectoryKind::steps:
      lo = steps.levels_um.empty() ? 0.0 : *std::min_element(steps.levels_um.begin(), steps.levels_um.end());
      hi = steps.levels_um.empty() ? 0.0 : *std::max_element(steps.levels_um.begin(), steps.levels_um.end());
      return;
    case TrajectoryKind::csv:
      lo = csv.z.empty() ? 0.0 : *std::min_element(csv.z.begin(), csv.z.end());
      hi = csv.z.empty() ? 0.0 : *std::max_element(csv.z.begin(), csv.z.end());
      return;
  }
}

std::string TrajectorySpec::describe() const {
  switch (kind) {
    case TrajectoryKind::raster:
      return std::string("raster ") + (raster.axis == RasterAxis::fast ? "fast" : "slow") + " axis, " +
             std::to_string(raster.lines) + " lines at " + text::number_text(raster.line_rate_hz) + " Hz, " +
             text::number_text(raster.z_min_um) + ".." + text::number_text(raster.z_max_um) + " um" +
             (raster.axis == RasterAxis::slow ? (raster.slow == RasterSlow::ramp ? ", ramp" : ", staircase") : "");
    case TrajectoryKind::triangle:
      return "triangle " + text::number_text(triangle.frequency_hz) + " Hz, " + text::number_text(triangle.z_min_um) + ".." + text::number_text(triangle.z_max_um) + " um" +
             (triangle.turnaround > 0 ? ", turnaround " + text::number_text(triangle.turnaround) : std::string());
    case TrajectoryKind::ramps:
      return "ramps seed " + std::to_string(ramps.seed) + ", " + text::number_text(ramps.z_min_um) + ".." + text::number_text(ramps.z_max_um) + " um, " +
             text::number_text(ramps.velocity_min_um_s) + ".." + text::number_text(ramps.velocity_max_um_s) + " um/s";
    case TrajectoryKind::sines: return "sum of " + std::to_string(sines.amplitudes_um.size()) + " sinusoids";
    case TrajectoryKind::steps: return "steps, " + std::to_string(steps.levels_um.size()) + " holds";
    case TrajectoryKind::csv: return "csv " + csv.file + " (" + std::to_string(csv.t.size()) + " rows)";
  }
  return "?";
}

void load_csv_trajectory(CsvSpec& spec) {
  const io::CsvTable table = io::read_csv(spec.file, {"t", "z"});
  io::require_increasing_time(table, spec.file, "t");
  spec.t = table.column("t");
  spec.z = table.column("z");
}

Trajectory::Trajectory() {
  spec_.triangle.z_min_um = spec_.triangle.z_max_um = 0.0;
}

void Trajectory::check_sampling(double rate_hz) const {
  if (from_spec_) spec_.validate_sampling(rate_hz);
}

Trajectory Trajectory::without_validation(TrajectorySpec spec) {
  return Trajectory(std::move(spec), false);
}

Trajectory::Trajectory(TrajectorySpec spec) : Trajectory(std::move(spec), true) {}

Trajectory::Trajectory(TrajectorySpec spec, bool validated) : spec_(std::move(spec)), from_spec_(validated) {
  if (validated) spec_.validate();
  if (spec_.kind == TrajectoryKind::sines) {
    double fmax = 0, fmin = 1e300;
    for (double f : spec_.sines.frequencies_hz) {
      fmax = std::max(fmax, f);
      fmin = std::min(fmin, f);
    }
    sine_h_ = 1.0 / (64.0 * fmax);
    // an extremum exists within one period of the slowest component for any sum
    // whose slowest component dominates; search up to 2 of those periods
    // (in double first: a wide frequency ratio overflows size_t)
    const double steps = std::ceil(2.0 / fmin / sine_h_) + 1;
    sine_max_steps_ = steps < 65536.0 ? static_cast<std::size_t>(steps) : std::size_t{1} << 16;
    if (spec_.sines.phases_rad.empty()) spec_.sines.phases_rad.assign(spec_.sines.amplitudes_um.size(), 0.0);
  }
  if (spec_.kind == TrajectoryKind::steps) {
    double t0 = 0;
    for (double h : spec_.steps.holds_s) {
      step_start_.push_back(t0);
      t0 += h;
    }
  }
  if (spec_.kind == TrajectoryKind::csv) {
    const auto& z = spec_.csv.z;
    const std::size_t n = z.size();
    csv_next_ext_.assign(n, n - 1);
    // Row j is a turning point where the motion reverses: the step leaving it is not
    // flat and has the opposite sign of the last non-flat step into it (a plateau
    // belongs to the run that ends in it, so the turning point is its last row).
    std::vector<bool> turning(n, false);
    int last = 0;
    for (std::size_t j = 0; j + 1 < n; ++j) {
      const double d = z[j + 1] - z[j];
      const int sgn = d > 0 ? 1 : (d < 0 ? -1 : 0);
      if (sgn != 0) {
        if (last != 0 && sgn != last) turning[j] = true;
        last = sgn;
      }
    }
    csv_turning_.assign(turning.begin(), turning.end());
    std::size_t next = n - 1;
    for (std::size_t i = n; i-- > 0;) {
      csv_next_ext_[i] = next;
      if (turning[i]) next = i;
    }
  }
  restart();
}

void Trajectory::restart() noexcept {
  rng_ = spec_.ramps.seed * 0x9E3779B97F4A7C15ull + 0x632BE59BD9B4E019ull;
  seg_t0_ = seg_t1_ = 0.0;
  seg_z0_ = seg_z1_ = spec_.ramps.z_min_um;
  ramp_rise_ = false;
  if (spec_.kind == TrajectoryKind::ramps) ramps_next_segment();
  sine_ext_t_ = -1.0;
  csv_i_ = 0;
}

Setpoint Trajectory::at(double t) noexcept {
  switch (spec_.kind) {
    case TrajectoryKind::triangle: return triangle_at(t);
    case TrajectoryKind::ramps: return ramps_at(t);
    case TrajectoryKind::sines: return sines_at(t);
    case TrajectoryKind::csv: return csv_at(t);
    case TrajectoryKind::steps: return steps_at(t);
    case TrajectoryKind::raster: return raster_at(t);
  }
  return {};
}

bool Trajectory::hold_at(double t, std::size_t& index, double& since) const noexcept {
  if (spec_.kind != TrajectoryKind::steps || step_start_.empty() || !(t >= 0)) return false;
  // the last hold whose start is <= t
  const auto it = std::upper_bound(step_start_.begin(), step_start_.end(), t);
  index = static_cast<std::size_t>(it - step_start_.begin()) - 1;
  since = t - step_start_[index];
  return true;
}

Setpoint Trajectory::steps_at(double t) const noexcept {
  Setpoint sp;
  std::size_t i = 0;
  double since = 0;
  if (!hold_at(t, i, since)) i = 0;
  const auto& lv = spec_.steps.levels_um;
  if (lv.empty()) return sp;
  sp.z_um = lv[i];
  // A plateau is its own turning point: the preview is this level until the hold ends.
  sp.next_extremum_um = lv[i];
  sp.next_extremum_t = i + 1 < lv.size() ? step_start_[i] + spec_.steps.holds_s[i] : (t > 0 ? t : 0.0);
  return sp;
}

Setpoint Trajectory::raster_at(double t) const noexcept {
  const RasterSpec& r = spec_.raster;
  if (r.axis == RasterAxis::fast) {
    return triangle_point({r.line_rate_hz, r.z_min_um, r.z_max_um, r.turnaround}, t);  // the line-rate triangle
  }
  const double n = static_cast<double>(r.lines);
  const double line_period = 1.0 / r.line_rate_hz, frame = 2.0 * n * line_period;
  const double u = t / frame - std::floor(t / frame);  // phase in the frame, [0, 1)
  const double h = r.z_max_um - r.z_min_um;
  Setpoint sp;
  if (r.slow == RasterSlow::ramp) {
    // a triangle over the frame: up over the first n lines, down over the next n
    const double d = u < 0.5 ? 2.0 * u : 2.0 - 2.0 * u;
    sp.z_um = r.z_min_um + d * h;
    sp.next_extremum_um = u < 0.5 ? r.z_max_um : r.z_min_um;
    sp.next_extremum_t = (std::floor(t / frame) + (u < 0.5 ? 0.5 : 1.0)) * frame;
    return sp;
  }
  // staircase: line k of the frame (0 .. 2n - 1) holds level k up, then 2n - 1 - k down
  const double k = std::min(std::floor(u * 2.0 * n), 2.0 * n - 1.0);
  const double level = k < n ? k : 2.0 * n - 1.0 - k;
  sp.z_um = r.z_min_um + level / (n - 1.0) * h;
  sp.next_extremum_um = sp.z_um;  // a staircase holds: each level is its own extremum
  sp.next_extremum_t = t;
  return sp;
}

Setpoint Trajectory::triangle_at(double t) const noexcept { return triangle_point(spec_.triangle, t); }

Setpoint Trajectory::triangle_point(const TriangleSpec& s, double t) noexcept {
  const double period = 1.0 / s.frequency_hz;
  const double cycles = std::floor(t / period);
  const double u = t / period - cycles;  // phase in [0, 1)
  const double h = s.z_max_um - s.z_min_um;
  Setpoint sp;
  // The preview is the next extremum at or after t: on a turning point, that one.
  constexpr double at = 1e-9;
  if (u < at || u > 1.0 - at) {
    const double c = u < at ? cycles : cycles + 1.0;
    sp.z_um = s.z_min_um;
    sp.next_extremum_um = s.z_min_um;
    sp.next_extremum_t = c * period;
  } else if (std::fabs(u - 0.5) < at) {
    sp.z_um = s.z_max_um;
    sp.next_extremum_um = s.z_max_um;
    sp.next_extremum_t = (cycles + 0.5) * period;
  } else if (u < 0.5) {
    sp.z_um = s.turnaround > 0 ? s.z_min_um + rounded_rise(u, s.turnaround, h) : s.z_min_um + 2.0 * u * h;
    sp.next_extremum_um = s.z_max_um;
    sp.next_extremum_t = (cycles + 0.5) * period;
  } else {
    sp.z_um = s.turnaround > 0 ? s.z_max_um - rounded_rise(u - 0.5, s.turnaround, h) : s.z_max_um - 2.0 * (u - 0.5) * h;
    sp.next_extremum_um = s.z_min_um;
    sp.next_extremum_t = (cycles + 1.0) * period;
  }
  return sp;
}

// The rise of a half-period with rounded turnarounds (TriangleSpec::turnaround = r > 0), d the
// phase into the half (period units, [0, 1/2)). The speed is V sin(pi d / (2b)) over the
// first b = r/4, V over the middle, and the mirror over the last b; one half travels h:
// V (1/2 - 2b + 4b/pi) = h. Position and velocity are continuous; r = 1 gives
// (h/2)(1 - cos(2 pi d)).
double Trajectory::rounded_rise(double d, double r, double h) noexcept {
  constexpr double kPi = 0.5 * kTwoPi;
  const double b = 0.25 * r;
  const double v = h / (0.5 - 2.0 * b + 4.0 * b / kPi);
  const double arc = v * 2.0 * b / kPi;  // the rise over one blend
  if (d < b) return arc * (1.0 - std::cos(kPi * d / (2.0 * b)));
  if (d > 0.5 - b) return h - arc * (1.0 - std::cos(kPi * (0.5 - d) / (2.0 * b)));
  return arc + v * (d - b);
}

double Trajectory::ramps_uniform() noexcept {  // splitmix64 -> [0, 1)
  std::uint64_t z = (rng_ += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  return static_cast<double>(z >> 11) * 0x1.0p-53;
}

void Trajectory::ramps_next_segment() noexcept {
  const RampsSpec& s = spec_.ramps;
  const double z0 = seg_z1_;
  // the next extremum lies at least min_swing away, on whichever side has room
  // (alternating direction when both do)
  const bool rising_room = s.z_max_um - z0 >= s.min_swing_um;
  bool rise = !ramp_rise_;  // alternate; turn back where there is no room
  if (rise && !rising_room) rise = false;
  if (!rise && !(z0 - s.z_min_um >= s.min_swing_um)) rise = true;
  ramp_rise_ = rise;
  const double lo = rise ? z0 + s.min_swing_um : s.z_min_um;
  const double hi = rise ? s.z_max_um : z0 - s.min_swing_um;
  const double z1 = lo + (hi - lo) * ramps_uniform();
  const double v = s.velocity_min_um_s + (s.velocity_max_um_s - s.velocity_min_um_s) * ramps_uniform();
  seg_t0_ = seg_t1_;
  seg_z0_ = z0;
  seg_z1_ = z1;
  seg_t1_ = seg_t0_ + std::fabs(z1 - z0) / v;
}

Setpoint Trajectory::ramps_at(double t) noexcept {
  if (t < seg_t0_) restart();
  // validate_sampling keeps this at one ramp per sample; the cap bounds the work whatever
  // the spec (a capped call lags behind t and catches up over the next samples)
  for (int n = 0; t > seg_t1_ && n < 1024; ++n) ramps_next_segment();  // on a turning point, it is the preview
  if (t > seg_t1_) t = seg_t1_;
  Setpoint sp;
  const double a = (t - seg_t0_) / (seg_t1_ - seg_t0_);
  sp.z_um = seg_z0_ + a * (seg_z1_ - seg_z0_);
  sp.next_extremum_um = seg_z1_;
  sp.next_extremum_t = seg_t1_;
  return sp;
}

double Trajectory::sines_value(double t) const noexcept {
  const SinesSpec& s = spec_.sines;
  double z = s.offset_um;
  for (std::size_t i = 0; i < s.amplitudes_um.size(); ++i)
    z += s.amplitudes_um[i] * std::sin(kTwoPi * s.frequencies_hz[i] * t + s.phases_rad[i]);
  return z;
}

double Trajectory::sines_slope(double t) const noexcept {
  const SinesSpec& s = spec_.sines;
  double d = 0;
  for (std::size_t i = 0; i < s.amplitudes_um.size(); ++i)
    d += s.amplitudes_um[i] * kTwoPi * s.frequencies_hz[i] * std::cos(kTwoPi * s.frequencies_hz[i] * t + s.phases_rad[i]);
  return d;
}

Setpoint Trajectory::sines_at(double t) noexcept {
  Setpoint sp;
  sp.z_um = sines_value(t);
  if (!(t < sine_ext_t_) || sine_ext_t_ - t > sine_h_ * static_cast<double>(sine_max_steps_)) {
    // search forward for the next sign change of the slope, then bisect
    double a = t, da = sines_slope(a);
    double found = t + sine_h_ * static_cast<double>(sine_max_steps_);
    for (std::size_t k = 1; k <= sine_max_steps_; ++k) {
      const double b = t + sine_h_ * static_cast<double>(k);
      const double db = sines_slope(b);
      if ((da > 0 && db <= 0) || (da < 0 && db >= 0)) {
        double lo = a, hi = b;
        for (int it = 0; it < 50; ++it) {
          const double mid = 0.5 * (lo + hi);
          const double dm = sines_slope(mid);
          if ((da > 0 && dm > 0) || (da < 0 && dm < 0)) lo = mid; else hi = mid;
        }
        found = 0.5 * (lo + hi);
        break;
      }
      a = b;
      da = db;
    }
    sine_ext_t_ = found > t ? found : t + sine_h_;
    sine_ext_z_ = sines_value(sine_ext_t_);
  }
  sp.next_extremum_t = sine_ext_t_;
  sp.next_extremum_um = sine_ext_z_;
  return sp;
}

Setpoint Trajectory::csv_at(double t) noexcept {
  const auto& ts = spec_.csv.t;
  const auto& zs = spec_.csv.z;
  const std::size_t n = ts.size();
  double offset = 0.0;
  double tt = t;
  if (spec_.csv.repeat) {
    const double period = ts[n - 1] - ts[0];
    const double cycles = std::floor((t - ts[0]) / period);
    if (cycles > 0) {
      offset = cycles * period;
      tt = t - offset;
    }
  }
  Setpoint sp;
  if (tt <= ts[0]) {
    csv_i_ = 0;
    sp.z_um = zs[0];
  } else if (tt >= ts[n - 1]) {
    csv_i_ = n - 2;
    sp.z_um = zs[n - 1];
  } else {
    if (tt < ts[csv_i_]) csv_i_ = 0;
    while (csv_i_ + 1 < n && ts[csv_i_ + 1] <= tt) ++csv_i_;
    const double a = (tt - ts[csv_i_]) / (ts[csv_i_ + 1] - ts[csv_i_]);
    sp.z_um = zs[csv_i_] + a * (zs[csv_i_ + 1] - zs[csv_i_]);
  }
  std::size_t e = csv_next_ext_[std::min(csv_i_, n - 1)];
  if (tt == ts[csv_i_] && csv_turning_[csv_i_]) e = csv_i_;  // on a turning point, it is the preview
  sp.next_extremum_um = zs[e];
  sp.next_extremum_t = ts[e] + offset;
  return sp;
}

double TrajectorySpec::period_s() const noexcept {
  switch (kind) {
    case TrajectoryKind::triangle: return triangle.frequency_hz > 0 ? 1.0 / triangle.frequency_hz : 0.0;
    case TrajectoryKind::sines: {
      if (sines.frequencies_hz.empty()) return 0.0;
      const double f_min = *std::min_element(sines.frequencies_hz.begin(), sines.frequencies_hz.end());
      if (!(f_min > 0)) return 0.0;
      // the smallest k / f_min at which every f_i completes a whole number of cycles
      for (int k = 1; k <= 1000; ++k) {
        const double t = k / f_min;
        bool whole = true;
        for (double f : sines.frequencies_hz) whole = whole && text::is_whole_number(f * t);
        if (whole) return t;
      }
      return 0.0;
    }
    case TrajectoryKind::csv:
      return csv.repeat && csv.t.size() >= 2 ? csv.t.back() - csv.t.front() : 0.0;
    case TrajectoryKind::raster: return raster.frame_period_s();
    default: return 0.0;
  }
}

}  // namespace pihyst::runtime
