// The pihyst command line, run as a user would: real files, real process, JSON parsed.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <iterator>
#include <vector>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "cli_fixture.hpp"
#include "special_files.hpp"

namespace {

using pihyst::test::exists;
using pihyst::test::slurp;
using Result = pihyst::test::CliResult;

class Cli : public pihyst::test::CliFixture {
 protected:
  // The plant's own major-loop output (t,z) from the shipped triangle input.
  std::string major_loop_trajectory() const {
    const Result sim = run("simulate --model " + model() + " --input " PIHYST_SOURCE_DIR
                           "/configs/trajectories/triangle-0-10V.csv --out " + path("sim.csv"));
    EXPECT_EQ(sim.code, 0) << sim.err;
    return trajectory_from(path("sim.csv"), "major-loop.csv");
  }
  static std::string model() { return PIHYST_SOURCE_DIR "/configs/models/tan2009-sec3d.toml"; }
};

TEST_F(Cli, ReproFig11PrintsThePaperNumbers) {
  const Result r = run("repro fig11");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_LE(j.at("rms_with_mapping").get<double>(), 1e-9);
  EXPECT_LE(j.at("max_with_mapping").get<double>(), 1e-9);
  EXPECT_NEAR(j.at("rms_without_mapping").get<double>(), 0.2411, 1e-3);
  EXPECT_NEAR(j.at("max_without_mapping").get<double>(), 0.4552, 1e-3);
  EXPECT_EQ(j.at("samples").get<int>(), 60001);
}

TEST_F(Cli, ReproEq9AndFig5) {
  Result r = run("repro eq9");
  ASSERT_EQ(r.code, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  const std::vector<double> w_ref{-5, -5, 20, -6.6667, -1.3333, -0.5714}, r_ref{0, -0.2, -0.3, -0.2, 0.1, 0.6};
  for (std::size_t k = 0; k < 6; ++k) {
    EXPECT_NEAR(j.at("w_inverse")[k].get<double>(), w_ref[k], 5e-5);
    EXPECT_NEAR(j.at("r_inverse")[k].get<double>(), r_ref[k], 1e-12);
  }
  EXPECT_NEAR(j.at("max_roundtrip_error").get<double>(), 7.3333, 5e-5);
  r = run("repro fig5 --csv " + path("fig5.csv"));
  ASSERT_EQ(r.code, 0) << r.err;
  j = nlohmann::json::parse(r.out);
  EXPECT_NEAR(j.at("max_roundtrip_error").get<double>(), 7.3333, 5e-5);
  EXPECT_EQ(slurp(path("fig5.csv")).rfind("x,y,x_recovered\n", 0), 0u);
}

TEST_F(Cli, ReproPlotWritesAPng) {
  const Result r = run("repro fig11 --plot " + path("fig11.png"));
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string png = slurp(path("fig11.png"));
  ASSERT_GT(png.size(), 20000u);
  EXPECT_EQ(png.substr(1, 3), "PNG");
}

TEST_F(Cli, ReproRejectsUnknownFigure) {
  const Result r = run("repro fig99");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("fig99"), std::string::npos) << r.err;
}

// Done-criterion of the core issue: the shipped Section III-D model on the plant's own
// major-loop trajectory is tracked to rms <= 1e-9 with the singularity-free method.
TEST_F(Cli, PlanMajorLoopSingularityFree) {
  const std::string traj = major_loop_trajectory();
  const Result r = run("plan --model " + model() + " --trajectory " + traj + " --method singularity-free --out " +
                       path("plan.csv"));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j.at("samples").get<int>(), 6001);
  EXPECT_LE(j.at("rms_error").get<double>(), 1e-9);
  EXPECT_LE(j.at("max_error").get<double>(), 1e-9);
  EXPECT_EQ(j.at("method").get<std::string>(), "singularity-free");
  const std::string out = slurp(path("plan.csv"));
  EXPECT_EQ(out.rfind("t,z_desired,x,z_model,error\n", 0), 0u);
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 6002);
}

// The preview inverse earns its place: >= 100x lower rms than classical on non-periodic ramps.
TEST_F(Cli, ReproNonperiodicPreviewBeatsClassical) {
  const Result r = run("repro nonperiodic --seed 3 --plot " + path("np.png"));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  const double classical = j.at("classical").at("rms").get<double>();
  const double preview = j.at("preview").at("rms").get<double>();
  EXPECT_GT(classical, 100 * preview);
  EXPECT_GT(j.at("singularity_free").at("rms").get<double>(), preview);
  EXPECT_EQ(j.at("preview").at("reversals").get<int>(), 12);
  EXPECT_LE(j.at("preview").at("inexact_samples").get<int>(), 12);
  EXPECT_EQ(slurp(path("np.png")).substr(1, 3), "PNG");
}

TEST_F(Cli, PlanPreviewReportsReversals) {
  std::string traj = "t,z\n";
  const double ext[] = {0, 10, 3, 12, 5};
  int i = 0;
  for (int seg = 0; seg + 1 < 5; ++seg)
    for (int k = seg == 0 ? 0 : 1; k <= 300; ++k, ++i)
      traj += std::to_string(i * 1e-4) + "," + std::to_string(ext[seg] + (ext[seg + 1] - ext[seg]) * k / 300.0) + "\n";
  const std::string t = write("np.csv", traj);
  const Result r = run("plan --model " + model() + " --trajectory " + t + " --method preview --out " + path("p.csv"));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j.at("method").get<std::string>(), "preview");
  EXPECT_EQ(j.at("reversals").get<int>(), 3);  // at 10, 3 and 12; the end at 5 is no turn
  EXPECT_LE(j.at("inexact_samples").get<int>(), 3);
  EXPECT_EQ(j.at("infeasible_segments").get<int>(), 0);
  EXPECT_LT(j.at("rms_error").get<double>(), 1e-3);
}

// End to end: `plan --method preview` on a model file with [creep]. Before
// the fix the creep's shift of the target made every sample a new extremum: 5.9 um rms on a
// 12 um trajectory. Now the preview tracks as it does without creep: the same reversals (11,
// the trajectory's turns, no false ones), at most one inexact sample per reversal, each below
// the local step (12.5 um / 500 samples = 0.025 um), and the same error as the model without
// creep to round-off; on a well-conditioned model with 4 % creep it is exact.
TEST_F(Cli, PlanPreviewWithCreepTracks) {
  // 500 samples per leg at 1 ms, linear in z between the extrema
  auto legs = [](std::vector<double> ext) {
    std::string traj = "t,z\n";
    std::size_t i = 0;
    char buf[64];
    for (std::size_t seg = 0; seg + 1 < ext.size(); ++seg)
      for (int k = 0; k < 500; ++k, ++i) {
        std::snprintf(buf, sizeof buf, "%.6f,%.17g\n", static_cast<double>(i) * 1e-3, ext[seg] + (ext[seg + 1] - ext[seg]) * k / 500.0);
        traj += buf;
      }
    std::snprintf(buf, sizeof buf, "%.6f,%.17g\n", static_cast<double>(i) * 1e-3, ext.back());
    return traj + buf;
  };
  const std::string traj = legs({1.5, 14, 1.5, 14, 1.5, 14, 1.5, 9, 4, 12.5, 6, 8, 3});  // periodic, then ramps
  const std::string t = write("traj.csv", traj);
  const std::string sec3d = slurp(model());
  // creep on every play threshold and tau 10 ms ... 10 s, u_ji = share x w_j (math.md §8.5)
  auto creep = [](const std::vector<double>& r, const std::vector<double>& w, double share) {
    std::string s = "\n[creep]\nthresholds = [", u;
    for (std::size_t j = 0; j < r.size(); ++j) s += (j ? ", " : "") + std::to_string(r[j]);
    for (std::size_t j = 0; j < w.size(); ++j)
      for (int tau = 0; tau < 4; ++tau) {
        char b[40];
        std::snprintf(b, sizeof b, "%s%.17g", u.empty() ? "" : ", ", share * w[j]);
        u += b;
      }
    return s + "]\ntime_constants = [0.01, 0.1, 1.0, 10.0]\nweights = [" + u + "]\n";
  };
  const std::vector<double> r3{0.0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.2, 1.6, 2.4, 3.2, 4.0, 5.0};
  const std::vector<double> w3{-1.6030, 2.1478, 4.3923, -3.2764, 0.7664, 0.1845, 0.2283, 0.3222, 0.3515, 0.2176, 0.1358, -0.3989};
  auto plan = [&](const std::string& m) {
    const Result res = run("plan --model " + m + " --trajectory " + t + " --method preview --out " + path("p.csv"));
    EXPECT_EQ(res.code, 0) << res.err;
    return nlohmann::json::parse(res.out.empty() ? "{}" : res.out);
  };
  const auto plain = plan(model());
  ASSERT_EQ(plain.at("reversals").get<int>(), 11);
  for (double share : {1e-9, 0.01}) {  // the tiny creep weight, and 1 % per decade (4 % in all)
    SCOPED_TRACE("creep share " + std::to_string(share));
    const auto j = plan(write("creep.toml", sec3d + creep(r3, w3, share)));
    EXPECT_EQ(j.at("reversals").get<int>(), 11);
    EXPECT_EQ(j.at("late_reversals").get<int>(), 0);
    EXPECT_EQ(j.at("infeasible_segments").get<int>(), 0);
    EXPECT_EQ(j.at("clamped_samples").get<int>(), 0);
    EXPECT_LE(j.at("inexact_samples").get<int>(), 11);
    EXPECT_LT(j.at("max_error").get<double>(), 0.025);
    EXPECT_LT(j.at("rms_error").get<double>(), 1e-3);  // 5.9 um before
    EXPECT_EQ(j.at("unreachable_samples").get<int>(), 0);
    // The tiny creep moves nothing: the same one inexact sample per reversal as without.
    // With 1 % the reversals are placed for the creep at each extremum (math.md §8.4), so
    // those samples' errors differ (rms 5.5e-4 against 5.2e-4 without creep).
    if (share < 1e-6) {
      EXPECT_NEAR(j.at("rms_error").get<double>(), plain.at("rms_error").get<double>(), 1e-9);
    }
  }
  const std::string wc =
      "[play]\nthresholds = [0, 0.5, 1, 2, 3, 4]\nweights = [0.8, 0.3, 0.2, 0.15, 0.1, 0.05]\n"
      "[dead_zone]\nthresholds = [0]\nweights = [1]\n[input]\nmin = 0\nmax = 10\n" +
      creep({0, 0.5, 1, 2, 3, 4}, {0.8, 0.3, 0.2, 0.15, 0.1, 0.05}, 0.01);
  const std::string wc_traj = write("wc.csv", legs({2, 11, 2, 11, 2, 11, 2, 8, 4, 10, 6, 7.5, 3}));
  const Result res = run("plan --model " + write("wc.toml", wc) + " --trajectory " + wc_traj + " --method preview --out " + path("p.csv"));
  ASSERT_EQ(res.code, 0) << res.err;
  const auto j = nlohmann::json::parse(res.out);
  EXPECT_EQ(j.at("reversals").get<int>(), 11);
  EXPECT_EQ(j.at("inexact_samples").get<int>(), 0);
  EXPECT_LE(j.at("max_error").get<double>(), 1e-12);  // 11 um span: a few ulps of the sums
}

TEST_F(Cli, PlanClassicalOnWellConditionedModel) {
  const std::string m = write("well.toml",
                              "[play]\nthresholds = [0, 1, 2]\nweights = [1.0, 0.5, 0.25]\n"
                              "[dead_zone]\nthresholds = [0]\nweights = [1]\n[input]\nmin = 0\nmax = 10\n");
  const std::string traj = write("t.csv", "t,z\n0,0\n1,3\n2,8\n3,2\n4,5\n");
  const Result r = run("plan --model " + m + " --trajectory " + traj + " --method classical --out " + path("o.csv"));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_LE(nlohmann::json::parse(r.out).at("max_error").get<double>(), 1e-12);
}

// Bad input: exit 2, a message naming file + field/line + value, and no output file.
TEST_F(Cli, PlanBadInputIsRefusedAndWritesNothing) {
  const std::string good_model = model();
  const std::string good_traj = write("good.csv", "t,z\n0,0\n0.1,1\n0.2,2\n");
  const std::string base = "[play]\nthresholds = [0, 0.5, 1]\nweights = [1.0, 0.5, 0.25]\n"
                           "[dead_zone]\nthresholds = [0]\nweights = [1]\n[input]\nmin = 0\nmax = 10\n";
  auto model_with = [&](const std::string& name, const std::string& from, const std::string& to) {
    std::string s = base;
    s.replace(s.find(from), from.size(), to);
    return write(name, s);
  };
  struct Case {
    std::string model, traj, method, expect;
  };
  const Case cases[] = {
      {model_with("m1.toml", "weights = [1.0, 0.5, 0.25]\n", ""), good_traj, "singularity-free",
       "m1.toml: missing play.weights"},
      {model_with("m2.toml", "0.5, 0.25", "\"half\", 0.25"), good_traj, "singularity-free",
       "m2.toml:3: play.weights[1] = \"half\": expected a number, got a string"},
      {model_with("m3.toml", "[0, 0.5, 1]", "[0, 1, 0.5]"), good_traj, "singularity-free",
       "m3.toml: play.thresholds[2] = 0.5: thresholds must be strictly increasing"},
      {model_with("m4.toml", "[1.0, 0.5, 0.25]", "[1.0, 0.5]"), good_traj, "singularity-free",
       "m4.toml: play.weights has 2 elements, expected 3"},
      {model_with("m5.toml", "[1.0, 0.5, 0.25]", "[1.0, nan, 0.25]"), good_traj, "singularity-free",
       "m5.toml: play.weights[1] = nan: must be a finite number"},
      {good_model, write("empty.csv", ""), "singularity-free", "empty.csv: empty file"},
      {good_model, write("ragged.csv", "t,z\n0,0\n0.1,1,7\n"), "singularity-free",
       "ragged.csv line 3: 3 fields, expected 2"},
      {good_model, write("nan.csv", "t,z\n0,0\n0.1,NaN\n"), "singularity-free",
       "nan.csv line 3, column z: NaN is not a finite number"},
      {good_model, write("text.csv", "t,z\n0,0\n0.1,one\n"), "singularity-free",
       "text.csv line 3, column z: 'one' is not a number"},
      {good_model, write("far.csv", "t,z\n0,0\n0.1,5\n0.2,40\n"), "singularity-free",
       "far.csv line 4: z = 40 is outside the model's reachable range [-0.038903207, 15.36543126]"},
      {good_model, write("below.csv", "t,z\n0,0\n0.1,-3\n"), "singularity-free",
       "below.csv line 3: z = -3 is outside the model's reachable range"},
      {good_model, good_traj, "classical", "play.weights (S_k)[0] = -1.603: classical inverse (eq 9) needs"},
      {good_model, write("time.csv", "t,z\n0,0\n0,1\n"), "singularity-free",
       "time.csv line 3, column t: 0 is not after the previous t = 0"},
      {"/nonexistent.toml", good_traj, "singularity-free", "/nonexistent.toml: cannot open model file"},
  };
  for (const auto& c : cases) {
    const std::string out = path("out.csv");
    const Result r = run("plan --model " + c.model + " --trajectory " + c.traj + " --method " + c.method +
                         " --out " + out);
    EXPECT_EQ(r.code, 2) << c.expect << "\n" << r.err;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << "expected: " << c.expect << "\n got: " << r.err;
    EXPECT_FALSE(exists(out)) << c.expect;
    EXPECT_FALSE(exists(out + ".tmp")) << c.expect;
    EXPECT_TRUE(r.out.empty()) << r.out;
  }
}

TEST_F(Cli, SimulateRefusesInputOutsideRange) {
  const std::string in = write("in.csv", "t,x\n0,0\n0.1,12\n");
  const Result r = run("simulate --model " + model() + " --input " + in + " --out " + path("o.csv"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("in.csv line 3, column x: 12"), std::string::npos) << r.err;
  EXPECT_FALSE(exists(path("o.csv")));
}

TEST_F(Cli, InfoReportsConditioningAndTableOne) {
  const Result r = run("info --model " + model());
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_FALSE(j.at("well_conditioned").get<bool>());
  EXPECT_NEAR(j.at("singularity_free").at("a")[3].get<double>(), 33.4574, 5e-5);
}

}  // namespace

namespace {

// Every output follows the one rule (docs/cli.md, "Outputs"), as a process.
// Device nodes are mknod'ed copies of /dev/null's and /dev/full's in the scratch directory.
class CliOutputs : public pihyst::test::CliFixture {
 protected:
  static std::string model() { return PIHYST_SOURCE_DIR "/configs/models/tan2009-sec3d.toml"; }
  static std::string input() { return PIHYST_SOURCE_DIR "/configs/trajectories/triangle-0-10V.csv"; }
  std::string simulate_to(const std::string& out) const {
    return "simulate --model " + pihyst::test::q(model()) + " --input " + pihyst::test::q(input()) + " --out " +
           pihyst::test::q(out);
  }
};

TEST_F(CliOutputs, ADeviceIsWrittenInPlaceAndAFullOneIsAnError) {
  if (!pihyst::test::make_char_device_like(path("null"), "/dev/null")) GTEST_SKIP() << "mknod needs root";
  ASSERT_TRUE(pihyst::test::make_char_device_like(path("full"), "/dev/full"));
  const Result ok = run(simulate_to(path("null")));
  EXPECT_EQ(ok.code, 0) << ok.err;
  EXPECT_TRUE(pihyst::test::is_char_device(path("null"), "/dev/null")) << "--out replaced the device node";
  const Result full = run(simulate_to(path("full")));
  EXPECT_EQ(full.code, 2);
  EXPECT_EQ(full.err, "pihyst: --out " + path("full") + ": write failed (No space left on device)\n");
  EXPECT_EQ(full.out, "");
  EXPECT_TRUE(pihyst::test::is_char_device(path("full"), "/dev/full"));
  // plan through a link to the full device
  ASSERT_EQ(run(simulate_to(path("sim.csv"))).code, 0);
  const std::string traj = trajectory_from(path("sim.csv"), "traj.csv");
  ASSERT_EQ(::symlink("full", path("plan-link.csv").c_str()), 0);
  const Result plan = run("plan --model " + model() + " --trajectory " + traj + " --method singularity-free --out " + path("plan-link.csv"));
  EXPECT_EQ(plan.code, 2);
  EXPECT_NE(plan.err.find("--out " + path("plan-link.csv") + ": write failed (No space left on device)"), std::string::npos)
      << plan.err;
  EXPECT_TRUE(pihyst::test::is_symlink(path("plan-link.csv")));
}

TEST_F(CliOutputs, ALinkKeepsItsTargetUpToDateAndAFifoGetsTheSameBytesAsAFile) {
  ASSERT_EQ(run(simulate_to(path("reference.csv"))).code, 0);
  const std::string reference = slurp(path("reference.csv"));
  ASSERT_GT(reference.size(), 65536u);  // more than one pipe buffer
  ASSERT_EQ(::mkdir(path("results").c_str(), 0755), 0);
  write("results/run1.csv", "stale\n");
  ASSERT_EQ(::symlink("results/run1.csv", path("latest.csv").c_str()), 0);
  const Result via_link = run(simulate_to(path("latest.csv")));
  EXPECT_EQ(via_link.code, 0) << via_link.err;
  EXPECT_TRUE(pihyst::test::is_symlink(path("latest.csv"))) << "the link was replaced by a file";
  EXPECT_EQ(slurp(path("results/run1.csv")), reference) << "the link's target was left stale";

  ASSERT_EQ(::mkfifo(path("pipe").c_str(), 0600), 0);
  pihyst::test::FifoReader reader(path("pipe"));
  ASSERT_TRUE(reader.ok());
  const Result via_fifo = run(simulate_to(path("pipe")));
  EXPECT_EQ(via_fifo.code, 0) << via_fifo.err;
  EXPECT_EQ(reader.text(), reference);
  EXPECT_TRUE(pihyst::test::is_fifo(path("pipe")));
}

TEST_F(CliOutputs, ReportAndPlotFollowTheSameRule) {
  // pihyst repro eq9 --plot (the PNG) and --csv through links, and onto a full device
  ASSERT_EQ(::mkdir(path("figs").c_str(), 0755), 0);
  ASSERT_EQ(::symlink("figs/eq9.png", path("eq9.png").c_str()), 0);  // dangling into an existing directory
  const Result r = run("repro eq9 --plot " + path("eq9.png") + " --csv " + path("eq9.csv"));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(pihyst::test::is_symlink(path("eq9.png")));
  EXPECT_EQ(slurp(path("figs/eq9.png")).substr(1, 3), "PNG");
  if (!pihyst::test::make_char_device_like(path("full"), "/dev/full")) GTEST_SKIP() << "mknod needs root";
  const Result full = run("repro eq9 --plot " + path("full"));
  EXPECT_EQ(full.code, 2);
  EXPECT_NE(full.err.find("pihyst: --plot " + path("full") + ": write failed (No space left on device)"), std::string::npos)
      << full.err;
  EXPECT_TRUE(pihyst::test::is_char_device(path("full"), "/dev/full"));
}

}  // namespace
