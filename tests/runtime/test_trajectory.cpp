#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <stdexcept>

#include <pihyst/runtime/trajectory.hpp>

using namespace pihyst::runtime;
using namespace pihyst::driver;

namespace {

TEST(Trajectory, TriangleValuesAndPreview) {
  TrajectorySpec s;
  s.kind = TrajectoryKind::triangle;
  s.triangle = {8.0, 1.0, 15.0};
  Trajectory t(s);
  // period 0.125 s: 1 -> 15 in 62.5 ms, back by 125 ms
  EXPECT_NEAR(t.at(0.0).z_um, 1.0, 1e-12);
  EXPECT_NEAR(t.at(0.03125).z_um, 8.0, 1e-12);
  EXPECT_NEAR(t.at(0.0625).z_um, 15.0, 1e-9);
  EXPECT_NEAR(t.at(0.09375).z_um, 8.0, 1e-9);
  const Setpoint up = t.at(0.01);
  EXPECT_DOUBLE_EQ(up.next_extremum_um, 15.0);
  EXPECT_NEAR(up.next_extremum_t, 0.0625, 1e-12);
  const Setpoint down = t.at(0.2);  // second cycle, falling
  EXPECT_DOUBLE_EQ(down.next_extremum_um, 1.0);
  EXPECT_NEAR(down.next_extremum_t, 0.25, 1e-12);
}

// Rounded turnarounds. The expected values are numpy's (2,000,001-point trapezoid integral of
// the velocity's shape alone - quarter-sine up over r/4 of a period, flat, quarter-sine down -
// scaled so that a half-period travels z_max - z_min; no closed form used), interpolated at t:
// the integration and interpolation errors are below 1e-11 um, so 1e-8 um is the tolerance.
TEST(Trajectory, RoundedTriangleMatchesTheIntegratedVelocityProfile) {
  struct Row {
    double t, z;
  };
  struct Case {
    double r, peak_um_s;
    Row rows[9];
  };
  const Case cases[] = {
      {0.8,
       676.727520296,
       {{0.0013, 2.089511897}, {0.0042, 2.904050230}, {0.0110, 6.984908720}, {0.0125, 8.000000000}, {0.0249, 13.999468510},
        {0.0301, 12.689937227}, {0.0377, 7.864654496}, {0.0488, 2.076309733}, {0.0611, 7.052581472}}},
      {0.3,
       538.729044889,
       {{0.0013, 2.186019042}, {0.0042, 3.528548927}, {0.0110, 7.191906433}, {0.0125, 8.000000000}, {0.0249, 13.998871853},
        {0.0301, 11.986594932}, {0.0377, 7.892254191}, {0.0488, 2.159084559}, {0.0611, 7.245779337}}},
  };
  for (const Case& c : cases) {
    TrajectorySpec s;
    s.kind = TrajectoryKind::triangle;
    s.triangle = {20.0, 2.0, 14.0, c.r};
    Trajectory tr(s);
    for (const Row& row : c.rows) EXPECT_NEAR(tr.at(row.t).z_um, row.z, 1e-8) << "r " << c.r << " t " << row.t;
    // Position and velocity continuous: over two periods at 1 us steps the finite-difference
    // speed never exceeds numpy's peak and never jumps (the largest change of speed in one
    // step is the blend's acceleration V pi / (2 b T) x 1 us, below 2 um/s here; a sharp
    // reversal would jump by 2 V, > 1000 um/s).
    const double dt = 1e-6;
    double prev_z = tr.at(0.0).z_um, prev_v = 0.0, peak = 0.0, jump = 0.0;
    for (int i = 1; i <= 100000; ++i) {
      const double z = tr.at(i * dt).z_um;
      const double v = (z - prev_z) / dt;
      if (i > 1) jump = std::max(jump, std::fabs(v - prev_v));
      peak = std::max(peak, std::fabs(v));
      prev_z = z;
      prev_v = v;
    }
    EXPECT_LE(peak, c.peak_um_s * (1 + 1e-6)) << "r " << c.r;
    EXPECT_GE(peak, c.peak_um_s * (1 - 1e-6)) << "r " << c.r;  // the flat part is at the peak speed
    EXPECT_LT(jump, 2.0) << "r " << c.r;
    // the turning points and the preview are those of the sharp triangle
    EXPECT_DOUBLE_EQ(tr.at(0.025).z_um, 14.0);
    EXPECT_DOUBLE_EQ(tr.at(0.01).next_extremum_um, 14.0);
    EXPECT_NEAR(tr.at(0.01).next_extremum_t, 0.025, 1e-15);
    EXPECT_DOUBLE_EQ(tr.at(0.03).next_extremum_um, 2.0);
    EXPECT_NEAR(tr.at(0.03).next_extremum_t, 0.05, 1e-15);
  }
  // turnaround = 1: the sinusoid z_min + (h/2)(1 - cos 2 pi f t), exactly (rounding only)
  TrajectorySpec s;
  s.kind = TrajectoryKind::triangle;
  s.triangle = {20.0, 2.0, 14.0, 1.0};
  Trajectory sine(s);
  for (int i = 0; i < 2000; ++i) {
    const double t = i * 5.3e-5;
    EXPECT_NEAR(sine.at(t).z_um, 2.0 + 6.0 * (1.0 - std::cos(6.283185307179586 * 20.0 * t)), 1e-12) << t;
  }
}

TEST(Trajectory, RampsAreSeededBoundedAndPreviewTheirEnd) {
  TrajectorySpec s;
  s.kind = TrajectoryKind::ramps;
  s.ramps = {42, 2.0, 12.0, 50.0, 300.0, 1.0};
  Trajectory a(s), b(s);
  s.ramps.seed = 43;
  Trajectory c(s);
  const double dt = 1e-4;
  double prev = a.at(0).z_um;
  bool differs = false;
  int reversals = 0;
  double last_dir = 0;
  for (int i = 1; i < 20000; ++i) {
    const Setpoint p = a.at(i * dt);
    EXPECT_EQ(p.z_um, b.at(i * dt).z_um);
    differs = differs || p.z_um != c.at(i * dt).z_um;
    EXPECT_GE(p.z_um, 2.0 - 1e-12);
    EXPECT_LE(p.z_um, 12.0 + 1e-12);
    const double v = (p.z_um - prev) / dt;
    EXPECT_LE(std::fabs(v), 300.0 * (1 + 1e-9));  // a reversal sample is slower, never faster
    if (v != 0 && last_dir != 0 && (v > 0) != (last_dir > 0)) ++reversals;
    if (v != 0) last_dir = v;
    EXPECT_GE(p.next_extremum_t, i * dt);
    // the preview lies in the direction the set-point is moving now
    const double ahead = a.at(i * dt + 1e-7).z_um - p.z_um;
    if (ahead > 0) {
      EXPECT_GE(p.next_extremum_um, p.z_um);
    } else if (ahead < 0) {
      EXPECT_LE(p.next_extremum_um, p.z_um);
    }
    prev = p.z_um;
  }
  EXPECT_TRUE(differs);
  EXPECT_GE(reversals, 5);  // 2 s of 1-10 um ramps at 50-300 um/s
}

// Sum of sinusoids: the preview is a zero of the slope, and the value there.
TEST(Trajectory, SinesPreviewIsTheNextStationaryPoint) {
  TrajectorySpec s;
  s.kind = TrajectoryKind::sines;
  s.sines.offset_um = 7.0;
  s.sines.amplitudes_um = {4.0, 1.5, 0.5};
  s.sines.frequencies_hz = {5.0, 13.0, 31.0};
  s.sines.phases_rad = {0.0, 1.0, 2.0};
  Trajectory t(s);
  const double two_pi = 6.283185307179586;
  auto z = [&](double x) {
    return 7.0 + 4.0 * std::sin(two_pi * 5 * x) + 1.5 * std::sin(two_pi * 13 * x + 1) + 0.5 * std::sin(two_pi * 31 * x + 2);
  };
  auto dz = [&](double x) {
    return 4.0 * two_pi * 5 * std::cos(two_pi * 5 * x) + 1.5 * two_pi * 13 * std::cos(two_pi * 13 * x + 1) +
           0.5 * two_pi * 31 * std::cos(two_pi * 31 * x + 2);
  };
  for (int i = 0; i < 5000; ++i) {
    const double x = i * 1e-4;
    const Setpoint p = t.at(x);
    EXPECT_NEAR(p.z_um, z(x), 1e-12);
    EXPECT_GT(p.next_extremum_t, x);
    EXPECT_NEAR(dz(p.next_extremum_t), 0.0, 1e-6);
    EXPECT_NEAR(p.next_extremum_um, z(p.next_extremum_t), 1e-12);
    // no stationary point between now and the preview (scan at 10 us)
    for (double y = x + 1e-5; y < p.next_extremum_t - 1e-5; y += 1e-5)
      if ((dz(y) > 0) != (dz(x + 1e-9) > 0)) {
        ADD_FAILURE() << "slope changes sign at " << y << " before the preview " << p.next_extremum_t;
        return;
      }
  }
}

TEST(Trajectory, CsvInterpolatesHoldsAndRepeats) {
  TrajectorySpec s;
  s.kind = TrajectoryKind::csv;
  s.csv.file = "inline";
  s.csv.t = {0.0, 0.1, 0.2, 0.3, 0.4};
  s.csv.z = {1.0, 5.0, 3.0, 3.0, 6.0};
  Trajectory hold(s);
  EXPECT_NEAR(hold.at(0.05).z_um, 3.0, 1e-12);
  const Setpoint p = hold.at(0.05);
  EXPECT_DOUBLE_EQ(p.next_extremum_um, 5.0);
  EXPECT_DOUBLE_EQ(p.next_extremum_t, 0.1);
  EXPECT_DOUBLE_EQ(hold.at(0.15).next_extremum_um, 3.0);  // falling to the plateau's end
  EXPECT_NEAR(hold.at(0.35).z_um, 4.5, 1e-12);
  EXPECT_DOUBLE_EQ(hold.at(1.0).z_um, 6.0);  // held
  s.csv.repeat = true;
  Trajectory rep(s);
  EXPECT_NEAR(rep.at(0.45).z_um, 3.0, 1e-9);  // period 0.4: 0.45 -> 0.05
}

TEST(Trajectory, CsvFileIsRead) {
  const std::string path = ::testing::TempDir() + "/traj_ok_" + std::to_string(::getpid()) + ".csv";
  {
    std::ofstream f(path);
    f << "t,z\n0,1\n0.5,2\n1,1.5\n";
  }
  CsvSpec c;
  c.file = path;
  load_csv_trajectory(c);
  ASSERT_EQ(c.t.size(), 3u);
  EXPECT_DOUBLE_EQ(c.z[1], 2.0);
}

TEST(Trajectory, BadSpecsNameTheField) {
  struct Case {
    void (*mutate)(TrajectorySpec&);
    const char* message;
  };
  const Case cases[] = {
      {[](TrajectorySpec& s) { s.triangle.frequency_hz = 0; }, "trajectory.frequency_hz = 0: must be a number in [1e-06, 50000] Hz"},
      {[](TrajectorySpec& s) { s.triangle.z_max_um = -1; }, "trajectory.z_max_um = -1: must be > z_min_um"},
      {[](TrajectorySpec& s) { s.triangle.turnaround = -0.1; },
       "trajectory.turnaround = -0.1: must be a finite number in [0, 1] (the fraction of each half-period spent turning around)"},
      {[](TrajectorySpec& s) { s.triangle.turnaround = 1.5; },
       "trajectory.turnaround = 1.5: must be a finite number in [0, 1] (the fraction of each half-period spent turning around)"},
      {[](TrajectorySpec& s) { s.triangle.turnaround = std::nan(""); },
       "trajectory.turnaround = nan: must be a finite number in [0, 1] (the fraction of each half-period spent turning around)"},
      {[](TrajectorySpec& s) {
         s.kind = TrajectoryKind::ramps;
         s.ramps.velocity_max_um_s = 10;
       },
       "trajectory.velocity_max_um_s = 10: must be >= velocity_min_um_s"},
      {[](TrajectorySpec& s) {
         s.kind = TrajectoryKind::sines;
         s.sines.amplitudes_um = {1, 2};
         s.sines.frequencies_hz = {1};
       },
       "trajectory.frequencies_hz: has 1 elements, expected 2 (one per amplitude)"},
      {[](TrajectorySpec& s) {
         s.kind = TrajectoryKind::sines;
         s.sines.amplitudes_um = {1};
         s.sines.frequencies_hz = {-3};
       },
       "trajectory.frequencies_hz[0] = -3: must be a number in [1e-06, 50000] Hz"},
  };
  for (const Case& k : cases) {
    TrajectorySpec s;
    s.triangle = {8, 0, 10};
    k.mutate(s);
    try {
      s.validate();
      ADD_FAILURE() << "accepted: " << k.message;
    } catch (const ConfigError& e) {
      EXPECT_EQ(std::string(e.what()), k.message);
    }
  }
}

TEST(Trajectory, StepsHoldEachLevelThenTheLast) {
  TrajectorySpec s;
  s.kind = TrajectoryKind::steps;
  s.steps.levels_um = {0.0, 10.0, 4.0};
  s.steps.holds_s = {1.0, 10.0, 0.5};
  Trajectory t(s);
  EXPECT_EQ(t.at(0.0).z_um, 0.0);
  EXPECT_EQ(t.at(0.999).z_um, 0.0);
  EXPECT_EQ(t.at(1.0).z_um, 10.0);
  EXPECT_EQ(t.at(10.999).z_um, 10.0);
  EXPECT_EQ(t.at(11.0).z_um, 4.0);
  EXPECT_EQ(t.at(100.0).z_um, 4.0);  // the last level is held
  // a plateau is its own turning point, until its hold ends
  const Setpoint mid = t.at(5.0);
  EXPECT_EQ(mid.next_extremum_um, 10.0);
  EXPECT_DOUBLE_EQ(mid.next_extremum_t, 11.0);
  std::size_t i = 9;
  double since = -1;
  ASSERT_TRUE(t.hold_at(3.5, i, since));
  EXPECT_EQ(i, 1u);
  EXPECT_DOUBLE_EQ(since, 2.5);
  ASSERT_TRUE(t.hold_at(20.0, i, since));
  EXPECT_EQ(i, 2u);
  EXPECT_FALSE(t.hold_at(-1.0, i, since));
  double lo = 0, hi = 0;
  s.z_range(lo, hi);
  EXPECT_EQ(lo, 0.0);
  EXPECT_EQ(hi, 10.0);
  TrajectorySpec tri;
  EXPECT_FALSE(Trajectory(tri).hold_at(0.5, i, since));  // not a step trajectory
}

TEST(Trajectory, StepsRefuseBadLevelsAndHoldsNamingTheField) {
  struct Row {
    std::vector<double> levels, holds;
    const char* field;
    const char* value;
  };
  const Row rows[] = {
      {{}, {}, "trajectory.levels_um", ""},
      {{1.0, 2.0}, {1.0}, "trajectory.holds_s", ""},
      {{1.0, NAN}, {1.0, 1.0}, "trajectory.levels_um[1]", "nan"},
      {{1.0, 2e6}, {1.0, 1.0}, "trajectory.levels_um[1]", "2000000"},
      {{1.0, 2.0}, {0.0, 1.0}, "trajectory.holds_s[0]", "0"},
      {{1.0, 2.0}, {1.0, -3.0}, "trajectory.holds_s[1]", "-3"},
      {{1.0, 2.0}, {1.0, INFINITY}, "trajectory.holds_s[1]", "inf"},
      {std::vector<double>(65, 1.0), std::vector<double>(65, 1.0), "trajectory.levels_um", ""},
  };
  for (const Row& r : rows) {
    TrajectorySpec s;
    s.kind = TrajectoryKind::steps;
    s.steps.levels_um = r.levels;
    s.steps.holds_s = r.holds;
    try {
      s.validate();
      ADD_FAILURE() << r.field;
    } catch (const ConfigError& e) {
      EXPECT_EQ(std::string(e.what()).rfind(std::string(r.field) + (*r.value ? " = " + std::string(r.value) : ""), 0), 0u)
          << e.what();
    }
  }
  TrajectorySpec s;
  s.kind = TrajectoryKind::steps;
  s.steps.levels_um = {1.0, 2.0};
  s.steps.holds_s = {1.0, 5e-5};  // shorter than a 10 kHz period
  EXPECT_NO_THROW(s.validate());
  EXPECT_THROW(s.validate_sampling(1e4), ConfigError);
  EXPECT_NO_THROW(s.validate_sampling(1e5));
}

}  // namespace

// The raster (RasterSpec): references written out here. Fast axis, sharp turnarounds: the
// triangle at the line rate, z_min + 2 u h rising over the first half-line. Slow axis: the
// staircase holds level k = 0..L-1 on line k and L-1..0 on lines L..2L-1 of each frame
// (levels evenly spaced over [z_min, z_max]); the ramp is the frame's triangle.
TEST(Trajectory, RasterFastTriangleSlowStaircaseAndRamp) {
  TrajectorySpec f;
  f.kind = TrajectoryKind::raster;
  f.raster.axis = RasterAxis::fast;
  f.raster.line_rate_hz = 10.0;
  f.raster.lines = 4;
  f.raster.z_min_um = 1.0;
  f.raster.z_max_um = 13.0;
  f.raster.turnaround = 0.0;
  TrajectorySpec s = f;
  s.raster.axis = RasterAxis::slow;
  TrajectorySpec r = s;
  r.raster.slow = RasterSlow::ramp;
  Trajectory tf(f), ts(s), tr(r);
  const double h = 12.0, line = 0.1, frame = 8 * line;
  EXPECT_DOUBLE_EQ(f.period_s(), frame);  // both axes repeat per frame
  EXPECT_DOUBLE_EQ(s.period_s(), frame);
  for (int i = 0; i < 160; ++i) {
    const double t = 0.0123 + i * 0.01;  // off the line boundaries
    const double u = std::fmod(t, line) / line;
    const double fast = u < 0.5 ? 1.0 + 2 * u * h : 13.0 - 2 * (u - 0.5) * h;
    EXPECT_NEAR(tf.at(t).z_um, fast, 1e-9) << t;
    const int k = static_cast<int>(std::floor(std::fmod(t, frame) / line));  // line of the frame
    const int level = k < 4 ? k : 7 - k;
    EXPECT_NEAR(ts.at(t).z_um, 1.0 + level * h / 3.0, 1e-12) << t;
    const double v = std::fmod(t, frame) / frame;
    EXPECT_NEAR(tr.at(t).z_um, v < 0.5 ? 1.0 + 2 * v * h : 13.0 - 2 * (v - 0.5) * h, 1e-9) << t;
  }
  // bad values name the field
  TrajectorySpec bad = s;
  bad.raster.lines = 1;
  try {
    bad.validate();
    ADD_FAILURE() << "lines = 1 accepted";
  } catch (const pihyst::driver::ConfigError& e) {
    EXPECT_EQ(e.field(), "trajectory.lines");
  }
  bad = s;
  bad.raster.line_rate_hz = 6000.0;
  EXPECT_THROW(bad.validate_sampling(10000.0), pihyst::driver::ConfigError);
}
