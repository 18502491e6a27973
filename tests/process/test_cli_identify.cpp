// pihyst identify, run as a user would: real files, real process, JSON parsed; the
// model it writes is then used by pihyst plan (the done-criterion).
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli_fixture.hpp"
#include <pihyst/paper.hpp>
#include <pihyst/compensator.hpp>
#include <pihyst/io/model_file.hpp>
#include "test_support.hpp"

namespace {

using pihyst::test::exists;
using pihyst::test::slurp;
using Result = pihyst::test::CliResult;

using pihyst::test::legs;

class CliIdentify : public pihyst::test::CliFixture {
 protected:
  // t,x CSV at 10 kHz.
  std::string input_csv(const std::string& name, const std::vector<double>& x) const {
    std::string s = "t,x\n";
    char buf[80];
    for (std::size_t i = 0; i < x.size(); ++i) {
      std::snprintf(buf, sizeof buf, "%.6f,%.17g\n", static_cast<double>(i) * 1e-4, x[i]);
      s += buf;
    }
    return write(name, s);
  }
  static std::string plant() { return PIHYST_SOURCE_DIR "/configs/models/tan2009-sec3d.toml"; }
  static std::string triangle() { return PIHYST_SOURCE_DIR "/configs/trajectories/triangle-0-10V.csv"; }

};

// The done-criterion: a simulated record of the Section III-D plant (triangles, then
// varying amplitudes; 1e-3 V per sample, > 1e5 samples) -> identify -> plan the
// plant's own major loop with the identified model.
TEST_F(CliIdentify, IdentifiedModelIsUsedByPlan) {
  const std::string in = input_csv("in.csv", legs({10, 0, 10, 0, 7, 2, 9, 1, 5, 3, 8, 0, 10, 4, 6, 0}, 1e-3));
  ASSERT_EQ(run("simulate --model " + plant() + " --input " + in + " --out " + path("rec.csv")).code, 0);
  // The plant's layout, its inverse dead-zone thresholds d' = eq (9) of d = [0, 8, 12]
  // (0.48538 * 8 and 0.48538 * 12 - 0.02548 * 4), and its ws_0 as the normalisation.
  const Result r = run("identify --data " + path("rec.csv") +
                       " --thresholds 0 0.05 0.1 0.2 0.4 0.8 1.2 1.6 2.4 3.2 4 5 --dz-thresholds 0 3.88304 5.72264"
                       " --dead-zone-weight 0.48538 --method ls --out " + path("fit.toml") + " --report " +
                       path("fit.png"));
  ASSERT_EQ(r.code, 0) << r.err;
  // (the plant's first weight is negative: the one line on stderr is the warning that says so)
  EXPECT_EQ(r.err.find("identify ["), std::string::npos) << "no progress bar when stderr is not a terminal: " << r.err;
  EXPECT_NE(r.err.find("warning: the fitted play weights are ill-conditioned (sign pattern -+"), std::string::npos) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_GT(j.at("samples").get<int>(), 100000);
  EXPECT_LE(j.at("rms_error").get<double>(), 1e-9);
  EXPECT_LE(j.at("max_error").get<double>(), 1e-9);
  EXPECT_FALSE(j.at("well_conditioned").get<bool>());
  EXPECT_EQ(j.at("method").get<std::string>(), "ls");
  for (std::size_t k = 0; k < 12; ++k)
    EXPECT_NEAR(j.at("play_weights")[k].get<double>(), pihyst::paper::sec3d_weights[k],
                1e-6 * std::fabs(pihyst::paper::sec3d_weights[k]))
        << k;
  EXPECT_EQ(slurp(path("fit.png")).substr(1, 3), "PNG");

  ASSERT_EQ(run("simulate --model " + plant() + " --input " + triangle() + " --out " + path("loop.csv")).code, 0);
  const std::string traj = trajectory_from(path("loop.csv"), "traj.csv");
  const Result p = run("plan --model " + path("fit.toml") + " --trajectory " + traj + " --method singularity-free --out " +
                       path("plan.csv"));
  ASSERT_EQ(p.code, 0) << p.err;
  const auto pj = nlohmann::json::parse(p.out);
  EXPECT_LE(pj.at("rms_error").get<double>(), 1e-9);
  EXPECT_LE(pj.at("max_error").get<double>(), 1e-9);
}

// On a terminal (a pseudo-terminal from script(1)) a fit over 1e5 samples shows a
// progress bar on stderr; the non-terminal case (quiet) is checked above.
TEST_F(CliIdentify, ProgressBarOnATerminal) {
  if (!exists("/usr/bin/script")) GTEST_SKIP() << "script(1) (bsdutils) is not installed";
  const std::string in = input_csv("in.csv", legs({10, 0, 10, 0, 7, 2, 9, 1, 5, 3, 8, 0, 10, 4, 6, 0}, 1e-3));
  ASSERT_EQ(run("simulate --model " + plant() + " --input " + in + " --out " + path("rec.csv")).code, 0);
  const std::string cmd = "/usr/bin/script -qec \"" + std::string(PIHYST_CLI) + " identify --data " + path("rec.csv") +
                          " --out " + path("fit.toml") + " >/dev/null\" /dev/null >'" + path("tty") + "' 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << slurp(path("tty"));
  const std::string tty = slurp(path("tty"));
  EXPECT_NE(tty.find("identify ["), std::string::npos) << tty;
  EXPECT_NE(tty.find("100%"), std::string::npos) << tty;
  EXPECT_TRUE(exists(path("fit.toml")));
}

// Default layout with the constrained fit: an invertible model the classical inverse
// plans with, exactly on the model's own output.
TEST_F(CliIdentify, ConstrainedFitPlansWithTheClassicalInverse) {
  const std::string in = input_csv("in.csv", legs({10, 0, 10, 0, 7, 2, 9, 1, 5, 3, 8, 0}, 2e-3));
  ASSERT_EQ(run("simulate --model " + plant() + " --input " + in + " --out " + path("rec.csv")).code, 0);
  const Result r = run("identify --data " + path("rec.csv") + " --plays 12 --dead-zones 3 --method constrained --out " +
                       path("fit.toml"));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j.at("well_conditioned").get<bool>());
  EXPECT_EQ(j.at("method").get<std::string>(), "constrained");
  EXPECT_LT(j.at("rms_error").get<double>(), 0.08);  // the interferometer's resolution
  ASSERT_EQ(run("simulate --model " + path("fit.toml") + " --input " + triangle() + " --out " + path("own.csv")).code, 0);
  const Result p = run("plan --model " + path("fit.toml") + " --trajectory " + trajectory_from(path("own.csv"), "t.csv") +
                       " --method classical --out " + path("plan.csv"));
  ASSERT_EQ(p.code, 0) << p.err;
  EXPECT_LE(nlohmann::json::parse(p.out).at("max_error").get<double>(), 1e-9);
}

// Three records at different velocities from a plant with a known affine law; the
// written model carries the slopes and loads back into plan.
TEST_F(CliIdentify, RateFitWritesTheLaw) {
  std::vector<double> alpha{1.0, 0.5, 0.3, 0.2}, beta{-0.002, 0.001, 0.0005, 0.0};
  const std::vector<double> r{0, 1, 2, 4};
  const std::vector<double> d{0}, ws{1};
  std::string args = "identify --method rate --rate-signal input --thresholds 0 1 2 4 --dead-zones 1";
  for (double v : {20.0, 50.0, 100.0}) {  // V/s at 10 kHz
    pihyst::RateModelParams<double> p;
    p.model.play_thresholds = r;
    p.model.play_weights = alpha;
    p.model.dz_thresholds = d;
    p.model.dz_weights = ws;
    p.rate_slopes = beta;
    pihyst::RateDependentPiModel<double> g;
    ASSERT_FALSE(g.configure(p));
    const auto x = legs({10, 0, 10, 0, 6, 2, 8, 0}, v * 1e-4);
    std::string s = "t,x,z\n";
    char buf[96];
    for (std::size_t i = 0; i < x.size(); ++i) {
      std::snprintf(buf, sizeof buf, "%.6f,%.17g,%.17g\n", static_cast<double>(i) * 1e-4, x[i], g.step(x[i], v));
      s += buf;
    }
    args += " --data " + write("rec" + std::to_string(static_cast<int>(v)) + ".csv", s);
  }
  const Result res = run(args + " --out " + path("rate.toml"));
  ASSERT_EQ(res.code, 0) << res.err;
  const auto j = nlohmann::json::parse(res.out);
  for (std::size_t k = 0; k < 4; ++k) {
    EXPECT_NEAR(j.at("play_weights")[k].get<double>(), alpha[k], 1e-6 * std::fabs(alpha[k])) << k;
    EXPECT_NEAR(j.at("rate_slopes")[k].get<double>(), beta[k], 1e-9) << k;
  }
  const std::string model = slurp(path("rate.toml"));
  EXPECT_NE(model.find("rate_slopes = ["), std::string::npos) << model;
  const std::string rate_head = "[rate]\nsource = \"input\"\nsample_period = ";
  const auto at = model.find(rate_head);
  ASSERT_NE(at, std::string::npos) << model;
  EXPECT_NEAR(std::strtod(model.c_str() + at + rate_head.size(), nullptr), 1e-4, 1e-12);  // the records' period
  // simulate runs the law: the 100 V/s record's input through the written model gives
  // its output (the rate estimated from the input at the records' sample period)
  {
    std::istringstream rec(slurp(path("rec100.csv")));
    std::string line, in = "t,x\n";
    std::vector<double> z_rec;
    std::getline(rec, line);
    while (std::getline(rec, line)) {
      const auto c1 = line.find(','), c2 = line.rfind(',');
      in += line.substr(0, c2) + "\n";
      z_rec.push_back(std::strtod(line.c_str() + c2 + 1, nullptr));
      (void)c1;
    }
    ASSERT_EQ(run("simulate --model " + path("rate.toml") + " --input " + write("in100.csv", in) + " --out " +
                  path("sim100.csv"))
                  .code,
              0);
    std::istringstream sim(slurp(path("sim100.csv")));
    std::getline(sim, line);
    double worst = 0;
    for (std::size_t i = 0; std::getline(sim, line); ++i)
      worst = std::max(worst, std::fabs(std::strtod(line.c_str() + line.rfind(',') + 1, nullptr) - z_rec.at(i)));
    EXPECT_LE(worst, 1e-6) << "simulate must use the rate law";
  }
  // a slow ramp of the desired displacement, planned with the rate-dependent model
  const Result p = run("plan --model " + path("rate.toml") + " --trajectory " +
                       write("ramp.csv", "t,z\n0,0\n0.0001,0.0005\n0.0002,0.001\n0.0003,0.0015\n0.0004,0.002\n") +
                       " --method classical --out " + path("plan.csv"));
  ASSERT_EQ(p.code, 0) << p.err;
  EXPECT_LE(nlohmann::json::parse(p.out).at("max_error").get<double>(), 1e-9);
}

// identify --dynamics (math.md §7.4): records of a static PI model (computed here) through a
// 400 Hz, zeta 0.05 resonance (its closed-form step response, the input held each period)
// and two samples of delay, with 0.02 um noise: the JSON's dynamics finds them. A record too
// slow to excite the resonance is refused (exit 2) with the reason, and nothing is written.
TEST_F(CliIdentify, DynamicsFitFindsTheResonanceAndRefusesSlowRecords) {
  const double T = 1e-4, w = 2 * 3.14159265358979323846 * 400.0, zeta = 0.05;
  const double wd = w * std::sqrt(1 - zeta * zeta), sg = zeta * w;
  auto record = [&](const std::vector<double>& x, unsigned seed) {
    pihyst::ModelParams<double> m;
    const std::vector<double> r{0, 1, 2, 4}, wts{1.0, 0.5, 0.3, 0.2}, d{0}, ws{1};
    m.play_thresholds = r;
    m.play_weights = wts;
    m.dz_thresholds = d;
    m.dz_weights = ws;
    pihyst::PiModel<double> g;
    EXPECT_FALSE(g.configure(m));
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> noise(0, 0.02);
    std::vector<double> y;
    double e = 0, de = 0, prev = 0;
    bool first = true;
    for (double xi : x) {
      const double s0 = g.step(xi);
      if (first) prev = s0, first = false;
      e = prev - s0;  // the free response of e over one period (closed form, underdamped)
      const double c = std::cos(wd * T), sn = std::sin(wd * T), ex = std::exp(-sg * T);
      const double e1 = ex * (e * (c + sg / wd * sn) + de / wd * sn);
      de = ex * (-e * w * w / wd * sn + de * (c - sg / wd * sn));
      prev = s0 + e1;
      y.push_back(prev);
    }
    std::string out = "t,x,z\n";
    char buf[96];
    for (std::size_t i = 0; i < x.size(); ++i) {
      std::snprintf(buf, sizeof buf, "%.6f,%.17g,%.17g\n", static_cast<double>(i) * T, x[i],
                    (i >= 2 ? y[i - 2] : y[0]) + noise(rng));
      out += buf;
    }
    return out;
  };
  std::vector<double> steps{0.0};
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> level(1.0, 9.0);
  for (int k = 0; k < 60; ++k) steps.insert(steps.end(), 200, level(rng));
  const Result res = run("identify --dynamics --thresholds 0 1 2 4 --dead-zones 1 --data " +
                         write("steps.csv", record(steps, 1)) + " --out " + path("dyn.toml"));
  ASSERT_EQ(res.code, 0) << res.err;
  const auto j = nlohmann::json::parse(res.out);
  ASSERT_TRUE(j.contains("dynamics")) << res.out;
  const auto& d = j["dynamics"];
  EXPECT_NEAR(d["natural_frequency_hz"].get<double>(), 400.0, 8.0) << d.dump();
  EXPECT_NEAR(d["damping_ratio"].get<double>(), 0.05, 0.01) << d.dump();
  EXPECT_EQ(d["delay_samples"].get<int>(), 2) << d.dump();
  EXPECT_NEAR(d["sample_period_s"].get<double>(), T, 1e-12);
  // a 2 Hz sine: too slow
  std::vector<double> slow;
  for (int k = 0; k < 10000; ++k) slow.push_back(5.0 - 4.0 * std::cos(2 * 3.14159265358979323846 * 2.0 * k * T));
  const Result bad = run("identify --dynamics --thresholds 0 1 2 4 --dead-zones 1 --data " +
                         write("slow.csv", record(slow, 2)) + " --out " + path("slow.toml"));
  EXPECT_EQ(bad.code, 2) << bad.err;
  EXPECT_NE(bad.err.find("too slow to excite the resonance"), std::string::npos) << bad.err;
  EXPECT_FALSE(exists(path("slow.toml")));
}

// Bad data: exit 2, a message naming the file, line and value, and no model file.
TEST_F(CliIdentify, BadDataIsRefusedAndWritesNothing) {
  std::string few = "t,x,z\n";
  for (int i = 0; i < 10; ++i) few += std::to_string(i) + "," + std::to_string(i) + "," + std::to_string(i) + "\n";
  std::string low = "t,x,z\n";
  for (int i = 0; i <= 2000; ++i) {
    const double x = i <= 1000 ? i * 1e-3 : (2000 - i) * 1e-3;  // never above 1 V
    low += std::to_string(i * 1e-4) + "," + std::to_string(x) + "," + std::to_string(1.5 * x) + "\n";
  }
  struct Case {
    std::string file, expect;
  };
  const Case cases[] = {
      {write("empty.csv", ""), "empty.csv: empty file"},
      {write("nocol.csv", "t,x\n0,0\n1,1\n"), "nocol.csv line 1: header must have the columns t,x,z"},
      {write("text.csv", "t,x,z\n0,0,0\n1,1,one\n"), "text.csv line 3, column z: 'one' is not a number"},
      {write("nan.csv", "t,x,z\n0,0,0\n1,nan,1\n"), "nan.csv line 3, column x: nan is not a finite number"},
      {write("time.csv", "t,x,z\n0,0,0\n1,1,1\n0.5,2,2\n"), "time.csv line 4, column t: 0.5 is not after the previous"},
      {write("ragged.csv", "t,x,z\n0,0,0\n1,1\n"), "ragged.csv line 3: 2 fields, expected 3"},
      {write("range.csv", "t,x,z\n0,0,0\n1,11,1\n"), "range.csv line 3, column x: 11 V is outside the input range"},
      {write("few.csv", few), "too few samples: 10 for 14 parameters"},
      {write("low.csv", low), "rank-deficient excitation: the regressor of play weight"},
  };
  for (const auto& c : cases) {
    // (the range given: a record's x outside it, or plays above its x that never move)
    const Result r = run("identify --data " + c.file + " --plays 12 --dead-zones 3 --input-min 0 --input-max 10 --out " +
                         path("m.toml"));
    EXPECT_EQ(r.code, 2) << c.expect << "\n" << r.err;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << "expected: " << c.expect << "\n got: " << r.err;
    EXPECT_FALSE(exists(path("m.toml"))) << c.expect;
    EXPECT_FALSE(exists(path("m.toml.tmp"))) << c.expect;
    EXPECT_TRUE(r.out.empty()) << r.out;
  }
}

// Records of two coupled axes, t,x0,x1,z0,z1: each axis the Section III-D plant (its own
// input), z = K g with K = [[1, 0.03], [-0.02, 1]] computed here. The fit has the plant's
// own structure, so it is exact: each axis's weights are the plant's, K is recovered
// (diag(K) = 1, math.md §9.6) to 1e-6, and its condition number is the 2 x 2 closed form's.
TEST_F(CliIdentify, CoupledRecordsGiveEachAxisAndTheCoupling) {
  std::vector<double> x0 = legs({10, 0, 10, 0, 7, 2, 9, 1, 5, 3, 8, 0, 10, 4, 6, 0}, 1e-3);
  std::vector<double> x1 = legs({6, 1, 10, 3, 8, 0, 10, 2, 9, 0, 4, 10, 1, 7, 0}, 1.3e-3);
  const std::size_t n = std::min(x0.size(), x1.size());
  x0.resize(n);
  x1.resize(n);
  const pihyst::ModelParams<double> plant = pihyst::paper::sec3d_model();
  const std::vector<double> g0 = pihyst::test::plant_output(plant, x0), g1 = pihyst::test::plant_output(plant, x1);
  const double k01 = 0.03, k10 = -0.02;
  std::string csv = "t,x0,x1,z0,z1\n";
  char buf[160];
  for (std::size_t i = 0; i < n; ++i) {
    std::snprintf(buf, sizeof buf, "%.6f,%.17g,%.17g,%.17g,%.17g\n", static_cast<double>(i) * 1e-4, x0[i], x1[i],
                  g0[i] + k01 * g1[i], k10 * g0[i] + g1[i]);
    csv += buf;
  }
  write("xy.csv", csv);
  const Result r = run("identify --data " + path("xy.csv") +
                       " --thresholds 0 0.05 0.1 0.2 0.4 0.8 1.2 1.6 2.4 3.2 4 5 --dz-thresholds 0 3.88304 5.72264"
                       " --dead-zone-weight 0.48538 --method ls --z-offset 0 --out " + path("xy.toml"));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j.at("axes_count").get<int>(), 2);
  const auto& k = j.at("coupling_matrix");
  EXPECT_EQ(k[0][0].get<double>(), 1.0);
  EXPECT_EQ(k[1][1].get<double>(), 1.0);
  EXPECT_NEAR(k[0][1].get<double>(), k01, 1e-6);
  EXPECT_NEAR(k[1][0].get<double>(), k10, 1e-6);
  // κ of [[1, a], [b, 1]]: the singular values from the eigenvalues of KᵀK (closed form)
  const double t = 2 + k01 * k01 + k10 * k10, d = 1 - k01 * k10;
  const double l1 = t / 2 + std::sqrt(t * t / 4 - d * d), l2 = t / 2 - std::sqrt(t * t / 4 - d * d);
  EXPECT_NEAR(j.at("coupling_condition_number").get<double>(), std::sqrt(l1 / l2), 1e-6);
  for (int a = 0; a < 2; ++a) {
    const auto& ax = j.at("axes")[a];
    EXPECT_EQ(ax.at("axis").get<int>(), a);
    EXPECT_LE(ax.at("rms_error").get<double>(), 1e-6) << a;  // the coupled model on z_a
    EXPECT_LE(ax.at("max_error").get<double>(), 1e-5) << a;
    for (std::size_t w = 0; w < 12; ++w)
      EXPECT_NEAR(ax.at("play_weights")[w].get<double>(), pihyst::paper::sec3d_weights[w],
                  1e-5 * std::fabs(pihyst::paper::sec3d_weights[w]) + 1e-9)
          << a << " " << w;
  }
  // the coupled model file: [coupling] and one [[axis]] per axis naming its model file
  const std::string text = slurp(path("xy.toml"));
  EXPECT_NE(text.find("[coupling]"), std::string::npos) << text;
  EXPECT_NE(text.find("[[axis]]\nname = \"axis0\""), std::string::npos) << text;
  EXPECT_NE(text.find("file = \"xy.axis1.toml\""), std::string::npos) << text;
  const auto m1 = pihyst::io::load_model_file(path("xy.axis1.toml"));
  EXPECT_NEAR(m1.play_weights[0], pihyst::paper::sec3d_weights[0], 1e-5 * std::fabs(pihyst::paper::sec3d_weights[0]));
}

// A record of many axes with an axis that never moves (K's column unidentifiable), or a
// column missing for an axis: refused naming it, nothing written.
TEST_F(CliIdentify, CoupledRecordsRefuseAStillAxisAndAMissingColumn) {
  std::string still = "t,x0,x1,z0,z1\n", missing = "t,x0,x1,z0\n";
  for (int i = 0; i <= 4000; ++i) {
    const double x = i <= 2000 ? i * 5e-3 : (4000 - i) * 5e-3;
    still += std::to_string(i * 1e-4) + "," + std::to_string(x) + ",2.5," + std::to_string(1.5 * x) + "," +
             std::to_string(0.03 * 1.5 * x + 3) + "\n";
    missing += std::to_string(i * 1e-4) + "," + std::to_string(x) + "," + std::to_string(x) + "," + std::to_string(x) + "\n";
  }
  struct Case {
    std::string file, expect;
  };
  const Case cases[] = {
      {write("still.csv", still), "axis 1 (column x1) never moves (every x1 = 2.5 V)"},
      {write("missing.csv", missing), "missing.csv: missing column z1 (axis 1's reading, um)"},
  };
  for (const auto& c : cases) {
    const Result r = run("identify --data " + c.file + " --out " + path("m.toml"));
    EXPECT_EQ(r.code, 2) << c.expect << "\n" << r.err;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << "expected: " << c.expect << "\n got: " << r.err;
    EXPECT_FALSE(exists(path("m.toml"))) << c.expect;
    EXPECT_FALSE(exists(path("m.axis0.toml"))) << c.expect;
    EXPECT_TRUE(r.out.empty()) << r.out;
  }
}

// pihyst repro xy on two seeds: the targets (docs/feedback.md "An XY stage"): the slow
// axis's true rms with decoupling at most 1/5 of without, after 30 frames of ILC each axis's
// true rms at most 0.012 um and its measured rms at most 1.1x its sensor floor, the identified
// off-diagonals of K within 0.002 of the stage's. ~5 s a seed.
TEST_F(CliIdentify, ReproXyMeetsTheTargets) {
  for (int seed : {1, 4}) {
    const Result r = run("repro xy --seed " + std::to_string(seed));
    ASSERT_EQ(r.code, 0) << r.err;
    const auto j = nlohmann::json::parse(r.out);
    const auto row = [&](const std::string& config, const std::string& axis) {
      for (const auto& w : j.at("rows"))
        if (w.at("config") == config && w.at("axis") == axis) return w;
      ADD_FAILURE() << "no row " << config << " " << axis;
      return nlohmann::json();
    };
    for (const char* c : {"ff-uncoupled", "ff", "ff+pid", "ff+pid+ilc"})
      for (const char* a : {"x", "y"}) {
        const auto w = row(c, a);
        for (const char* key : {"motion", "rms_true_um", "rms_measured_um", "sensor_floor_um"})
          EXPECT_TRUE(w.contains(key)) << c << " " << a << " " << key;
      }
    EXPECT_LE(row("ff", "y").at("rms_true_um").get<double>(), row("ff-uncoupled", "y").at("rms_true_um").get<double>() / 5)
        << "seed " << seed;
    for (const char* a : {"x", "y"}) {
      const auto w = row("ff+pid+ilc", a);
      EXPECT_LE(w.at("rms_true_um").get<double>(), 0.012) << "seed " << seed << " axis " << a;
      EXPECT_LE(w.at("rms_measured_um").get<double>(), 1.1 * w.at("sensor_floor_um").get<double>())
          << "seed " << seed << " axis " << a;
      EXPECT_EQ(w.at("ilc_periods").get<int>(), 30);
    }
    const auto& kt = j.at("coupling_true");
    const auto& ki = j.at("coupling_identified");
    EXPECT_EQ(kt[0][1].get<double>(), 0.03);
    EXPECT_EQ(kt[1][0].get<double>(), 0.03);
    EXPECT_NEAR(ki[0][1].get<double>(), 0.03, 0.002) << "seed " << seed;
    EXPECT_NEAR(ki[1][0].get<double>(), 0.03, 0.002) << "seed " << seed;
  }
}

}  // namespace

// pihyst repro feedback --write-model: the model identified from the records of the study's
// plant (resonance, sensor delay, creep) is the one configs/feedback.toml and scan-ilc.toml
// ship (the shipped file is that command's output, so it stays reproducible). 1e-9 relative:
// the same computation, but builds with other flags (sanitizers) may order Eigen's sums
// differently in the last bits.
TEST_F(CliIdentify, ReproFeedbackWritesTheShippedModel) {
  const Result r = run("repro feedback --seed 1 --write-model " + path("fb.toml"));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto model = pihyst::io::load_model_file(path("fb.toml"));
  const auto shipped = pihyst::io::load_model_file(PIHYST_SOURCE_DIR "/configs/models/feedback-identified-creep.toml");
  EXPECT_TRUE(model.rate_dependent());
  EXPECT_TRUE(model.has_creep());
  const auto same = [](const std::vector<double>& a, const std::vector<double>& b, const char* what) {
    ASSERT_EQ(a.size(), b.size()) << what;
    double scale = 0;
    for (double v : b) scale = std::max(scale, std::fabs(v));
    for (std::size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], b[i], 1e-9 * scale) << what << "[" << i << "]";
  };
  same(model.play_thresholds, shipped.play_thresholds, "play thresholds");
  same(model.play_weights, shipped.play_weights, "play weights");
  same(model.rate_slopes, shipped.rate_slopes, "rate slopes");
  same(model.dz_thresholds, shipped.dz_thresholds, "dead-zone thresholds");
  same(model.dz_weights, shipped.dz_weights, "dead-zone weights");
  same(model.creep_weights, shipped.creep_weights, "creep weights");
  same(model.creep_time_constants, shipped.creep_time_constants, "creep time constants");
}

// pihyst repro table2: the report, the identified model (loadable, rate-dependent) and
// the plot; the numbers themselves are tested in test_table2.
TEST_F(CliIdentify, ReproTable2WritesReportModelAndPlot) {
  const Result r = run("repro table2 --write-model " + path("id.toml") + " --plot " + path("t2.png") + " --csv " +
                       path("t2.csv"));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j.at("rows").size(), 9u);
  for (const char* motion : {"triangle", "nonperiodic", "sines"})
    EXPECT_LT(j.at("reduction_with_mapping").at(motion).get<double>(), 0.0) << motion;
  // the paper prints -40.1 % and -41.4 %; its rms values give -40.16 % and -41.42 %
  EXPECT_NEAR(j.at("paper").at("triangle").at("reduction").get<double>(), -0.401, 1e-3);
  EXPECT_NEAR(j.at("paper").at("nonperiodic").at("reduction").get<double>(), -0.414, 1e-3);
  const auto model = pihyst::io::load_model_file(path("id.toml"));
  EXPECT_TRUE(model.rate_dependent());
  EXPECT_EQ(model.play_thresholds.size(), 12u);
  EXPECT_EQ(slurp(path("t2.png")).substr(1, 3), "PNG");
  const std::string csv = slurp(path("t2.csv"));
  EXPECT_EQ(csv.substr(0, csv.find('\n')), "motion,method,t,desired,measured");
  EXPECT_FALSE(exists(path("t2.png.csv.tmp")));
  // a bad option: named, exit 2 (bad input), nothing written
  const Result bad = run("repro table2 --thresholds 0,1,1,3 --write-model " + path("bad.toml"));
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("table2.play_thresholds[2] = 1: must start at 0 and increase"), std::string::npos) << bad.err;
  EXPECT_FALSE(exists(path("bad.toml")));
}

namespace {

// A well-conditioned plant with the identity dead zone: positive weights on the Section
// III-D layout (r_n = 5 V for a 0-10 V input), so its records are exactly representable
// by a fit on the same thresholds with one dead zone.
const double kPlantR[] = {0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.2, 1.6, 2.4, 3.2, 4, 5};
const double kPlantW[] = {1.2, 0.3, 0.25, 0.2, 0.15, 0.12, 0.1, 0.08, 0.06, 0.05, 0.04, 0.03};
constexpr double kSensorOffset = -100.0;  // um: what the sensor reads at the plant's zero

std::string plant_toml() {
  std::string r, w;
  for (std::size_t k = 0; k < 12; ++k) {
    r += (k ? ", " : "") + std::to_string(kPlantR[k]);
    w += (k ? ", " : "") + std::to_string(kPlantW[k]);
  }
  return "[play]\nthresholds = [" + r + "]\nweights = [" + w +
         "]\n[dead_zone]\nthresholds = [0.0]\nweights = [1.0]\n[input]\nmin = 0.0\nmax = 10.0\n";
}

// A simulated record (t,x,z) with the sensor offset added to z, from `sim_csv`.
std::string with_offset(const std::string& sim_csv, double offset) {
  std::istringstream in(slurp(sim_csv));
  std::string line, out;
  std::getline(in, line);
  out = line + "\n";
  char buf[128];
  while (std::getline(in, line)) {
    double t = 0, x = 0, z = 0;
    if (std::sscanf(line.c_str(), "%lf,%lf,%lf", &t, &x, &z) != 3) ADD_FAILURE() << line;
    std::snprintf(buf, sizeof buf, "%.17g,%.17g,%.17g\n", t, x, z + offset);
    out += buf;
  }
  return out;
}

double column_min(const std::string& csv, int col) {
  std::istringstream in(slurp(csv));
  std::string line;
  std::getline(in, line);
  double lo = HUGE_VAL;
  while (std::getline(in, line)) {
    double v[3] = {0, 0, 0};
    std::sscanf(line.c_str(), "%lf,%lf,%lf", &v[0], &v[1], &v[2]);
    lo = std::min(lo, v[col]);
  }
  return lo;
}

}  // namespace

// Records as recorded (docs/cli.md): a sensor offset of -100 um, a start mid-range (5 V),
// no input range given. The fit leaves out the start-up until the largest play (r = 5 V)
// has forgotten its initial state, keeps the offset in the model file, and the model then
// validates and plans in the sensor's coordinates.
TEST_F(CliIdentify, RecordsAsRecordedOffsetAndMidRangeStart) {
  const std::string plant = write("plant.toml", plant_toml());
  // The actuator went 0 -> 10 -> 5 V before the record starts (at 5 V, then rising): its
  // plays are on the unloading branch there, not on the loading curve a fit assumes from
  // the zero state, so only the samples after the start-up fit exactly.
  auto mid_start = [](std::vector<double> extrema) {
    extrema.insert(extrema.begin(), {10.0, 5.0});
    std::vector<double> x = legs(extrema, 1e-3);
    x.erase(x.begin(), x.begin() + 15000);  // 0 -> 10 -> 5 V: 10000 + 5000 samples
    return x;
  };
  const std::string in1 = input_csv("in1.csv", mid_start({10, 0, 10, 2, 8, 0, 10, 4, 6, 1, 9, 0}));
  ASSERT_EQ(run("simulate --model " + plant + " --input " + in1 + " --out " + path("sim1.csv")).code, 0);
  const std::string rec1 = write("rec1.csv", with_offset(path("sim1.csv"), kSensorOffset));

  const Result r = run("identify --data " + rec1 + " --thresholds 0 0.05 0.1 0.2 0.4 0.8 1.2 1.6 2.4 3.2 4 5 --dead-zones 1 --out " +
                       path("fit.toml"));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j.at("input_range").at("from"), "records");
  EXPECT_DOUBLE_EQ(j.at("input_range").at("min").get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(j.at("input_range").at("max").get<double>(), 10.0);
  EXPECT_EQ(j.at("output_offset_from"), "lowest reading");
  EXPECT_DOUBLE_EQ(j.at("output_offset").get<double>(), column_min(rec1, 2));
  const auto& st = j.at("record_starts").at(0);
  EXPECT_EQ(st.at("rule"), "memory wiped");
  // Rising 5 -> 10 V (5000 samples), then down: the largest play's two bounds meet where
  // x + 5 - 5 <= 0.1 % of the band 2 x 5 V, at x = 0.01 V: sample 5000 + 9990.
  EXPECT_NEAR(st.at("fit_from").get<double>(), 14990.0, 2.0);
  // The structure is the plant's: exact up to the least squares' round-off.
  EXPECT_LE(j.at("rms_error").get<double>(), 1e-9);
  // Counted from the first sample, the start-up's wrong initial states cost the fit.
  const Result all = run("identify --data " + rec1 + " --thresholds 0 0.05 0.1 0.2 0.4 0.8 1.2 1.6 2.4 3.2 4 5 "
                         "--dead-zones 1 --skip-start 0 --out " + path("fit0.toml"));
  ASSERT_EQ(all.code, 0) << all.err;
  EXPECT_GT(nlohmann::json::parse(all.out).at("rms_error").get<double>(), 1e-3);
  EXPECT_TRUE(j.at("warnings").empty()) << j.at("warnings");

  // Another record (another motion, the same sensor): validates in the sensor's coordinates.
  const std::string in2 = input_csv("in2.csv", mid_start({10, 0, 7, 3, 10, 1, 6, 0, 8}));
  ASSERT_EQ(run("simulate --model " + plant + " --input " + in2 + " --out " + path("sim2.csv")).code, 0);
  const std::string rec2 = write("rec2.csv", with_offset(path("sim2.csv"), kSensorOffset));
  const Result v = run("validate --model " + path("fit.toml") + " --data " + rec2 + " --report " + path("val.png"));
  ASSERT_EQ(v.code, 0) << v.err;
  const auto vj = nlohmann::json::parse(v.out);
  EXPECT_EQ(vj.at("records").at(0).at("rule"), "memory wiped");
  EXPECT_LE(vj.at("rms_error").get<double>(), 1e-9);
  EXPECT_LE(std::fabs(vj.at("mean_error").get<double>()), 1e-9);
  EXPECT_GT(vj.at("straight_line_rms_error").get<double>(), 0.1);  // the hysteresis a line misses
  EXPECT_EQ(slurp(path("val.png")).substr(1, 3), "PNG");

  // The usable range: loaded to 10 V and back to 0, play k ends at r_k (r_k <= 5), so the
  // loop's bottom is offset + sum w_k r_k and its top offset + sum w_k (10 - r_k).
  double bottom = kSensorOffset, top = kSensorOffset;
  for (std::size_t k = 0; k < 12; ++k) {
    bottom += kPlantW[k] * kPlantR[k];
    top += kPlantW[k] * (10.0 - kPlantR[k]);
  }
  const Result info = run("info --model " + path("fit.toml"));
  ASSERT_EQ(info.code, 0) << info.err;
  const auto ij = nlohmann::json::parse(info.out).at("usable_output_range");
  EXPECT_NEAR(ij.at("loop_bottom").get<double>(), bottom, 1e-6);
  EXPECT_NEAR(ij.at("loop_top").get<double>(), top, 1e-6);

  // A triangle inside it, in the sensor's coordinates, planned through the fitted model.
  std::string traj = "t,z\n";
  for (int i = 0; i <= 4000; ++i) {
    const double u = i <= 2000 ? i / 2000.0 : (4000 - i) / 2000.0;
    traj += std::to_string(i * 1e-4) + "," + std::to_string(bottom + 1.0 + u * (top - bottom - 2.0)) + "\n";
  }
  const Result p = run("plan --model " + path("fit.toml") + " --trajectory " + write("traj.csv", traj) +
                       " --method singularity-free --out " + path("plan.csv"));
  ASSERT_EQ(p.code, 0) << p.err;
  EXPECT_LE(nlohmann::json::parse(p.out).at("max_error").get<double>(), 1e-9);
}

// Without an offset and from x = 0, records keep today's treatment: no offset, no start-up
// left out, and the range they span.
TEST_F(CliIdentify, VirginRecordsNeedNoOffsetAndNoStartup) {
  const std::string plant = write("plant.toml", plant_toml());
  const std::string in = input_csv("in.csv", legs({8, 0, 8, 2, 6, 0}, 1e-3));
  ASSERT_EQ(run("simulate --model " + plant + " --input " + in + " --out " + path("rec.csv")).code, 0);
  const Result r = run("identify --data " + path("rec.csv") + " --plays 6 --dead-zones 1 --out " + path("fit.toml"));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j.at("output_offset_from"), "none");
  EXPECT_EQ(j.at("output_offset").get<double>(), 0.0);
  EXPECT_EQ(j.at("record_starts").at(0).at("rule"), "virgin");
  EXPECT_EQ(j.at("record_starts").at(0).at("fit_from").get<int>(), 0);
  EXPECT_DOUBLE_EQ(j.at("input_range").at("max").get<double>(), 8.0);
  const pihyst::io::ModelFile m = pihyst::io::load_model_file(path("fit.toml"));
  EXPECT_EQ(m.output_offset, 0.0);
  EXPECT_DOUBLE_EQ(m.input_max, 8.0);
  EXPECT_DOUBLE_EQ(m.play_thresholds.back(), 4.0);  // one-sided: r_n = input max / 2
}

namespace {

// A noisy record (t,x,z) of `plant` on random ramps over 0..10 V with a 0.3 s hold after
// every fourth (so --auto tries the creep from the holds too), 10 kHz: `pihyst simulate`,
// then 0.02 um of Gaussian sensor noise added here (seeded). Also returns the input CSV.
struct NoisyRecord {
  std::string input, record;
  std::size_t samples = 0;
};

}  // namespace

class CliIdentifyAuto : public CliIdentify {
 protected:
  NoisyRecord noisy_record(const std::string& plant, std::size_t legs_n, std::uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 10.0);
    std::vector<double> x{0.0};
    for (std::size_t leg = 0; leg < legs_n; ++leg) {
      const double at = x.back(), e = u(rng);
      const auto n = static_cast<std::size_t>(std::fabs(e - at) / 2e-3) + 1;
      for (std::size_t i = 1; i <= n; ++i) x.push_back(at + (e - at) * static_cast<double>(i) / static_cast<double>(n));
      if (leg % 4 == 3) x.insert(x.end(), 3000, x.back());
    }
    NoisyRecord r;
    r.input = input_csv("auto_in.csv", x);
    r.samples = x.size();
    EXPECT_EQ(run("simulate --model " + plant + " --input " + r.input + " --out " + path("auto_sim.csv")).code, 0);
    std::istringstream in(slurp(path("auto_sim.csv")));
    std::string line, out = "t,x,z\n";
    std::getline(in, line);
    std::normal_distribution<double> noise(0.0, 0.02);
    char buf[128];
    while (std::getline(in, line)) {
      double t = 0, xv = 0, z = 0;
      if (std::sscanf(line.c_str(), "%lf,%lf,%lf", &t, &xv, &z) != 3) ADD_FAILURE() << line;
      std::snprintf(buf, sizeof buf, "%.17g,%.17g,%.17g\n", t, xv, z + noise(rng));
      out += buf;
    }
    r.record = write("auto_rec.csv", out);
    return r;
  }
};

// --auto on a plant without creep (the 12-play plant, noise 0.02 um) adds no
// creep, validates no worse than the default structure, and lists what it tried.
TEST_F(CliIdentifyAuto, AddsNoCreepOnAPlantWithoutAndListsTheCandidates) {
  const std::string plant = write("plant.toml", plant_toml());
  const NoisyRecord r = noisy_record(plant, 24, 11);
  const Result res = run("identify --auto --data " + r.record + " --out " + path("auto.toml") + " --report " + path("auto.png"));
  ASSERT_EQ(res.code, 0) << res.err;
  const auto j = nlohmann::json::parse(res.out);
  for (const char* k : {"candidates", "chosen", "chosen_because", "validation"}) EXPECT_TRUE(j.contains(k)) << k;
  const auto& cands = j.at("candidates");
  ASSERT_GE(cands.size(), 8u);
  for (const auto& c : cands) {
    for (const char* k : {"stage", "plays", "dead_zones", "layout", "creep", "creep_source", "train_rms_um", "validation_rms_um", "usable"})
      EXPECT_TRUE(c.contains(k)) << k << " in " << c;
    if (!c.at("usable").get<bool>()) {
      EXPECT_TRUE(c.contains("reason")) << c;
    }
  }
  bool tried_creep = false, tried_holds = false;
  for (const auto& c : cands) {
    tried_creep = tried_creep || c.at("creep").get<int>() > 0;
    tried_holds = tried_holds || (c.at("creep").get<int>() > 0 && c.at("creep_source") == "holds");
  }
  EXPECT_TRUE(tried_creep && tried_holds) << cands;  // the record has holds and a uniform t
  // a virgin plant's record: the start search keeps the zero state, and the default is
  // fitted again on whole records' blocks
  EXPECT_EQ(j.at("start_handling").at("chosen"), "zero state") << j.at("start_handling");
  const auto& def = cands.at(j.at("default").get<std::size_t>());
  EXPECT_EQ(def.at("start"), "zero state");
  EXPECT_EQ(def.at("plays"), 12);
  EXPECT_EQ(def.at("dead_zones"), 3);
  EXPECT_EQ(def.at("creep"), 0);
  const auto& ch = cands.at(j.at("chosen").get<std::size_t>());
  EXPECT_EQ(ch.at("creep"), 0) << j.at("chosen_because");
  EXPECT_TRUE(ch.at("usable").get<bool>());
  EXPECT_LE(ch.at("validation_rms_um").get<double>(), def.at("validation_rms_um").get<double>());
  // the written model has the chosen structure and no creep
  const auto model = pihyst::io::load_model_file(path("auto.toml"));
  EXPECT_FALSE(model.has_creep());
  EXPECT_EQ(model.play_thresholds.size(), ch.at("plays").get<std::size_t>());
  EXPECT_EQ(slurp(path("auto.png")).substr(1, 3), "PNG");

  // The split: 16 blocks [floor(k n / 16), floor((k + 1) n / 16)), every fourth held out.
  const auto& blocks = j.at("validation").at("held_out_blocks").at(0);
  ASSERT_EQ(blocks.size(), 4u);
  std::size_t held = 0;
  for (std::size_t b = 0; b < 4; ++b) {
    const std::size_t k = 4 * b + 3;
    EXPECT_EQ(blocks.at(b).at(0).get<std::size_t>(), k * r.samples / 16);
    EXPECT_EQ(blocks.at(b).at(1).get<std::size_t>(), (k + 1) * r.samples / 16);
    held += (k + 1) * r.samples / 16 - k * r.samples / 16;
  }
  EXPECT_EQ(j.at("validation").at("validation_samples").get<std::size_t>(), held);
  EXPECT_EQ(j.at("validation").at("train_samples").get<std::size_t>(), r.samples - held);
  // The plant's structure is not among the candidates, but 48 plays come close to it: the
  // chosen one's held-out rms is the sensor noise (0.02 um) within 10 % (the remaining
  // layout error is about 0.003 um: sqrt(0.0201^2 - 0.02^2) measured, so 0.5 % on top).
  EXPECT_GE(ch.at("validation_rms_um").get<double>(), 0.9 * 0.02);
  EXPECT_LE(ch.at("validation_rms_um").get<double>(), 1.1 * 0.02);
}

// Records too short to hold out a validation part are refused, naming the sample counts;
// and --auto chooses the structure, so structure options with it are refused.
TEST_F(CliIdentifyAuto, RefusesShortRecordsAndStructureOptions) {
  const std::string plant = write("plant.toml", plant_toml());
  const std::string in = input_csv("short_in.csv", legs({10, 0}, 0.05));  // 401 samples
  ASSERT_EQ(run("simulate --model " + plant + " --input " + in + " --out " + path("short.csv")).code, 0);
  // 201 samples: blocks [37, 50), [87, 100), [138, 150), [188, 201) held out: 51, and 150 to fit
  const std::string in2 = input_csv("short2_in.csv", legs({10, 0}, 0.1));  // 201 samples
  ASSERT_EQ(run("simulate --model " + plant + " --input " + in2 + " --out " + path("short2.csv")).code, 0);
  const Result r2 = run("identify --auto --data " + path("short2.csv") + " --out " + path("s2.toml"));
  EXPECT_EQ(r2.code, 2);
  EXPECT_NE(r2.err.find("the records have 201 samples; holding out 4 blocks of 1/16 of each for validation leaves 150 to fit "
                        "and 51 to validate (--auto needs at least 300 and 100)"),
            std::string::npos)
      << r2.err;
  EXPECT_FALSE(exists(path("s2.toml")));
  const Result p = run("identify --auto --plays 24 --data " + path("short.csv") + " --out " + path("s3.toml"));
  EXPECT_EQ(p.code, 2);
  EXPECT_NE(p.err.find("--auto chooses --plays itself"), std::string::npos) << p.err;
  const Result cr = run("identify --auto --creep 12 --data " + path("short.csv") + " --out " + path("s3.toml"));
  EXPECT_EQ(cr.code, 2);
  EXPECT_NE(cr.err.find("--auto chooses --creep itself"), std::string::npos) << cr.err;
}

// A record that starts at x = 0 after a major loop (0 -> 10 -> 0 V before it: each play
// sits at +r_k, not at the zero state a virgin start assumes): --auto's start search takes
// the start as unknown, counts the errors once the memory is wiped, and says so. The same
// record without a header (x,z, tab-separated) reads with --sample-rate, to the same fit.
TEST_F(CliIdentifyAuto, RemanentStartAtZeroIsTakenAsUnknown) {
  const std::string plant = write("plant.toml", plant_toml());
  // after the major loop, minor loops 3..6 V (the plays above 3 V keep the start: at r_k,
  // where a zero state puts them at 6 - r_k) that a zero state gets wrong throughout,
  // then the whole range
  std::vector<double> ext{10, 0, 6};
  for (int k = 0; k < 12; ++k) ext.insert(ext.end(), {3, 6});
  ext.insert(ext.end(), {0, 10, 0, 7, 2, 9, 1, 5, 3, 8, 0, 10, 4, 6, 0, 9, 2, 7, 0});
  std::vector<double> x = legs(ext, 2e-3);
  x.erase(x.begin(), x.begin() + 10000);  // the major loop before the record: 0 -> 10 -> 0 V
  ASSERT_EQ(x.front(), 0.0);
  const std::string in = input_csv("rem_in.csv", x);
  ASSERT_EQ(run("simulate --model " + plant + " --input " + in + " --out " + path("rem.csv")).code, 0);
  const Result r = run("identify --auto --data " + path("rem.csv") + " --out " + path("rem.toml"));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  const auto& sh = j.at("start_handling");
  EXPECT_EQ(sh.at("chosen"), "unknown") << sh;
  const auto& cands = j.at("candidates");
  ASSERT_GE(cands.size(), 2u);
  EXPECT_EQ(cands.at(0).at("start"), "zero state");
  EXPECT_EQ(cands.at(1).at("start"), "unknown");
  // both counted from where a play of half the span (r = 5 V) forgets the start: its
  // bounds started at x0 -/+ 5 = -5, 5 V; the rise to 6 V lifts the lower one to 1 V, and
  // the first rise to 10 V (after the minor loops: 3000 + 24 x 1500 + 3000 samples of 2 mV)
  // lifts both to x - 5, within 0.1 % of 2 x 5 V (0.01 V: 5 samples) of the top: 42000 + 5000 - 5
  EXPECT_NEAR(sh.at("validation_from").at(0).get<double>(), 46995.0, 2.0);
  EXPECT_LT(cands.at(1).at("validation_rms_um").get<double>(), 0.95 * cands.at(0).at("validation_rms_um").get<double>());  // the 5 % margin
  EXPECT_EQ(j.at("record_starts").at(0).at("rule"), "memory wiped");
  EXPECT_EQ(cands.at(j.at("chosen").get<std::size_t>()).at("start"), "unknown");

  // without a header: x<TAB>z, t built from --sample-rate 10000 (input_csv's 1e-4 s)
  std::istringstream sim(slurp(path("rem.csv")));
  std::string line, xz;
  std::getline(sim, line);
  while (std::getline(sim, line)) {
    const std::size_t c = line.find(',');
    std::string rest = line.substr(c + 1);
    rest[rest.find(',')] = '\t';
    xz += rest + "\n";
  }
  const std::string raw = write("rem_xz.txt", xz);
  const std::string fixed = " --plays 12 --dead-zones 1 --creep 12 --out ";
  const Result a = run("identify --data " + path("rem.csv") + fixed + path("a.toml"));
  const Result b = run("identify --sample-rate 10000 --data " + raw + fixed + path("b.toml"));
  ASSERT_EQ(a.code, 0) << a.err;
  ASSERT_EQ(b.code, 0) << b.err;
  EXPECT_DOUBLE_EQ(nlohmann::json::parse(a.out).at("rms_error").get<double>(),
                   nlohmann::json::parse(b.out).at("rms_error").get<double>());
  // comma-separated too, its first row 0,z: not a header (no axes are read from it)
  std::string comma = xz;
  std::replace(comma.begin(), comma.end(), '\t', ',');
  const Result bc = run("identify --sample-rate 10000 --data " + write("rem_xz.csv", comma) + fixed + path("bc.toml"));
  ASSERT_EQ(bc.code, 0) << bc.err;
  EXPECT_DOUBLE_EQ(nlohmann::json::parse(a.out).at("rms_error").get<double>(),
                   nlohmann::json::parse(bc.out).at("rms_error").get<double>());
  const Result h = run("identify --data " + raw + fixed + path("c.toml"));
  EXPECT_EQ(h.code, 2);
  EXPECT_NE(h.err.find("header must have the columns t,x,z"), std::string::npos) << h.err;
  const Result bad = run("identify --sample-rate -5 --data " + raw + fixed + path("c.toml"));
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("--sample-rate -5 must be > 0 (Hz)"), std::string::npos) << bad.err;
}
