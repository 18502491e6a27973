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
  EXPECT_TRUE(r.err.empty()) << "no progress bar when stderr is not a terminal: " << r.err;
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
    const Result r = run("identify --data " + c.file + " --plays 12 --dead-zones 3 --out " + path("m.toml"));
    EXPECT_EQ(r.code, 2) << c.expect << "\n" << r.err;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << "expected: " << c.expect << "\n got: " << r.err;
    EXPECT_FALSE(exists(path("m.toml"))) << c.expect;
    EXPECT_FALSE(exists(path("m.toml.tmp"))) << c.expect;
    EXPECT_TRUE(r.out.empty()) << r.out;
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
