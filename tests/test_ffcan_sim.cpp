// ffctl with the CAN backend and ffcan-sim as two processes over unix:PATH
// (AF_UNIX SOCK_SEQPACKET carrying struct can_frame records): the same summary as the
// in-process simulated backend, FD frames, device faults, device loss, signals.
// Loop timing is never asserted.
#include <gtest/gtest.h>

#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "config_text.hpp"
#include "process_support.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using pihyst::test::Child;
using pihyst::test::q;
using pihyst::test::sh;
using pihyst::test::slurp;

namespace {

std::string tmp(const std::string& name) {
  const fs::path d = fs::path(::testing::TempDir()) / ("pihyst_ffcan_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return (d / name).string();
}

// configs/can.toml (model path absolute) with the transport on `sock` and (from, to) replacements.
std::string write_config(const std::string& name, const std::string& sock,
                         std::vector<std::pair<std::string, std::string>> repl = {}) {
  repl.insert(repl.begin(), {"transport = \"unix:/tmp/pihyst-can.sock\"", "transport = \"unix:" + sock + "\""});
  // Two processes on two shared cores (under the sanitizers too) are not a real-time
  // system: the device may be late by several periods, which the shipped 5 ms would fault.
  repl.insert(repl.begin(), {"sensor_timeout_s = 0.005", "sensor_timeout_s = 0.05"});
  const std::string path = tmp(name);
  std::ofstream(path) << pihyst::test::config_text("can.toml", repl);
  return path;
}

// Starts ffcan-sim with `args`, stderr to `log`, and waits for its socket.
void start_sim(Child& c, const std::vector<std::string>& args, const std::string& sock, const std::string& log) {
  std::vector<std::string> argv = {PIHYST_FFCAN_SIM};
  argv.insert(argv.end(), args.begin(), args.end());
  ASSERT_TRUE(c.start(argv, "", log));
  for (int i = 0; i < 500 && !fs::exists(sock); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_TRUE(fs::exists(sock)) << "ffcan-sim did not listen on " << sock << ": " << slurp(log);
}

// Runs ffctl to completion; returns its summary (null on failure).
json run_ffctl(const std::string& config, const std::string& extra, int& rc, const std::string& tag) {
  const std::string out = tmp(tag + ".json"), err = tmp(tag + ".err");
  rc = sh(q(PIHYST_FFCTL) + " --config " + q(config) + " --summary json " + extra + " > " + q(out) + " 2> " + q(err));
  const json j = json::parse(slurp(out), nullptr, false);
  if (j.is_discarded()) ADD_FAILURE() << tag << ": no JSON summary; stderr: " << slurp(err);
  return j;
}

}  // namespace

// The acceptance run: 2 s at 1 kHz, ffctl and ffcan-sim as two processes, against the
// in-process simulated backend with the same configuration (kind = "sim").
TEST(FfcanSim, TwoProcessesOverUnixGiveTheSimBackendsSummary) {
  const std::string sock = tmp("accept.sock");
  const std::string can_cfg = write_config("can.toml", sock);
  const std::string sim_cfg = write_config("sim1k.toml", sock, {{"kind = \"can\"", "kind = \"sim\""}});

  int rc = 0;
  const json sim = run_ffctl(sim_cfg, "--duration 2", rc, "sim");
  ASSERT_EQ(rc, 0);

  Child dev;
  start_sim(dev, {"--config", can_cfg}, sock, tmp("accept.sim.log"));
  const json s = run_ffctl(can_cfg, "--duration 2 --lcm-log " + q(tmp("can.lcmlog")), rc, "can");
  ASSERT_EQ(rc, 0) << slurp(tmp("can.err"));
  EXPECT_EQ(dev.wait(), 0) << "ffcan-sim did not exit cleanly after the host closed: " << slurp(tmp("accept.sim.log"));
  ASSERT_TRUE(s.is_object());

  // 2 s at 1 kHz: 2000 samples, plus the one in which the stop ramp reaches the safe output
  const auto samples = s["samples"].get<long long>();
  EXPECT_GE(samples, 2000);
  EXPECT_LE(samples, 2010);
  EXPECT_EQ(s["faults"].get<long long>(), 0) << s["fault_events"].dump();
  EXPECT_EQ(s["final_state"], "stopped");
  EXPECT_EQ(s["trace_published"].get<long long>() + s["trace_dropped"].get<long long>(), samples);
  // Tolerance: the wire carries the position in whole nanometres (<= 0.5 nm per sample)
  // and a sample the scheduler delays past the next read is not tracked; 5 nm on an rms
  // error of ~100 nm bounds both.
  const double rmse = s["rmse_um"].get<double>(), rmse_sim = sim["rmse_um"].get<double>();
  std::cout << "rmse: sim backend " << rmse_sim << " um, can backend " << rmse << " um; samples " << samples
            << ", tracking " << s["tracking_samples"] << " (sim " << sim["tracking_samples"] << ")\n";
  EXPECT_NEAR(rmse, rmse_sim, 0.005) << "sim " << rmse_sim << ", can " << rmse;
  EXPECT_NEAR(s["max_error_um"].get<double>(), sim["max_error_um"].get<double>(), 0.05);
  EXPECT_LT(rmse, 0.5);  // and absolutely: a few interferometer resolutions (0.08 um)
  EXPECT_GE(s["tracking_samples"].get<double>(), 0.9 * sim["tracking_samples"].get<double>());
  // every period one set-point out and (nearly always) its sample back
  const json& d = s["driver"];
  EXPECT_EQ(d["fault"], "none");
  EXPECT_EQ(d["setpoints_sent"].get<long long>(), samples);
  EXPECT_GE(d["samples_used"].get<double>(), 0.9 * samples);  // a late device misses some (shared cores)
  EXPECT_EQ(d["malformed"].get<long long>(), 0);
  EXPECT_EQ(d["duplicates"].get<long long>(), 0);
  EXPECT_EQ(d["stale"].get<long long>(), 0);
  EXPECT_EQ(d["samples_lost"].get<long long>(), 0);
  EXPECT_GE(d["heartbeats"].get<long long>(), 15);  // every 100 ms for 2 s
  EXPECT_FALSE(fs::exists(sock)) << "ffcan-sim left its socket behind";
}

TEST(FfcanSim, FdFramesWithSeveralSamplesEach) {
  const std::string sock = tmp("fd.sock");
  const std::string cfg = write_config("fd.toml", sock, {{"fd = false", "fd = true"}});
  Child dev;
  start_sim(dev, {"--config", cfg, "--oversample", "4"}, sock, tmp("fd.sim.log"));
  int rc = 0;
  const json s = run_ffctl(cfg, "--duration 1", rc, "fd");
  ASSERT_EQ(rc, 0) << slurp(tmp("fd.err"));
  EXPECT_EQ(dev.wait(), 0);
  EXPECT_EQ(s["faults"].get<long long>(), 0) << s["fault_events"].dump();
  const json& d = s["driver"];
  const auto used = d["samples_used"].get<long long>();
  EXPECT_GE(used, 0.9 * s["samples"].get<double>());  // a late device misses some (shared cores)
  // 4 records a frame, the newest used: 3 of every 4 superseded
  EXPECT_GE(d["samples_accepted"].get<long long>(), 4 * used);
  EXPECT_GE(d["superseded"].get<long long>(), 3 * used);
  EXPECT_LT(s["rmse_um"].get<double>(), 0.5);
}

TEST(FfcanSim, StuckDacOnTheDeviceIsAReadbackFault) {
  const std::string sock = tmp("stuck.sock");
  const std::string cfg = write_config("stuck.toml", sock);
  Child dev;
  start_sim(dev, {"--config", cfg, "--fault", "stuck_dac", "--fault-start", "0.3"}, sock, tmp("stuck.sim.log"));
  int rc = 0;
  const json s = run_ffctl(cfg, "--duration 1", rc, "stuck");
  EXPECT_EQ(dev.wait(), 0);
  ASSERT_GE(s["faults"].get<long long>(), 1);
  EXPECT_EQ(s["fault_events"][0]["code"], "dac_readback_mismatch");
  // detected within a few periods of 0.3 s (the answer to a set-point is read one period later)
  EXPECT_GE(s["fault_events"][0]["t_s"].get<double>(), 0.3);
  EXPECT_LT(s["fault_events"][0]["t_s"].get<double>(), 0.35);
  EXPECT_GE(s["driver"]["readback_mismatches"].get<long long>(), 1);
}

TEST(FfcanSim, DeviceErrorIsAReadFault) {
  const std::string sock = tmp("err.sock");
  const std::string cfg = write_config("err.toml", sock);
  Child dev;
  start_sim(dev, {"--config", cfg, "--fault", "driver_error", "--fault-start", "0.3"}, sock, tmp("err.sim.log"));
  int rc = 0;
  const json s = run_ffctl(cfg, "--duration 1", rc, "err");
  EXPECT_EQ(dev.wait(), 0);
  ASSERT_GE(s["faults"].get<long long>(), 1);
  EXPECT_EQ(s["fault_events"][0]["code"], "read_error");
  EXPECT_EQ(s["driver"]["fault"], "device_fault");
  EXPECT_EQ(s["driver"]["fault_frames"].get<long long>(), 1);
}

TEST(FfcanSim, SensorDropoutOnTheDeviceIsASensorTimeout) {
  const std::string sock = tmp("drop.sock");
  const std::string cfg = write_config("drop.toml", sock);
  Child dev;
  start_sim(dev, {"--config", cfg, "--fault", "sensor_dropout", "--fault-start", "0.3"}, sock, tmp("drop.sim.log"));
  int rc = 0;
  const json s = run_ffctl(cfg, "--duration 1", rc, "drop");
  EXPECT_EQ(dev.wait(), 0);
  ASSERT_GE(s["faults"].get<long long>(), 1);
  EXPECT_EQ(s["fault_events"][0]["code"], "sensor_timeout");
}

TEST(FfcanSim, DeviceLossFaultsTheLoop) {
  const std::string sock = tmp("loss.sock");
  const std::string cfg = write_config("loss.toml", sock);
  Child dev;
  start_sim(dev, {"--config", cfg}, sock, tmp("loss.sim.log"));
  std::thread killer([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(700));
    ::kill(dev.pid(), SIGKILL);
  });
  int rc = 0;
  const json s = run_ffctl(cfg, "--duration 2", rc, "loss");
  killer.join();
  EXPECT_EQ(dev.wait(), -SIGKILL);
  ASSERT_GE(s["faults"].get<long long>(), 1);
  EXPECT_EQ(s["fault_events"][0]["code"], "read_error");
  EXPECT_EQ(s["driver"]["fault"], "peer_closed");
  EXPECT_EQ(s["final_state"], "stopped");
}

TEST(FfcanSim, ExitsCleanlyOnSigterm) {
  const std::string sock = tmp("term.sock");
  Child dev;
  start_sim(dev, {"--listen", "unix:" + sock}, sock, tmp("term.sim.log"));
  ::kill(dev.pid(), SIGTERM);
  EXPECT_EQ(dev.wait(), 0) << slurp(tmp("term.sim.log"));
  EXPECT_FALSE(fs::exists(sock));
  EXPECT_NE(slurp(tmp("term.sim.log")).find("stopped by signal"), std::string::npos);
}

TEST(FfcanSim, FfctlWithoutADeviceSaysSo) {
  const std::string sock = tmp("nobody.sock");
  const std::string cfg = write_config("nobody.toml", sock, {{"connect_timeout_s = 5.0", "connect_timeout_s = 0.1"}});
  const int rc = sh(q(PIHYST_FFCTL) + " --config " + q(cfg) + " --duration 1 2> " + q(tmp("nobody.err")));
  EXPECT_EQ(rc, 2);
  const std::string err = slurp(tmp("nobody.err"));
  EXPECT_NE(err.find("backend.can.transport = \"unix:" + sock + "\""), std::string::npos) << err;
  EXPECT_NE(err.find("ffcan-sim"), std::string::npos) << err;
}

TEST(FfcanSim, BadOptionsAreRefused) {
  EXPECT_NE(sh(q(PIHYST_FFCAN_SIM) + " --listen tcp:1 2>/dev/null"), 0);
  EXPECT_NE(sh(q(PIHYST_FFCAN_SIM) + " --oversample 4 --listen unix:" + q(tmp("x.sock")) + " 2>/dev/null"), 0);  // needs --fd
  EXPECT_NE(sh(q(PIHYST_FFCAN_SIM) + " --fault gremlins --listen unix:" + q(tmp("y.sock")) + " 2>/dev/null"), 0);
}
