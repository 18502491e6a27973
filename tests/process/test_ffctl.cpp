// End-to-end: ffctl on the simulated plant, traces received over LCM (memq in
// process; udpm inside a private network namespace), the LCM log decoded by LCM's own
// Python package, signals. Loop timing is never asserted.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <mutex>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include <lcm/lcm-cpp.hpp>
#include <nlohmann/json.hpp>
#include <pihyst_lcm/axis_trace_batch_t.hpp>
#include <pihyst_lcm/command_t.hpp>
#include <pihyst_lcm/loop_status_t.hpp>
#include <pihyst_lcm/trace_batch_t.hpp>

#include <pihyst/can/can_socket.hpp>
#include <pihyst/ffctl/ffctl.hpp>

#include "ffctl_fixture.hpp"
#include "special_files.hpp"

using namespace pihyst::runtime;
using namespace pihyst::driver;
using namespace pihyst::ffctl;
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const std::string kSource = PIHYST_SOURCE_DIR;

std::string tmp(const std::string& name) { return pihyst::test::scratch_path("ffctl", name); }

using pihyst::test::Child;
using pihyst::test::q;
using pihyst::test::sh;
using pihyst::test::slurp;

// Decodes the log with LCM's Python package (ffctl_plot.py, no plot).
json python_decode(const std::string& log, const std::string& png = "") {
  if (!fs::exists(PIHYST_VENV_PYTHON))
    ADD_FAILURE() << PIHYST_VENV_PYTHON << " is missing: scripts/setup.sh creates the venv with LCM's Python package";
  const std::string out = log + ".py.json";
  const int rc = sh(q(PIHYST_VENV_PYTHON) + " " + q(kSource + "/python/ffctl_plot.py") + " " + q(log) + " --types " +
                    q(PIHYST_LCM_PY_DIR) + (png.empty() ? "" : " --png " + q(png)) + " > " + q(out));
  EXPECT_EQ(rc, 0) << "python decoder failed on " << log;
  return json::parse(slurp(out), nullptr, false);
}

// The ffctl configuration file the process tests use: configs/sim.toml with its
// model path made absolute (the file lives in a temporary directory).
std::string write_config(const std::string& name, const std::string& trajectory_replacement = "",
                         const std::string& extra_replace_from = "", const std::string& extra_replace_to = "") {
  std::vector<std::pair<std::string, std::string>> repl;
  if (!extra_replace_from.empty()) repl.emplace_back(extra_replace_from, extra_replace_to);
  const std::string text = trajectory_replacement.empty()
                               ? pihyst::test::sim_config_text(repl)
                               : pihyst::test::sim_config_with_trajectory(trajectory_replacement, repl);
  const std::string path = tmp(name);
  std::ofstream(path) << text;
  return path;
}

// 2 s at 10 kHz, traces over memq to an in-process subscriber and into a log file.
TEST(Ffctl, MemqSubscriberAndPythonDecoderSeeEverySample) {
  FfctlConfig cfg = embedded_default_config();
  const std::string log = tmp("memq.lcmlog");
  cfg.lcm.url = "memq://";
  cfg.lcm.log_file = log;
  cfg.loop.max_samples = 20000;
  FfctlRunner runner(cfg);
  ASSERT_NE(runner.publisher(), nullptr);
  struct Seen {
    long long samples = 0, expected = 0, batches = 0;
    bool contiguous = true, final_status = false;
    long long final_samples = -1;
  } seen;
  lcm::LCM* bus = runner.publisher()->live();
  ASSERT_NE(bus, nullptr);
  bus->subscribeFunction<pihyst_lcm::trace_batch_t, Seen*>(
      "PIHYST_TRACE",
      [](const lcm::ReceiveBuffer*, const std::string&, const pihyst_lcm::trace_batch_t* m, Seen* s) {
        if (s->batches++ > 0 && m->first_sample != s->expected) s->contiguous = false;
        s->expected = m->first_sample + m->n;
        s->samples += m->n;
      },
      &seen);
  bus->subscribeFunction<pihyst_lcm::loop_status_t, Seen*>(
      "PIHYST_STATUS",
      [](const lcm::ReceiveBuffer*, const std::string&, const pihyst_lcm::loop_status_t* m, Seen* s) {
        if (m->final) {
          s->final_status = true;
          s->final_samples = m->samples;
        }
      },
      &seen);
  runner.start();
  const FfctlSummary s = runner.finish();

  EXPECT_GE(s.loop.samples, 20000u);  // plus the ramp to the safe output
  EXPECT_EQ(s.trace_published + s.loop.trace_dropped, s.loop.samples);
  EXPECT_EQ(static_cast<unsigned long long>(seen.samples), s.trace_published);
  EXPECT_TRUE(seen.contiguous || s.loop.trace_dropped > 0);
  EXPECT_TRUE(seen.final_status);
  EXPECT_EQ(static_cast<unsigned long long>(seen.final_samples), s.loop.samples);
  EXPECT_EQ(s.loop.faults, 0u);
  EXPECT_EQ(s.loop.final_state, LoopState::stopped);
  // about 100 samples a message
  EXPECT_GE(seen.batches, static_cast<long long>(s.trace_published / 100));
  EXPECT_LE(seen.batches, static_cast<long long>(s.trace_published / 100 + 20));

  const json py = python_decode(log);
  ASSERT_FALSE(py.is_discarded());
  EXPECT_EQ(py["samples"].get<unsigned long long>(), s.trace_published);
  EXPECT_EQ(py["gaps"].get<long long>(), static_cast<long long>(s.loop.trace_dropped));
  EXPECT_EQ(py["final_status"]["samples"].get<unsigned long long>(), s.loop.samples);
  EXPECT_EQ(py["final_status"]["trace_published"].get<unsigned long long>() +
                py["final_status"]["trace_dropped"].get<unsigned long long>(),
            s.loop.samples);
  // the error statistic is the loop's own, recomputed from the log
  EXPECT_EQ(py["tracking_samples"].get<unsigned long long>(), s.loop.tracking_samples);
  EXPECT_NEAR(py["rmse_um"].get<double>(), s.loop.rmse_um, 1e-12 + 1e-9 * s.loop.rmse_um);
}

TEST(Ffctl, UdpmInsidePrivateNetworkNamespace) {
  if (sh("unshare -rn true 2>/dev/null") != 0) GTEST_SKIP() << "unshare -rn is not permitted here (user namespaces off)";
  if (sh("unshare -rn sh -c 'ip link set lo up && ip route add 224.0.0.0/4 dev lo' 2>/dev/null") != 0)
    GTEST_SKIP() << "cannot set up loopback multicast in a private network namespace (ip from iproute2 missing?)";
  const std::string url = "udpm://239.255.76.67:7667?ttl=0";
  const std::string ready = tmp("udpm.ready"), out = tmp("udpm.listener.json"), summary = tmp("udpm.summary.json");
  fs::remove(ready);
  fs::remove(out);
  // everything multicast stays inside the namespace (its own loopback)
  const std::string script = "ip link set lo up && ip route add 224.0.0.0/4 dev lo && " + q(PIHYST_LISTENER) + " " +
                             q(url) + " " + q(ready) + " " + q(out) + " 30 & " + "n=0; while [ ! -f " + q(ready) +
                             " ] && [ $n -lt 200 ]; do sleep 0.05; n=$((n+1)); done; " + q(PIHYST_FFCTL) +
                             " --duration 2 --summary json --lcm-url " + q(url) + " > " + q(summary) + " 2>/dev/null; " +
                             "rc=$?; wait; exit $rc";
  ASSERT_EQ(sh("unshare -rn sh -c " + q(script)), 0);
  const json s = json::parse(slurp(summary), nullptr, false);
  const json l = json::parse(slurp(out), nullptr, false);
  ASSERT_FALSE(s.is_discarded()) << slurp(summary);
  ASSERT_FALSE(l.is_discarded()) << slurp(out);
  const auto samples = s["samples"].get<unsigned long long>();
  EXPECT_GE(samples, 20000u);
  EXPECT_EQ(s["trace_published"].get<unsigned long long>() + s["trace_dropped"].get<unsigned long long>(), samples);
  EXPECT_TRUE(l["final_seen"].get<bool>());
  EXPECT_EQ(l["samples"].get<unsigned long long>(), s["trace_published"].get<unsigned long long>());
  EXPECT_TRUE(l["contiguous"].get<bool>());
  EXPECT_EQ(l["final_samples"].get<unsigned long long>(), samples);
}

TEST(Ffctl, SigtermMidRunExitsZeroWithTheLogComplete) {
  const std::string log = tmp("sigterm.lcmlog"), out = tmp("sigterm.out"), err = tmp("sigterm.err");
  Child c({PIHYST_FFCTL, "--summary", "json", "--lcm-log", log}, out, err);
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  ASSERT_EQ(::kill(c.pid(), SIGTERM), 0);
  ASSERT_EQ(c.wait(), 0) << slurp(err);
  const json s = json::parse(slurp(out), nullptr, false);
  ASSERT_FALSE(s.is_discarded()) << slurp(out);
  const auto samples = s["samples"].get<unsigned long long>();
  EXPECT_GT(samples, 0u);
  EXPECT_EQ(s["trace_published"].get<unsigned long long>() + s["trace_dropped"].get<unsigned long long>(), samples);
  EXPECT_EQ(s["final_state"], "stopped");
  EXPECT_NE(slurp(err).find("stopped by SIGTERM"), std::string::npos) << slurp(err);
  const std::string png = tmp("sigterm.png");
  fs::remove(png);
  const json py = python_decode(log, png);
  ASSERT_FALSE(py.is_discarded());
  EXPECT_EQ(slurp(png).substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));  // the plot was written
  EXPECT_EQ(py["samples"].get<unsigned long long>(), s["trace_published"].get<unsigned long long>());
  EXPECT_EQ(py["final_status"]["final"].get<int>(), 1);
  EXPECT_EQ(py["final_status"]["samples"].get<unsigned long long>(), samples);
}

// SIGHUP with [[axis]] tables re-reads every axis's [axis.trajectory]: the axis whose table
// changed switches (its per-axis trace flags the switch), the other runs on; a refused change
// keeps every trajectory.
TEST(Ffctl, SighupSwitchesTheAxesWhoseTrajectoryChanged) {
  const std::string model = kSource + "/configs/models/sim-identified-rate.toml";
  auto file = [&](const std::string& y_trajectory) {
    return "[backend]\nkind = \"sim\"\n\n[loop]\nrate_hz = 10000.0\n\n[lcm]\nenabled = true\nurl = \"\"\n\n"
           "[[axis]]\nname = \"x\"\n[axis.model]\nfile = \"" + model + "\"\n"
           "[axis.trajectory]\nkind = \"triangle\"\nfrequency_hz = 8.0\nz_min_um = 2.0\nz_max_um = 12.0\n\n"
           "[[axis]]\nname = \"y\"\n[axis.model]\nfile = \"" + model + "\"\n[axis.trajectory]\n" + y_trajectory;
  };
  const std::string cfg = tmp("sighup-xy.toml"), log = tmp("sighup-xy.lcmlog"), out = tmp("sighup-xy.out"),
                    err = tmp("sighup-xy.err");
  std::ofstream(cfg) << file("kind = \"triangle\"\nfrequency_hz = 5.0\nz_min_um = 2.0\nz_max_um = 12.0\n");
  Child c({PIHYST_FFCTL, "--config", cfg, "--summary", "json", "--lcm-log", log}, out, err);
  auto wait_for = [&](const std::string& text) {
    for (int i = 0; i < 1000 && slurp(err).find(text) == std::string::npos; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    return slurp(err).find(text) != std::string::npos;
  };
  ASSERT_TRUE(wait_for("ffctl: ")) << slurp(err);  // running, its signals blocked
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  // a change the axis's model cannot reach is refused: both axes keep theirs
  std::ofstream(cfg) << file("kind = \"triangle\"\nfrequency_hz = 5.0\nz_min_um = 2.0\nz_max_um = 40.0\n");
  ASSERT_EQ(::kill(c.pid(), SIGHUP), 0);
  ASSERT_TRUE(wait_for("SIGHUP: kept the current trajectories: axis[1].trajectory.z_max_um = 40")) << slurp(err);
  std::ofstream(cfg) << file("kind = \"sines\"\noffset_um = 7.0\namplitudes_um = [3.0]\nfrequencies_hz = [10.0]\n");
  ASSERT_EQ(::kill(c.pid(), SIGHUP), 0);
  ASSERT_TRUE(wait_for("ffctl: SIGHUP: axis y: trajectory -> ")) << slurp(err);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_EQ(::kill(c.pid(), SIGTERM), 0);
  ASSERT_EQ(c.wait(), 0) << slurp(err);
  EXPECT_EQ(slurp(err).find("axis x: trajectory"), std::string::npos) << slurp(err);
  const pihyst::test::AxisTraceLog axes = pihyst::test::read_axis_trace_log(log);
  int switches[2] = {0, 0};
  for (const auto& b : axes.batches)
    for (std::size_t a = 0; a < 2; ++a)
      for (int f : b.flags[a]) switches[a] += (f & trace_trajectory_switch) ? 1 : 0;
  EXPECT_EQ(switches[0], 0);
  EXPECT_EQ(switches[1], 1);
}

// SIGHUP re-reads [trajectory] and the loop switches without stopping: after the
// switch sample s, desired(s + k) is the new trajectory at k periods.
TEST(Ffctl, SighupSwitchesTheTrajectoryWithoutStopping) {
  const std::string cfg = write_config("sighup.toml");
  const std::string log = tmp("sighup.lcmlog"), out = tmp("sighup.out"), err = tmp("sighup.err");
  Child c({PIHYST_FFCTL, "--config", cfg, "--summary", "json", "--lcm-log", log}, out, err);
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  {
    std::string text = slurp(cfg);
    const auto a = text.find("[trajectory]"), b = text.find("[loop]");
    text.replace(a, b - a,
                 "[trajectory]\nkind = \"sines\"\noffset_um = 7.0\namplitudes_um = [3.0, 1.0]\n"
                 "frequencies_hz = [10.0, 37.0]\nphases_rad = [0.0, 0.5]\n\n");
    std::ofstream(cfg) << text;
  }
  ASSERT_EQ(::kill(c.pid(), SIGHUP), 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(400));
  ASSERT_EQ(::kill(c.pid(), SIGTERM), 0);
  ASSERT_EQ(c.wait(), 0) << slurp(err);
  EXPECT_NE(slurp(err).find("SIGHUP: trajectory -> sum of 2 sinusoids"), std::string::npos) << slurp(err);

  const pihyst::test::TraceLog tl = pihyst::test::read_trace_log(log);
  ASSERT_TRUE(tl.opened) << log;
  const std::vector<double>& desired = tl.desired_um;
  const std::vector<int>& flags = tl.flags;
  std::size_t sw = 0;
  for (std::size_t i = 0; i < flags.size(); ++i)
    if (flags[i] & trace_trajectory_switch) {
      sw = i;
      break;
    }
  ASSERT_GT(sw, 1000u) << "no trajectory switch in the log";
  EXPECT_TRUE(flags[sw] & trace_tracking);  // never stopped
  const double two_pi = 6.283185307179586;
  for (std::size_t k = 1; k < 200 && sw + k < desired.size(); ++k) {
    const double t = static_cast<double>(k) * 1e-4;
    const double z = 7.0 + 3.0 * std::sin(two_pi * 10.0 * t) + 1.0 * std::sin(two_pi * 37.0 * t + 0.5);
    EXPECT_NEAR(desired[sw + k], z, 1e-9) << k;
  }
}

TEST(Ffctl, InjectedFaultIsReportedAndExitsThree) {
  const std::string cfg = write_config("fault.toml", "", "kind = \"none\"",
                                       "kind = \"nan_reading\"\nstart_s = 0.1\nduration_s = 0.01");
  const std::string out = tmp("fault.out");
  const int rc = sh(q(PIHYST_FFCTL) + " --config " + q(cfg) + " --duration 0.3 --summary json > " + q(out) + " 2>/dev/null");
  EXPECT_EQ(rc, 3);
  const json s = json::parse(slurp(out), nullptr, false);
  ASSERT_FALSE(s.is_discarded()) << slurp(out);
  EXPECT_EQ(s["faults"].get<int>(), 1);
  EXPECT_EQ(s["fault_events"][0]["code"], "reading_not_finite");
  EXPECT_EQ(s["fault_events"][0]["sample"].get<int>(), 999);  // plant step 1000 = loop sample 999
  EXPECT_EQ(s["final_state"], "stopped");
}

TEST(Ffctl, BadConfigExitsTwoNamingTheField) {
  const std::string cfg = write_config("bad.toml", "", "rate_hz = 10000.0", "rate_hz = -5");
  const std::string err = tmp("bad.err");
  EXPECT_EQ(sh(q(PIHYST_FFCTL) + " --config " + q(cfg) + " --duration 0.1 2> " + q(err)), 2);
  EXPECT_NE(slurp(err).find("loop.rate_hz = -5: must be a number in [1, 100000]"), std::string::npos) << slurp(err);
}

// configs/xy-raster.toml: two axes, 3 % coupling each way in the plant, a raster. Both axes
// track (rms from the summary's axes[] below 2 % of the 12.5 um travel), and decoupling
// ([coupling], w = K^-1 z) takes the fast axis's crosstalk out of the slow axis's error:
// the same run with [coupling] left out (the plant still coupled) leaves 3 % of the fast
// axis's travel in it. Measured 2026-12-25: slow-axis rms 0.050 um with K, 0.268 um
// without (5.4x); asserted: more than 2.5x, computed from the two runs.
TEST(Ffctl, XyRasterTracksBothAxesAndDecouplingShrinksTheSlowAxisError) {
  std::string text = pihyst::test::config_text("xy-raster.toml");
  const auto k = text.find("\n[coupling]\n");
  ASSERT_NE(k, std::string::npos) << "configs/xy-raster.toml has no [coupling]";
  std::string ignored = text;
  ignored.erase(k + 1, text.find("\n\n", k + 1) - k);  // the section, to its blank line
  ASSERT_EQ(ignored.find("\n[coupling]"), std::string::npos);
  ASSERT_NE(ignored.find("[backend.sim.coupling]"), std::string::npos);  // the plant stays coupled
  auto run = [&](const std::string& name, const std::string& body) {
    const std::string cfg = tmp(name + ".toml"), out = tmp(name + ".json"), err = tmp(name + ".err");
    std::ofstream(cfg) << body;
    EXPECT_EQ(sh(q(PIHYST_FFCTL) + " --config " + q(cfg) + " --duration 1.2 --summary json > " + q(out) + " 2> " + q(err)), 0)
        << slurp(err);
    return json::parse(slurp(out), nullptr, false);
  };
  const json with_k = run("xy-k", text), without_k = run("xy-nok", ignored);
  ASSERT_TRUE(with_k.contains("axes")) << with_k.dump();
  ASSERT_TRUE(without_k.contains("axes")) << without_k.dump();
  ASSERT_EQ(with_k["axes"].size(), 2u);
  ASSERT_EQ(without_k["axes"].size(), 2u);
  EXPECT_EQ(with_k["axes"][0]["name"], "x");
  EXPECT_EQ(with_k["axes"][1]["name"], "y");
  for (std::size_t a = 0; a < 2; ++a) {
    const json& ax = with_k["axes"][a];
    EXPECT_GT(ax["tracking_samples"].get<double>(), 10000.0) << a;
    EXPECT_GT(ax["rmse_um"].get<double>(), 0.0) << a;
    EXPECT_LT(ax["rmse_um"].get<double>(), 0.02 * 12.5) << "axis " << a << " does not track: " << ax.dump();
  }
  const double slow_k = with_k["axes"][1]["rmse_um"].get<double>();
  const double slow_ignored = without_k["axes"][1]["rmse_um"].get<double>();
  EXPECT_GT(slow_ignored / slow_k, 2.5) << "slow axis rms " << slow_k << " um with K, " << slow_ignored << " um without";
}

// The per-axis LCM trace: every axis's values of every sample, in axis_trace_batch_t beside
// the one-axis trace_batch_t (axis 0's), and each axis's status; the error statistics computed
// here from the log's samples are the summary's axes[] (independent of the loop's own sums).
TEST(Ffctl, XyRasterLogsEveryAxisAndItsStatus) {
  std::string text = pihyst::test::config_text("xy-raster.toml");
  const std::string cfg = tmp("xy-log.toml"), out = tmp("xy-log.json"), err = tmp("xy-log.err"), log = tmp("xy.lcmlog");
  std::ofstream(cfg) << text;
  ASSERT_EQ(sh(q(PIHYST_FFCTL) + " --config " + q(cfg) + " --duration 0.6 --summary json --lcm-log " + q(log) + " > " +
               q(out) + " 2> " + q(err)),
            0)
      << slurp(err);
  const json sum = json::parse(slurp(out), nullptr, false);
  ASSERT_TRUE(sum.contains("axes")) << sum.dump();
  const auto samples = sum["samples"].get<std::int64_t>();
  EXPECT_EQ(sum["axis_trace_published"].get<std::int64_t>() + sum["axis_trace_dropped"].get<std::int64_t>(), samples);

  const pihyst::test::AxisTraceLog axes = pihyst::test::read_axis_trace_log(log);
  const pihyst::test::TraceLog one = pihyst::test::read_trace_log(log);
  ASSERT_FALSE(axes.batches.empty());
  std::vector<std::int64_t> index;
  std::vector<std::vector<double>> desired(2), error(2);
  std::vector<std::vector<int>> flags(2);
  for (const auto& b : axes.batches) {
    ASSERT_EQ(b.n_axes, 2);
    ASSERT_EQ(b.axis_names, (std::vector<std::string>{"x", "y"}));
    ASSERT_EQ(b.desired_um.size(), 2u);
    for (std::int32_t k = 0; k < b.n; ++k) index.push_back(b.first_sample + k);
    for (std::size_t a = 0; a < 2; ++a) {
      ASSERT_EQ(b.error_um[a].size(), static_cast<std::size_t>(b.n));
      desired[a].insert(desired[a].end(), b.desired_um[a].begin(), b.desired_um[a].end());
      error[a].insert(error[a].end(), b.error_um[a].begin(), b.error_um[a].end());
      flags[a].insert(flags[a].end(), b.flags[a].begin(), b.flags[a].end());
    }
  }
  const auto dropped = sum["axis_trace_dropped"].get<std::int64_t>();
  EXPECT_EQ(static_cast<std::int64_t>(index.size()), samples - dropped);
  for (std::size_t i = 1; i < index.size() && dropped == 0; ++i) ASSERT_EQ(index[i], index[i - 1] + 1) << i;
  // axis 0's values are the one-axis trace's, sample for sample
  std::size_t compared = 0;
  for (std::size_t i = 0, j = 0; i < index.size() && j < one.sample.size();) {
    if (index[i] < one.sample[j]) { ++i; continue; }
    if (index[i] > one.sample[j]) { ++j; continue; }
    ASSERT_EQ(desired[0][i], one.desired_um[j]) << index[i];
    ++compared, ++i, ++j;
  }
  EXPECT_GT(compared, 3000u);
  // the slow axis steps through levels while the fast one scans: both move
  for (std::size_t a = 0; a < 2; ++a) {
    const auto [lo, hi] = std::minmax_element(desired[a].begin(), desired[a].end());
    EXPECT_GT(*hi - *lo, 1.0) << "axis " << a;
  }
  if (dropped == 0) {
    ASSERT_FALSE(axes.status.empty());
    const pihyst_lcm::axis_status_t& fin = axes.status.back();
    EXPECT_EQ(fin.final, 1);
    ASSERT_EQ(fin.n_axes, 2);
    for (std::size_t a = 0; a < 2; ++a) {
      double sq = 0, mx = 0;
      std::int64_t n = 0;
      for (std::size_t i = 0; i < error[a].size(); ++i)
        if ((flags[a][i] & pihyst::runtime::trace_tracking) && std::isfinite(error[a][i])) {
          sq += error[a][i] * error[a][i];
          mx = std::max(mx, std::fabs(error[a][i]));
          ++n;
        }
      const double rms = std::sqrt(sq / static_cast<double>(n));
      const json& ax = sum["axes"][a];
      EXPECT_EQ(n, ax["tracking_samples"].get<std::int64_t>()) << a;
      EXPECT_NEAR(rms, ax["rmse_um"].get<double>(), 1e-9 * rms) << a;
      EXPECT_NEAR(mx, ax["max_error_um"].get<double>(), 1e-12) << a;
      EXPECT_EQ(fin.tracking_samples[a], n) << a;
      EXPECT_NEAR(fin.rmse_um[a], rms, 1e-9 * rms) << a;
      EXPECT_EQ(fin.control_mode[a], "feedforward");
    }
  }
  // the plot reads the per-axis trace: each axis's statistics, and the raster's error image
  const std::string png = tmp("xy-raster.png"), decoded = tmp("xy-decoded.json");
  ASSERT_EQ(sh(q(PIHYST_VENV_PYTHON) + " " + q(kSource + "/python/ffctl_plot.py") + " " + q(log) + " --types " +
               q(std::string(PIHYST_LCM_PY_DIR)) + " --raster-png " + q(png) + " > " + q(decoded)),
            0);
  const json dec = json::parse(slurp(decoded), nullptr, false);
  ASSERT_TRUE(dec.contains("axes")) << dec.dump();
  ASSERT_EQ(dec["axes"].size(), 2u);
  for (std::size_t a = 0; a < 2; ++a) {
    EXPECT_EQ(dec["axes"][a]["name"], a == 0 ? "x" : "y");
    EXPECT_NEAR(dec["axes"][a]["rmse_um"].get<double>(), sum["axes"][a]["rmse_um"].get<double>(),
                1e-9 * sum["axes"][a]["rmse_um"].get<double>());
  }
  EXPECT_EQ(dec["raster"]["fast_axis"], "x");
  EXPECT_EQ(dec["raster"]["slow_axis"], "y");
  EXPECT_GT(std::filesystem::file_size(png), 10000u);
}

// What docs/ffctl.md lists comes from the code: the program prints the library's tables.
TEST(Ffctl, ListsConfigKeysSummaryKeysAndTraceFlags) {
  const std::string out = tmp("lists.txt");
  ASSERT_EQ(sh(q(PIHYST_FFCTL) + " --list-config-keys > " + q(out)), 0);
  std::string want;
  for (const auto& k : pihyst::ffctl::config_keys()) {
    want += k.name + "\t" + pihyst::ffctl::config_key_type_name(k.type);
    if (k.type == pihyst::ffctl::ConfigKey::Type::integer)
      want += " in [" + std::to_string(k.min) + ", " + std::to_string(k.max) + "]";
    want += "\t" + k.when + "\n";
  }
  EXPECT_EQ(slurp(out), want);
  EXPECT_NE(want.find("backend.sim.dac_bits\tinteger in [2, 24]\t\n"), std::string::npos) << want;
  EXPECT_NE(want.find("trajectory.seed\tinteger in [0, 4611686018427387904]\ttrajectory.kind = \"ramps\"\n"),
            std::string::npos);

  ASSERT_EQ(sh(q(PIHYST_FFCTL) + " --list-summary-keys > " + q(out)), 0);
  want.clear();
  for (const std::string& k : pihyst::ffctl::summary_keys()) want += k + "\n";
  EXPECT_EQ(slurp(out), want);
  for (const char* k : {"samples\n", "rmse_um\n", "latency_us.p999\n", "fault_events[].t_s\n", "preview.reversals\n",
                        "driver.fault\n", "driver.frames_rx\n", "weights_held_samples\n", "method\n"})
    EXPECT_NE(want.find(k), std::string::npos) << k;

  // a real run's summary (simulated plant, singularity-free) has exactly the listed keys
  // but the preview's, the CAN driver's, the hold drift's (step trajectories only) and the
  // cpu_dma_latency warning (only on a refusal; this run asks for none: loop.realtime = false)
  // and the log error (only when lcm.log_file could not be written) and the per-axis
  // statistics (axes[] and the per-axis trace counts: a loop of more than one axis only) and
  // the real-time hint (only after an overrun) and the analog channels (channels[]: a DAQ
  // backend only)
  const std::string json_out = tmp("lists.json");
  ASSERT_EQ(sh(q(PIHYST_FFCTL) + " --duration 0.05 --lcm-url '' --summary json > " + q(json_out) + " 2>/dev/null"), 0);
  const json run = json::parse(slurp(json_out));
  std::set<std::string> listed, got;
  for (const std::string& k : pihyst::ffctl::summary_keys())
    if (k.rfind("preview.", 0) != 0 && k.rfind("driver.", 0) != 0 && k.rfind("fault_events[]", 0) != 0 &&
        k.rfind("hold_drift", 0) != 0 && k.rfind("axes[]", 0) != 0 && k.rfind("channels[]", 0) != 0 &&
        k.rfind("axis_trace_", 0) != 0 && k != "cpu_dma_latency_warning" &&
        k != "log_error" && k != "realtime_hint")
      listed.insert(k);
  listed.insert("fault_events");  // an empty array in a run without faults
  for (const auto& [k, v] : run.items()) {
    if (v.is_object())
      for (const auto& [k2, v2] : v.items()) got.insert(k + "." + k2);
    else
      got.insert(k);
  }
  // realtime_hint: present exactly when this run missed a deadline (the machine's load decides)
  EXPECT_EQ(got.erase("realtime_hint") == 1, run.at("overruns").get<std::uint64_t>() > 0);
  EXPECT_EQ(got, listed);
  const std::vector<std::string> all_keys = pihyst::ffctl::summary_keys();
  for (const std::string k : {"hold_drift_um", "hold_drift_max_um"})
    EXPECT_NE(std::find(all_keys.begin(), all_keys.end(), k), all_keys.end()) << k;

  // a step trajectory's summary has the hold drift: one entry per hold of the trajectory
  // (configs/creep.toml has two: 0 um for 0.5 s, then 10 um), null for a hold not yet
  // reached or shorter than its two 10 ms windows, and the largest magnitude
  const std::string steps_out = tmp("lists-steps.json");
  ASSERT_EQ(sh(q(PIHYST_FFCTL) + " --config " + q(kSource + "/configs/creep.toml") +
               " --duration 0.05 --lcm-url '' --summary json > " + q(steps_out) + " 2>/dev/null"), 0);
  const json steps = json::parse(slurp(steps_out));
  ASSERT_TRUE(steps.contains("hold_drift_um") && steps["hold_drift_um"].is_array()) << steps.dump();
  ASSERT_EQ(steps["hold_drift_um"].size(), 2u) << steps.dump();
  EXPECT_TRUE(steps["hold_drift_um"][0].is_null() && steps["hold_drift_um"][1].is_null()) << steps.dump();
  EXPECT_TRUE(steps.contains("hold_drift_max_um")) << steps.dump();

  ASSERT_EQ(sh(q(PIHYST_FFCTL) + " --list-trace-flags > " + q(out)), 0);
  const std::string flags = slurp(out);
  EXPECT_EQ(flags.substr(0, flags.find('\n')), "0\t1\ttracking");
  EXPECT_NE(flags.find("\n15\t32768\tweights_held\n"), std::string::npos) << flags;
  EXPECT_NE(flags.find("\n17\t131072\treading_lags\n"), std::string::npos) << flags;
  EXPECT_NE(flags.find("\n18\t262144\tstop_cut\n"), std::string::npos) << flags;
  EXPECT_NE(flags.find("\n19\t524288\trate_beyond_range\n"), std::string::npos) << flags;
  EXPECT_EQ(std::count(flags.begin(), flags.end(), '\n'), 20);
}

}  // namespace

namespace {

pihyst_lcm::command_t command(const std::string& action, const std::string& kind = "") {
  pihyst_lcm::command_t c{};
  c.utime = 0;
  c.sequence = 1;
  c.action = action;
  c.kind = kind;
  c.frequency_hz = 0;
  c.z_min_um = 0;
  c.z_max_um = 0;
  c.velocity_min_um_s = 0;
  c.velocity_max_um_s = 0;
  c.seed = 0;
  c.offset_um = 0;
  c.n_components = 0;
  c.turnaround = 0;
  return c;
}

TEST(FfctlCommands, ValidatedFieldByField) {
  auto tri = command("trajectory", "triangle");
  tri.frequency_hz = 2.0;
  tri.z_min_um = 1.0;
  tri.z_max_um = 10.0;
  TrajectorySpec spec;
  EXPECT_EQ(pihyst::lcm::validate_command(tri, &spec), "");
  EXPECT_EQ(spec.kind, TrajectoryKind::triangle);
  EXPECT_EQ(spec.triangle.turnaround, 0.0);
  auto rounded = tri;  // a rounded triangle, as trajectory.turnaround in the file
  rounded.turnaround = 0.8;
  EXPECT_EQ(pihyst::lcm::validate_command(rounded, &spec), "");
  EXPECT_EQ(spec.triangle.turnaround, 0.8);
  rounded.turnaround = 1.5;
  EXPECT_EQ(pihyst::lcm::validate_command(rounded, nullptr).rfind("command.turnaround = 1.5: ", 0), 0u)
      << pihyst::lcm::validate_command(rounded, nullptr);
  EXPECT_EQ(pihyst::lcm::validate_command(command("arm"), nullptr), "");
  EXPECT_EQ(pihyst::lcm::validate_command(command("fire"), nullptr),
            "command.action = \"fire\": must be \"arm\", \"disarm\" or \"trajectory\"");
  EXPECT_EQ(pihyst::lcm::validate_command(command("trajectory", "csv"), nullptr),
            "command.kind = \"csv\": must be \"triangle\", \"ramps\" or \"sines\" (csv only from the config file)");
  auto bad_f = tri;
  bad_f.frequency_hz = std::nan("");
  EXPECT_EQ(pihyst::lcm::validate_command(bad_f, nullptr), "command.frequency_hz = nan: must be a number in [1e-06, 50000] Hz");
  auto bad_range = tri;
  bad_range.z_max_um = 0.5;
  EXPECT_EQ(pihyst::lcm::validate_command(bad_range, nullptr), "command.z_max_um = 0.5: must be > z_min_um");
  auto sines = command("trajectory", "sines");
  sines.n_components = 0;
  EXPECT_EQ(pihyst::lcm::validate_command(sines, nullptr),
            "command.n_components = 0: must be in [1, 16] (the number of sines of kind \"sines\"; 0 for other commands)");
  sines.n_components = 1;
  sines.offset_um = 5;
  sines.amplitudes_um = {2.0};
  sines.frequencies_hz = {-1.0};
  sines.phases_rad = {0.0};
  EXPECT_EQ(pihyst::lcm::validate_command(sines, nullptr), "command.frequencies_hz[0] = -1: must be a number in [1e-06, 50000] Hz");
  auto ramps = command("trajectory", "ramps");
  ramps.seed = -4;
  EXPECT_EQ(pihyst::lcm::validate_command(ramps, nullptr), "command.seed = -4: must be >= 0");
}

// Commands over the live bus (memq, in process): disarm ramps to the safe output, a
// bad command is refused and counted, arm resumes, a trajectory command switches.
TEST(FfctlCommands, ArmDisarmAndTrajectoryOverTheBus) {
  FfctlConfig cfg = embedded_default_config();
  cfg.lcm.url = "memq://";
  cfg.lcm.commands = true;
  FfctlRunner runner(cfg);
  lcm::LCM* bus = runner.publisher()->live();
  ASSERT_NE(bus, nullptr);
  runner.start();
  auto wait_state = [&](LoopState s) {
    for (int i = 0; i < 400 && runner.loop().state() != s; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    return runner.loop().state() == s;
  };
  auto send = [&](const pihyst_lcm::command_t& c) {
    const auto before = runner.publisher()->commands_accepted() + runner.publisher()->commands_rejected();
    ASSERT_EQ(bus->publish("PIHYST_COMMAND", &c), 0);
    for (int i = 0; i < 400; ++i) {
      if (runner.publisher()->commands_accepted() + runner.publisher()->commands_rejected() > before) return;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    ADD_FAILURE() << "command not handled";
  };
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  send(command("disarm"));
  EXPECT_TRUE(wait_state(LoopState::disarmed));
  send(command("launch"));
  EXPECT_EQ(runner.publisher()->commands_rejected(), 1u);
  EXPECT_EQ(runner.publisher()->last_command_error(),
            "command.action = \"launch\": must be \"arm\", \"disarm\" or \"trajectory\"");
  send(command("arm"));
  EXPECT_TRUE(wait_state(LoopState::running));
  auto tri = command("trajectory", "triangle");
  tri.frequency_hz = 1.0;
  tri.z_min_um = 1.0;
  tri.z_max_um = 12.0;
  send(tri);
  for (int i = 0; i < 400 && runner.loop().trajectory_pending(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_FALSE(runner.loop().trajectory_pending());
  runner.request_stop();
  const FfctlSummary s = runner.finish();
  EXPECT_EQ(s.commands_accepted, 3u);
  EXPECT_EQ(s.commands_rejected, 1u);
  EXPECT_EQ(s.loop.faults, 0u);
  EXPECT_EQ(s.trace_published + s.loop.trace_dropped, s.loop.samples);
}

}  // namespace

namespace {

// Inside a user namespace (root there, no CAP_SYS_NICE outside) SCHED_FIFO is refused:
// ffctl must say so and exit 2 rather than run without real-time scheduling.
TEST(Ffctl, RefusedRealtimeSchedulingIsAConfigurationError) {
  if (sh("unshare -r true 2>/dev/null") != 0) GTEST_SKIP() << "unshare -r is not permitted here (user namespaces off)";
  const std::string cfg = write_config("rt.toml", "", "realtime = false", "realtime = true");
  const std::string err = tmp("rt.err");
  EXPECT_EQ(sh("unshare -r " + q(PIHYST_FFCTL) + " --config " + q(cfg) + " --duration 0.1 2> " + q(err)), 2);
  EXPECT_NE(slurp(err).find("loop.realtime = true: SCHED_FIFO priority 50 refused: Operation not permitted"),
            std::string::npos)
      << slurp(err);
}

// --realtime asks for SCHED_FIFO and mlockall: refused without the capabilities, exit 2
// naming the one refused first (mlockall runs first; a user namespace may allow it).
TEST(Ffctl, RealtimeFlagSetsSchedFifoAndMemoryLocking) {
  if (sh("unshare -r true 2>/dev/null") != 0) GTEST_SKIP() << "unshare -r is not permitted here (user namespaces off)";
  const std::string err = tmp("rtflag.err");
  EXPECT_EQ(sh("unshare -r " + q(PIHYST_FFCTL) + " --realtime --duration 0.1 2> " + q(err)), 2);
  const std::string e = slurp(err);
  EXPECT_TRUE(e.find("loop.realtime = true: SCHED_FIFO priority 50 refused") != std::string::npos ||
              e.find("loop.lock_memory = true: mlockall failed") != std::string::npos)
      << e;
}

// The summary's overrun_note and realtime_hint, for the cases they tell apart (built by
// hand: a real run's overruns depend on the machine's load).
TEST(FfctlSummaryNotes, OverrunsAreExplainedInWords) {
  FfctlSummary s;
  s.loop.samples = 30010;
  EXPECT_EQ(overrun_note(s), "no deadline missed: every sample ran within its period");
  EXPECT_EQ(realtime_hint(s), "");
  json j = summary_json(s);
  EXPECT_EQ(j["overrun_note"], overrun_note(s));
  EXPECT_FALSE(j.contains("realtime_hint"));
  EXPECT_TRUE(j.contains("overruns") && j.contains("catch_up") && j.contains("rmse_um"));  // the existing keys stay

  // The main job's loaded two-core run: catch-up, simulated plant, an ordinary thread.
  s.loop.overruns = 368;
  s.loop.catch_up_samples = 412;
  s.loop.catch_up_max_us = 1512.34;
  const std::string n = overrun_note(s), h = realtime_hint(s);
  EXPECT_NE(n.find("missed 368 of 30010 deadlines (1.23 %)"), std::string::npos) << n;
  EXPECT_NE(n.find("No set-point was skipped"), std::string::npos) << n;
  EXPECT_NE(n.find("412 samples ran back to back, late by up to 1512.3 us"), std::string::npos) << n;
  EXPECT_NE(n.find("are those of an on-time run"), std::string::npos) << n;
  EXPECT_NE(n.find("no --realtime"), std::string::npos) << n;
  for (const char* w : {"--realtime", "CAP_SYS_NICE", "CAP_IPC_LOCK", "setcap cap_sys_nice,cap_ipc_lock+ep", "isolcpus",
                        "loop.cpu", "docs/ffctl.md", "Running in real time"})
    EXPECT_NE(h.find(w), std::string::npos) << w << " missing from: " << h;
  j = summary_json(s);
  EXPECT_EQ(j["overrun_note"], n);
  EXPECT_EQ(j["realtime_hint"], h);
  EXPECT_EQ(j["overruns"].get<int>(), 368);

  // A device: the late commands are in the tracking numbers.
  s.backend = pihyst::ffctl::BackendKind::can;
  EXPECT_NE(overrun_note(s).find("include that lateness"), std::string::npos) << overrun_note(s);
  EXPECT_EQ(overrun_note(s).find("on-time run"), std::string::npos) << overrun_note(s);

  // skip: set-points never commanded, said so; no catch-up wording.
  s.backend = pihyst::ffctl::BackendKind::sim;
  s.overrun_policy = OverrunPolicy::skip;
  s.loop.skipped_periods = 700;
  EXPECT_NE(overrun_note(s).find("700 periods were skipped"), std::string::npos) << overrun_note(s);
  EXPECT_EQ(overrun_note(s).find("No set-point was skipped"), std::string::npos) << overrun_note(s);

  // Already real time and pinned: the hint says only where to read on.
  s.realtime = s.lock_memory = true;
  s.cpu = 1;
  EXPECT_EQ(realtime_hint(s).find("--realtime"), std::string::npos) << realtime_hint(s);
  EXPECT_EQ(realtime_hint(s).find("isolcpus"), std::string::npos) << realtime_hint(s);
  EXPECT_NE(realtime_hint(s).find("Running in real time"), std::string::npos) << realtime_hint(s);
  EXPECT_NE(overrun_note(s).find("ran with SCHED_FIFO"), std::string::npos) << overrun_note(s);
}

// The stderr lines say what the JSON says: the clamped count in the one-line summary (and
// a line of its own when there were some), the overrun note always. Set-points above the
// model's reachable 15.368 um (within the 10 % margin) are clamped.
TEST(Ffctl, StderrNamesClampedSamplesAndExplainsOverruns) {
  const std::string cfg = write_config("clamp.toml", "", "z_max_um = 15.368", "z_max_um = 16.5");
  const std::string out = tmp("clamp.out"), err = tmp("clamp.err");
  ASSERT_EQ(sh(q(PIHYST_FFCTL) + " --config " + q(cfg) + " --duration 0.3 --summary json > " + q(out) + " 2> " + q(err)), 0)
      << slurp(err);
  const json s = json::parse(slurp(out), nullptr, false);
  ASSERT_FALSE(s.is_discarded()) << slurp(out);
  const auto clamped = s["clamped_samples"].get<std::uint64_t>();
  EXPECT_GT(clamped, 50u);
  const std::string e = slurp(err);
  EXPECT_NE(e.find(" overruns, " + std::to_string(clamped) + " clamped, 0 faults"), std::string::npos) << e;
  EXPECT_NE(e.find("ffctl: clamped: " + std::to_string(clamped) + " commands were clamped to the model's input range [0, 10] V"),
            std::string::npos)
      << e;
  EXPECT_NE(e.find("ffctl: overruns: " + s["overrun_note"].get<std::string>() + "\n"), std::string::npos) << e;
  EXPECT_EQ(s.contains("realtime_hint"), s["overruns"].get<int>() > 0);
}

// The main job's plot: the compensated run and the uncompensated baseline (both shipped
// configurations, as main.sh runs them) drawn together; the JSON's window statistics are
// over the window plotted, the zoom lies inside it where the two measured curves differ.
TEST(Ffctl, PlotDrawsTheBaselineBesideTheCompensatedRun) {
  const std::string comp = tmp("plot-comp.lcmlog"), lin = tmp("plot-lin.lcmlog"), png = tmp("plot.png");
  for (const auto& [cfg, log] : {std::pair{"sim.toml", comp}, std::pair{"sim-linear.toml", lin}})
    ASSERT_EQ(sh(q(PIHYST_FFCTL) + " --config " + q(kSource + "/configs/" + cfg) + " --duration 0.4 --lcm-log " + q(log) +
                 " > /dev/null 2>&1"),
              0)
        << cfg;
  if (!fs::exists(PIHYST_VENV_PYTHON)) FAIL() << PIHYST_VENV_PYTHON << " is missing: scripts/setup.sh creates the venv";
  const std::string out = tmp("plot.json");
  ASSERT_EQ(sh(q(PIHYST_VENV_PYTHON) + " " + q(kSource + "/python/ffctl_plot.py") + " " + q(comp) + " --baseline " + q(lin) +
               " --types " + q(PIHYST_LCM_PY_DIR) + " --png " + q(png) + " --from 0.05 --to 0.3 > " + q(out)),
            0);
  const json j = json::parse(slurp(out), nullptr, false);
  ASSERT_FALSE(j.is_discarded()) << slurp(out);
  EXPECT_GT(fs::file_size(png), 20000u);
  const json& w = j["window"];
  const json& bw = j["baseline"]["window"];
  EXPECT_EQ(w["from_s"].get<double>(), 0.05);
  EXPECT_EQ(w["to_s"].get<double>(), 0.3);
  // 0.05..0.3 s at 10 kHz: 2501 samples (one fewer where an end rounds out), all tracking, in both runs
  EXPECT_NEAR(w["tracking_samples"].get<int>(), 2500.5, 1.0);
  EXPECT_NEAR(bw["tracking_samples"].get<int>(), 2500.5, 1.0);
  EXPECT_LT(w["tracking_samples"].get<int>(), j["tracking_samples"].get<int>());
  EXPECT_LT(w["rmse_um"].get<double>(), 0.06);
  EXPECT_GT(bw["rmse_um"].get<double>(), 10 * w["rmse_um"].get<double>());
  EXPECT_GE(bw["max_error_um"].get<double>(), bw["rmse_um"].get<double>());
  const json& z = j["zoom"];
  EXPECT_GE(z["from_s"].get<double>(), 0.05);
  EXPECT_LE(z["to_s"].get<double>(), 0.3 + 1e-12);
  EXPECT_NEAR(z["to_s"].get<double>() - z["from_s"].get<double>(), 0.25 / 12, 1e-9);
  EXPECT_GE(z["at_s"].get<double>(), z["from_s"].get<double>());
  EXPECT_LE(z["at_s"].get<double>(), z["to_s"].get<double>());
  // the largest difference of the measured curves is about the baseline's largest error
  EXPECT_GT(z["largest_difference_um"].get<double>(), 0.8 * bw["max_error_um"].get<double>());
  EXPECT_LT(z["largest_difference_um"].get<double>(), bw["max_error_um"].get<double>() + 0.3);
}

// configs/sim-linear.toml, the main job's uncompensated baseline, is configs/sim.toml with
// another [model] (comments aside), and the compensator gains what the plot claims: on the
// same plant and triangle (off-line, no clock) the straight-line inverse tracks far worse.
TEST(Ffctl, LinearBaselineDiffersFromSimTomlOnlyInTheModel) {
  auto significant = [](const std::string& path) {
    std::istringstream in(slurp(path));
    std::vector<std::string> lines;
    bool in_model = false;
    for (std::string l; std::getline(in, l);) {
      if (const auto h = l.find('#'); h != std::string::npos) l.erase(h);
      while (!l.empty() && (l.back() == ' ' || l.back() == '\r')) l.pop_back();
      if (l.empty()) continue;
      if (l.front() == '[') in_model = l == "[model]";
      if (!in_model) lines.push_back(l);
    }
    return lines;
  };
  EXPECT_EQ(significant(kSource + "/configs/sim-linear.toml"), significant(kSource + "/configs/sim.toml"));

  auto rms = [](const std::string& path) {
    FfctlConfig cfg = load_ffctl_config(path);
    cfg.lcm.enabled = false;
    cfg.loop.paced = false;
    cfg.loop.max_samples = 5000;  // 0.5 s: four triangle periods
    FfctlRunner r(std::move(cfg));
    r.start();
    return r.finish().loop;
  };
  const LoopStats comp = rms(kSource + "/configs/sim.toml"), lin = rms(kSource + "/configs/sim-linear.toml");
  EXPECT_EQ(comp.tracking_samples, lin.tracking_samples);  // samples differ by the stop ramp from different voltages
  EXPECT_LT(comp.rmse_um, 0.06);
  EXPECT_GT(lin.rmse_um, 10 * comp.rmse_um) << "linear " << lin.rmse_um << " um, compensated " << comp.rmse_um << " um";
  // docs/ffctl.md and numbers.md: about 0.82 um rms, max 1.36 um (the hysteresis the inverse removes)
  EXPECT_NEAR(lin.rmse_um, 0.82, 0.04);
  EXPECT_NEAR(lin.max_error_um, 1.36, 0.08);
  EXPECT_EQ(lin.faults, 0u);
}

}  // namespace

namespace {

// The stop after SIGTERM on a slow ramp (10 V/s: up to 1 s from 10 V), and a second
// SIGTERM 30 ms after the first. The second either cuts the ramp (stop.end
// "second_request") or arrives after the ramp ended ("ramp"): a race, both accepted.
// Either way the process exits 0, well within a generous bound, with the D/A at the safe
// output, and the stop took at most safety.max_stop_s (1 s default) of loop time.
void stop_with_signals(const std::string& name, int signals) {
  const std::string cfg = write_config(name + ".toml", "", "ramp_rate_v_per_s = 100.0", "ramp_rate_v_per_s = 10.0");
  const std::string log = tmp(name + ".lcmlog"), out = tmp(name + ".out"), err = tmp(name + ".err");
  Child c({PIHYST_FFCTL, "--config", cfg, "--summary", "json", "--lcm-log", log}, out, err);
  std::this_thread::sleep_for(std::chrono::milliseconds(600));
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(::kill(c.pid(), SIGTERM), 0);
  if (signals > 1) {
    std::this_thread::sleep_for(std::chrono::milliseconds(30));
    (void)::kill(c.pid(), SIGTERM);  // may find the process gone: that is the other outcome
  }
  ASSERT_EQ(c.wait(), 0) << slurp(err);
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(wall_s, 30.0);  // generous: the bound is 1 s of loop time (timing is not asserted tighter)
  const json s = json::parse(slurp(out), nullptr, false);
  ASSERT_FALSE(s.is_discarded()) << slurp(out);
  EXPECT_EQ(s["final_state"], "stopped");
  const std::string end = s["stop"]["end"].get<std::string>();
  if (signals == 1) EXPECT_EQ(end, "ramp");
  else EXPECT_TRUE(end == "ramp" || end == "second_request") << end;
  EXPECT_LE(s["stop"]["s"].get<double>(), 1.0 + 1e-9);
  const auto log_data = pihyst::test::read_trace_log(log);
  ASSERT_TRUE(log_data.opened);
  ASSERT_FALSE(log_data.command_v.empty());
  EXPECT_EQ(log_data.command_v.back(), 0.0);  // safety.safe_output_v
  const bool cut = (log_data.flags.back() & trace_stop_cut) != 0;
  EXPECT_EQ(cut, end == "second_request");
}

TEST(FfctlStop, SigtermRampsToTheSafeOutputWithinMaxStopS) { stop_with_signals("stop1", 1); }
TEST(FfctlStop, SecondSigtermEndsTheRampAtOnceAtTheSafeOutput) { stop_with_signals("stop2", 2); }

}  // namespace

namespace {

// ---- one validation for a trajectory, whatever its source; the stop ramp; messages ----

// A runner on the embedded configuration with commands over memq, and a synchronous send.
struct CommandRun {
  FfctlRunner runner;
  lcm::LCM* bus;
  explicit CommandRun(FfctlConfig cfg) : runner(std::move(cfg)), bus(runner.publisher()->live()) {}
  static FfctlConfig config() {
    FfctlConfig cfg = embedded_default_config();
    cfg.lcm.url = "memq://";
    cfg.lcm.commands = true;
    return cfg;
  }
  // Sends and waits until the publisher has counted it; returns its refusal ("" if taken).
  std::string send(const pihyst_lcm::command_t& c) {
    auto* p = runner.publisher();
    const auto rejected = p->commands_rejected(), before = p->commands_accepted() + rejected;
    EXPECT_EQ(bus->publish("PIHYST_COMMAND", &c), 0);
    for (int i = 0; i < 1000; ++i) {
      if (p->commands_accepted() + p->commands_rejected() > before)
        return p->commands_rejected() > rejected ? p->last_command_error() : std::string();
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    ADD_FAILURE() << "command not handled";
    return "(not handled)";
  }
};

// A trajectory command addressed to one axis of an [[axis]] file switches that axis alone
// (its per-axis trace flags the switch, the other axis's does not), checked against that
// axis's model; an unknown axis and an axis on disarm are refused, naming the axes.
TEST(FfctlCommands, ATrajectoryCommandDrivesTheAxisItNames) {
  // two axes running triangles (a raster's halves are not changed at run time: below)
  const std::string model = kSource + "/configs/models/sim-identified-rate.toml";
  std::string text = "[backend]\nkind = \"sim\"\n\n[loop]\nrate_hz = 10000.0\n\n[lcm]\nenabled = true\nurl = \"\"\n\n";
  for (const char* name : {"x", "y"})
    text += std::string("[[axis]]\nname = \"") + name + "\"\n[axis.model]\nfile = \"" + model +
            "\"\n[axis.trajectory]\nkind = \"triangle\"\nfrequency_hz = 8.0\nz_min_um = 2.0\nz_max_um = 12.0\n\n";
  FfctlConfig cfg = parse_ffctl_config(text, "xy.toml", kSource + "/configs");
  cfg.lcm.url = "memq://";
  cfg.lcm.commands = true;
  CommandRun run(std::move(cfg));
  ASSERT_NE(run.bus, nullptr);
  struct Seen {  // written on the publisher thread (LCM's callbacks), read here
    std::mutex m;
    std::array<int, 2> switches{};  // samples flagged trajectory_switch, per axis
  } seen_by;
  run.bus->subscribeFunction<pihyst_lcm::axis_trace_batch_t, Seen*>(
      "PIHYST_AXIS_TRACE",
      [](const lcm::ReceiveBuffer*, const std::string&, const pihyst_lcm::axis_trace_batch_t* b, Seen* s) {
        std::lock_guard<std::mutex> g(s->m);
        for (std::size_t a = 0; a < 2 && a < b->flags.size(); ++a)
          for (int f : b->flags[a]) s->switches[a] += (f & trace_trajectory_switch) ? 1 : 0;
      },
      &seen_by);
  run.runner.start();
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  auto tri = command("trajectory", "triangle");
  tri.frequency_hz = 2.0;
  tri.z_min_um = 2.0;
  tri.z_max_um = 10.0;
  tri.axis = "z";
  EXPECT_EQ(run.send(tri), "command.axis = \"z\": no such axis (the loop's axes: \"x\", \"y\"; \"\" is the first)");
  auto dis = command("disarm");
  dis.axis = "y";
  EXPECT_EQ(run.send(dis), "command.axis = \"y\": disarm acts on every axis (the loop arms and disarms as one); leave axis \"\"");
  tri.axis = "y";
  tri.z_max_um = 40.0;  // beyond axis y's model
  EXPECT_EQ(run.send(tri).rfind("command.z_max_um = 40: set-points 2..40 um leave the model's reachable range [", 0), 0u);
  tri.z_max_um = 10.0;
  EXPECT_EQ(run.send(tri), "");
  // the switch reaches the log's axis y, not axis x
  bool seen = false;
  for (int i = 0; i < 400 && !seen; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    std::lock_guard<std::mutex> g(seen_by.m);
    seen = seen_by.switches[1] > 0;
  }
  run.runner.request_stop();
  const FfctlSummary sum = run.runner.finish();
  std::lock_guard<std::mutex> g(seen_by.m);
  EXPECT_EQ(seen_by.switches[1], 1) << "axis y's trajectory did not switch once";
  EXPECT_EQ(seen_by.switches[0], 0) << "axis x switched too";
  EXPECT_EQ(sum.commands_accepted, 1u);
  EXPECT_EQ(sum.commands_rejected, 3u);
}

// A raster's halves are not changed at run time, by an LCM command as by SIGHUP.
TEST(FfctlCommands, ARasterAxisRefusesATrajectoryCommand) {
  FfctlConfig cfg = parse_ffctl_config(pihyst::test::config_text("xy-raster.toml"), "xy-raster.toml", kSource + "/configs");
  cfg.lcm.url = "memq://";
  cfg.lcm.commands = true;
  CommandRun run(std::move(cfg));
  ASSERT_NE(run.bus, nullptr);
  run.runner.start();
  auto tri = command("trajectory", "triangle");
  tri.frequency_hz = 2.0;
  tri.z_min_um = 2.0;
  tri.z_max_um = 10.0;
  tri.axis = "y";
  EXPECT_EQ(run.send(tri).rfind("command.kind = \"triangle\": axis y runs half of a raster", 0), 0u);
  run.runner.request_stop();
  (void)run.runner.finish();
}

TEST(FfctlCommands, TrajectoryCommandsGetTheFilesReachableRangeCheck) {
  CommandRun run(CommandRun::config());
  ASSERT_NE(run.bus, nullptr);
  run.runner.start();
  // the example: a triangle from -50 to 5 um on the embedded 0.5..15.4 um model
  auto tri = command("trajectory", "triangle");
  tri.frequency_hz = 2.0;
  tri.z_min_um = -50.0;
  tri.z_max_um = 5.0;
  const std::string e1 = run.send(tri);
  EXPECT_EQ(e1.rfind("command.z_min_um = -50: set-points -50..5 um leave the model's reachable range [", 0), 0u) << e1;
  EXPECT_EQ(e1.find("trajectory."), std::string::npos) << "a config-file key in a command's refusal: " << e1;
  // another instance: sines above the range (the field is the command's amplitudes_um)
  auto sines = command("trajectory", "sines");
  sines.n_components = 1;
  sines.offset_um = 30.0;
  sines.amplitudes_um = {5.0};
  sines.frequencies_hz = {3.0};
  sines.phases_rad = {0.0};
  const std::string e2 = run.send(sines);
  EXPECT_EQ(e2.rfind("command.amplitudes_um = 35: set-points 25..35 um leave the model's reachable range [", 0), 0u) << e2;
  // and ramps above it
  auto ramps = command("trajectory", "ramps");
  ramps.z_min_um = 1.0;
  ramps.z_max_um = 40.0;
  ramps.velocity_min_um_s = 10.0;
  ramps.velocity_max_um_s = 100.0;
  const std::string e3 = run.send(ramps);
  EXPECT_EQ(e3.rfind("command.z_max_um = 40: set-points 1..40 um leave the model's reachable range [", 0), 0u) << e3;
  // the sampling check's refusal names the command's field too, not trajectory.frequency_hz
  auto fast = tri;
  fast.z_min_um = 1.0;
  fast.frequency_hz = 6000.0;
  EXPECT_EQ(run.send(fast), "command.frequency_hz = 6000: must be at most half the loop rate (5000 Hz at loop.rate_hz = 10000)");
  // a ramps command has no min_swing_um: its refusal names what the command sets
  auto steep = ramps;
  steep.z_max_um = 12.0;
  steep.velocity_max_um_s = 1e6;
  EXPECT_EQ(run.send(steep),
            "command.velocity_max_um_s = 1000000: must be at most the shortest swing min(1, (z_max_um - z_min_um) / 4) um x "
            "loop.rate_hz = 10000 um/s (the shortest ramp must last one loop period at loop.rate_hz = 10000)");
  // a reachable one is taken: the check refuses what it must, not everything
  auto ok = tri;
  ok.z_min_um = 1.0;
  ok.z_max_um = 12.0;
  EXPECT_EQ(run.send(ok), "");
  // the file/SIGHUP path refuses the same trajectory through the same function
  TrajectorySpec spec;
  ASSERT_EQ(pihyst::lcm::validate_command(tri, &spec), "");
  try {
    run.runner.check_trajectory(spec);
    ADD_FAILURE() << "check_trajectory took the unreachable triangle";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("trajectory.z_min_um = -50: set-points -50..5 um leave", 0), 0u) << e.what();
  }
  run.runner.request_stop();
  const FfctlSummary s = run.runner.finish();
  EXPECT_EQ(s.commands_rejected, 5u);
  EXPECT_EQ(s.commands_accepted, 1u);
}

TEST(FfctlCommands, CommandsDuringTheStopRampAreRefusedAndCounted) {
  FfctlConfig cfg = CommandRun::config();
  cfg.loop.safety.ramp_rate_v_per_s = 10.0;  // a ramp that lasts (up to 1 s from 10 V)
  CommandRun run(std::move(cfg));
  run.runner.start();
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  run.runner.request_stop();  // from here on the loop ramps: nothing more is taken
  EXPECT_EQ(run.send(command("arm")), "command.action = \"arm\": refused, ffctl is stopping (ramping to the safe output)");
  auto tri = command("trajectory", "triangle");
  tri.frequency_hz = 1.0;
  tri.z_min_um = 1.0;
  tri.z_max_um = 12.0;
  EXPECT_EQ(run.send(tri), "command.action = \"trajectory\": refused, ffctl is stopping (ramping to the safe output)");
  const FfctlSummary s = run.runner.finish();
  EXPECT_EQ(s.commands_rejected, 2u);
  EXPECT_EQ(s.commands_accepted, 0u);
  EXPECT_EQ(s.loop.final_state, LoopState::stopped);
}

TEST(FfctlCommands, RefusalsEscapeNulAndControlBytesAsTheCliDoes) {
  auto c = command(std::string("fi\0re", 5));
  EXPECT_EQ(pihyst::lcm::validate_command(c, nullptr), "command.action = \"fi\\0re\": must be \"arm\", \"disarm\" or \"trajectory\"");
  auto k = command("trajectory", std::string("tri\x1b[2J\0", 8));
  EXPECT_EQ(pihyst::lcm::validate_command(k, nullptr),
            "command.kind = \"tri\\x1b[2J\\0\": must be \"triangle\", \"ramps\" or \"sines\" (csv only from the config file)");
}

// ---- a stop request always stops, also before the loop runs ----

// True once `pid`'s main thread blocks SIGINT, SIGTERM and SIGHUP (ffctl's first act):
// from then on a signal is a stop request, not the default action. Not a timing guess.
bool signals_taken(pid_t pid) {
  for (int i = 0; i < 1000; ++i) {
    std::ifstream st("/proc/" + std::to_string(pid) + "/status");
    std::string line;
    while (std::getline(st, line))
      if (line.rfind("SigBlk:", 0) == 0) {
        const unsigned long long mask = std::stoull(line.substr(7), nullptr, 16);
        const unsigned long long want = (1ull << (SIGINT - 1)) | (1ull << (SIGTERM - 1)) | (1ull << (SIGHUP - 1));
        if ((mask & want) == want) return true;
      }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

// ffctl with a unix: CAN transport it keeps retrying for connect_timeout_s = 600 s: a
// stop must end it at once, exit 0, leave no log; bound generous for a loaded machine.
void stop_while_connecting(const std::string& name, int sig, bool full_listener) {
  const std::string sock = tmp(name + ".sock");
  fs::remove(sock);
  int listener = -1, queued = -1;
  if (full_listener) {
    // a device that listens but never accepts, its queue full: connect() would block
    listener = ::socket(AF_UNIX, SOCK_SEQPACKET, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strncpy(a.sun_path, sock.c_str(), sizeof a.sun_path - 1);
    ASSERT_EQ(::bind(listener, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    ASSERT_EQ(::listen(listener, 0), 0);
    queued = ::socket(AF_UNIX, SOCK_SEQPACKET | SOCK_NONBLOCK, 0);
    ASSERT_EQ(::connect(queued, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    const int probe = ::socket(AF_UNIX, SOCK_SEQPACKET | SOCK_NONBLOCK, 0);
    ASSERT_NE(::connect(probe, reinterpret_cast<sockaddr*>(&a), sizeof a), 0) << "the listen queue is not full";
    EXPECT_EQ(errno, EAGAIN);
    ::close(probe);
  }
  const std::string cfg = tmp(name + ".toml");
  std::ofstream(cfg) << pihyst::test::config_text(
      "can.toml", {{"unix:/tmp/pihyst-can.sock", "unix:" + sock}, {"connect_timeout_s = 5.0", "connect_timeout_s = 600.0"}});
  const std::string log = tmp(name + ".lcmlog"), out = tmp(name + ".out"), err = tmp(name + ".err");
  fs::remove(log);
  Child c({PIHYST_FFCTL, "--config", cfg, "--summary", "json", "--lcm-log", log}, out, err);
  ASSERT_TRUE(signals_taken(c.pid())) << "ffctl never blocked its signals";
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // well into the retries (not required)
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(::kill(c.pid(), sig), 0);
  const int rc = c.wait(20.0);
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(rc, 0) << slurp(err);
  EXPECT_LT(wall_s, 2.0) << "the stop took " << wall_s << " s (connect_timeout_s = 600)";
  const std::string sig_name = sig == SIGINT ? "SIGINT" : "SIGTERM";
  EXPECT_NE(slurp(err).find("ffctl: stopped by " + sig_name + " before the loop started"), std::string::npos) << slurp(err);
  EXPECT_EQ(slurp(out), "");  // no run, no summary
  EXPECT_FALSE(fs::exists(log)) << "a run that never started left a log";
  for (const auto& e : fs::directory_iterator(fs::path(log).parent_path()))
    EXPECT_EQ(e.path().filename().string().rfind("." + name + ".lcmlog.", 0), std::string::npos) << "temporary left: " << e.path();
  if (queued >= 0) ::close(queued);
  if (listener >= 0) ::close(listener);
  fs::remove(sock);
}

TEST(FfctlStop, SigtermWhileRetryingAUnixConnectExitsZeroAtOnce) { stop_while_connecting("conn-term", SIGTERM, false); }
TEST(FfctlStop, SigintWhileRetryingAUnixConnectExitsZeroAtOnce) { stop_while_connecting("conn-int", SIGINT, false); }
TEST(FfctlStop, SigtermWhileTheDevicesListenQueueIsFullExitsZeroAtOnce) { stop_while_connecting("conn-full", SIGTERM, true); }

// In process: the connect retry loop and the runner's start end on the token.
TEST(FfctlStop, TheStopTokenEndsConnectRetriesAndStart) {
  pihyst::driver::StopToken stop;
  const std::string sock = tmp("token.sock");
  fs::remove(sock);
  std::thread t([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    stop.request();
  });
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_THROW((void)pihyst::can::connect_unix_seqpacket(sock, 600.0, &stop), pihyst::driver::StopRequested);
  t.join();
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 2.0);
  // a runner whose stop was requested before start() starts nothing
  FfctlConfig cfg = embedded_default_config();
  FfctlRunner r(cfg, &stop);
  EXPECT_THROW(r.start(), pihyst::driver::StopRequested);
  EXPECT_EQ(r.loop().samples(), 0u);
}

}  // namespace

namespace {

// ffctl's --lcm-log follows the one output rule, as a process: a character
// device is written in place (never replaced), a FIFO's reader gets a complete, decodable
// log, a link's target gets the log and the link stays, a full device is exit 4 with the
// run's summary saying why.
TEST(FfctlLog, DevicesFifosAndLinksAsTheLog) {
  pihyst::test::PrivateDir d;
  ASSERT_TRUE(d.ok());
  const auto run = [&](const std::string& log, const std::string& name) {
    const std::string out = tmp(name + ".out"), err = tmp(name + ".err");
    const int rc = sh(q(PIHYST_FFCTL) + " --duration 0.2 --summary json --lcm-log " + q(log) + " > " + q(out) + " 2> " + q(err));
    return std::make_tuple(rc, json::parse(slurp(out), nullptr, false), slurp(err));
  };
  // a link into a directory: the log lands at the target, the link is kept
  ASSERT_EQ(::mkdir((d / "logs").c_str(), 0755), 0);
  ASSERT_EQ(::symlink("logs/today.lcmlog", (d / "current.lcmlog").c_str()), 0);
  {
    const auto [rc, s, err] = run(d / "current.lcmlog", "log-link");
    ASSERT_EQ(rc, 0) << err;
    EXPECT_TRUE(pihyst::test::is_symlink(d / "current.lcmlog"));
    const pihyst::test::TraceLog tl = pihyst::test::read_trace_log(d / "logs/today.lcmlog");
    ASSERT_TRUE(tl.opened);
    EXPECT_EQ(tl.sample.size(), s["trace_published"].get<std::size_t>());
    ASSERT_FALSE(tl.status.empty());
    EXPECT_EQ(tl.status.back().final, 1);
  }
  // a FIFO with its reader: the same complete log through the pipe
  ASSERT_EQ(::mkfifo((d / "pipe").c_str(), 0600), 0);
  {
    pihyst::test::FifoReader reader(d / "pipe");
    ASSERT_TRUE(reader.ok());
    const auto [rc, s, err] = run(d / "pipe", "log-fifo");
    ASSERT_EQ(rc, 0) << err;
    std::ofstream(d / "copy.lcmlog", std::ios::binary) << reader.text();
    const pihyst::test::TraceLog tl = pihyst::test::read_trace_log(d / "copy.lcmlog");
    ASSERT_TRUE(tl.opened);
    EXPECT_EQ(tl.sample.size(), s["trace_published"].get<std::size_t>());
    EXPECT_EQ(tl.sample.size(), s["samples"].get<std::size_t>());
    ASSERT_FALSE(tl.status.empty());
    EXPECT_EQ(tl.status.back().final, 1);
    EXPECT_TRUE(pihyst::test::is_fifo(d / "pipe"));
  }
  if (!pihyst::test::make_char_device_like(d / "null", "/dev/null")) GTEST_SKIP() << "mknod needs root";
  ASSERT_TRUE(pihyst::test::make_char_device_like(d / "full", "/dev/full"));
  {
    const auto [rc, s, err] = run(d / "null", "log-null");
    EXPECT_EQ(rc, 0) << err;
    EXPECT_FALSE(s.contains("log_error")) << s.dump();
    EXPECT_TRUE(pihyst::test::is_char_device(d / "null", "/dev/null")) << "--lcm-log replaced the device node";
  }
  {
    const auto [rc, s, err] = run(d / "full", "log-full");
    EXPECT_EQ(rc, 4) << err;
    const std::string why = "lcm.log_file " + (d / "full") + ": write failed (No space left on device)";
    ASSERT_TRUE(s.contains("log_error")) << s.dump();
    EXPECT_EQ(s["log_error"], why);
    EXPECT_NE(err.find("ffctl: " + why), std::string::npos) << err;
    EXPECT_EQ(s["final_state"], "stopped");  // the run itself went on to its end
    EXPECT_TRUE(pihyst::test::is_char_device(d / "full", "/dev/full"));
  }
  auto names = d.names();
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"copy.lcmlog", "current.lcmlog", "full", "logs", "null", "pipe"}));
}

}  // namespace
