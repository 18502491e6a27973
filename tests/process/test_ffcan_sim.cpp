// ffctl with the CAN backend and ffcan-sim as two processes over unix:PATH
// (AF_UNIX SOCK_SEQPACKET carrying struct can_frame records): the same summary as the
// in-process simulated backend, FD frames, device faults, device loss, signals.
// Loop timing is never asserted.
#include <gtest/gtest.h>

#include <linux/can.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "config_text.hpp"
#include "ffctl_fixture.hpp"
#include "pihyst/runtime/loop.hpp"
#include "process_support.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using pihyst::test::Child;
using pihyst::test::q;
using pihyst::test::sh;
using pihyst::test::slurp;

namespace {

std::string tmp(const std::string& name) { return pihyst::test::scratch_path("ffcan", name); }
const std::string kSource = PIHYST_SOURCE_DIR;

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

// Starts ffcan-sim with `args`, stderr to `log`, and waits for its socket. Unless a test
// sets --watchdog-ms, the set-point watchdog gets 250 ms: ffctl and ffcan-sim on two
// shared cores may stall for several periods, which the default (20 ms at 1 kHz) would
// take for a dead host.
void start_sim(Child& c, const std::vector<std::string>& args, const std::string& sock, const std::string& log) {
  std::vector<std::string> argv = {PIHYST_FFCAN_SIM};
  argv.insert(argv.end(), args.begin(), args.end());
  if (std::find(args.begin(), args.end(), "--watchdog-ms") == args.end()) {
    argv.push_back("--watchdog-ms");
    argv.push_back("250");
  }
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

// The host played by the test: a unix:PATH connection to ffcan-sim exchanging struct
// can_frame records built byte by byte from docs/can-protocol.md (id base 0x100).
class TestHost {
 public:
  explicit TestHost(const std::string& path) {
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strncpy(a.sun_path, path.c_str(), sizeof a.sun_path - 1);
    for (int i = 0; i < 500 && fd_ < 0; ++i) {
      fd_ = ::socket(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0);
      if (::connect(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) == 0) break;
      ::close(fd_);
      fd_ = -1;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }
  ~TestHost() { close(); }
  TestHost(const TestHost&) = delete;
  TestHost& operator=(const TestHost&) = delete;
  bool connected() const { return fd_ >= 0; }
  void close() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }
  // A set-point frame (base + 1): seq, enable bit, D/A code.
  bool setpoint(int seq, bool enable, int code) const {
    can_frame f{};
    f.can_id = 0x101;
    f.len = 8;
    f.data[0] = static_cast<std::uint8_t>(seq);
    f.data[1] = enable ? 1 : 0;
    f.data[2] = static_cast<std::uint8_t>(code & 0xFF);
    f.data[3] = static_cast<std::uint8_t>((code >> 8) & 0xFF);
    pollfd p{fd_, POLLOUT, 0};  // bounded: a device that stopped reading fails the test, not hangs it
    if (::poll(&p, 1, 5000) <= 0) return false;
    return ::send(fd_, &f, sizeof f, MSG_NOSIGNAL | MSG_DONTWAIT) == static_cast<ssize_t>(sizeof f);
  }
  // The next frame within timeout_s; false on time-out or when the device closed.
  bool next(can_frame& f, double timeout_s) const {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(timeout_s * 1000)) <= 0) return false;
    return ::recv(fd_, &f, sizeof f, 0) == static_cast<ssize_t>(sizeof f);
  }
  // Reads frames until one satisfies `pred` (true), or timeout_s has passed or the
  // device closed (false).
  template <class Pred>
  bool until(Pred pred, double timeout_s, can_frame* out = nullptr) const {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (std::chrono::steady_clock::now() < end) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      can_frame f{};
      if (::recv(fd_, &f, sizeof f, 0) != static_cast<ssize_t>(sizeof f)) return false;
      if (pred(f)) {
        if (out) *out = f;
        return true;
      }
    }
    return false;
  }

 private:
  int fd_ = -1;
};

bool is_sample_answering(const can_frame& f, int sp_seq) {
  return f.can_id == 0x102 && (f.data[7] & 0x08) && f.data[1] == sp_seq;
}

}  // namespace

// The acceptance run: 2 s at 1 kHz, ffctl and ffcan-sim as two processes, against the
// in-process simulated backend with the same configuration (kind = "sim"). Two processes
// on shared cores are no real-time system: how many of the device's samples arrive in
// time depends on the load, so the test asserts what does not: every sample that was
// exchanged is the sim backend's, the counts of both sides agree, and nothing on the wire
// was malformed, duplicated, stale or lost.
TEST(FfcanSim, TwoProcessesOverUnixGiveTheSimBackendsSummary) {
  const std::string sock = tmp("accept.sock");
  const std::string can_cfg = write_config("can.toml", sock);
  const std::string sim_cfg = write_config("sim1k.toml", sock, {{"kind = \"can\"", "kind = \"sim\""}});

  int rc = 0;
  const json sim = run_ffctl(sim_cfg, "--duration 2 --lcm-log " + q(tmp("sim.lcmlog")), rc, "sim");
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
  EXPECT_LT(s["rmse_um"].get<double>(), 0.5);  // a few interferometer resolutions (0.08 um)

  // Sample by sample against the sim backend: the same set-points and commands (the
  // compensator is feed-forward), and each reading that came back over the wire is the
  // sim backend's reading of that sample to the wire's resolution (whole nanometres:
  // <= 0.5 nm, plus round-off of the um <-> nm conversion).
  const pihyst::test::TraceLog can_log = pihyst::test::read_trace_log(tmp("can.lcmlog"));
  const pihyst::test::TraceLog sim_log = pihyst::test::read_trace_log(tmp("sim.lcmlog"));
  ASSERT_TRUE(can_log.opened && sim_log.opened);
  std::vector<std::size_t> at_sim;  // sample index -> position in sim_log (or none)
  for (std::size_t i = 0; i < sim_log.sample.size(); ++i) {
    const auto k = static_cast<std::size_t>(sim_log.sample[i]);
    if (k >= at_sim.size()) at_sim.resize(k + 1, sim_log.sample.size());
    at_sim[k] = i;
  }
  long long compared = 0, readings = 0, lagging = 0;
  double worst = 0;
  for (std::size_t i = 0; i < can_log.sample.size(); ++i) {
    const auto k = static_cast<std::size_t>(can_log.sample[i]);
    if (k >= at_sim.size() || at_sim[k] == sim_log.sample.size()) continue;  // a trace the sim run dropped
    const std::size_t j = at_sim[k];
    ++compared;
    ASSERT_EQ(can_log.desired_um[i], sim_log.desired_um[j]) << "sample " << k;
    ASSERT_EQ(can_log.command_v[i], sim_log.command_v[j]) << "sample " << k;
    if (can_log.flags[i] & pihyst::runtime::trace_reading_lags) {
      ++lagging;  // it answers an older set-point (a late device): that sample's reading
      continue;
    }
    if (std::isnan(can_log.measured_um[i])) continue;  // its answer came too late
    ++readings;
    ASSERT_NEAR(can_log.measured_um[i], sim_log.measured_um[j], 0.5e-3 + 1e-9)
        << "sample " << k << "; sim before/after " << (j > 0 ? sim_log.measured_um[j - 1] : 0.0) << " "
        << (j + 1 < sim_log.sample.size() ? sim_log.measured_um[j + 1] : 0.0) << "; can flags " << can_log.flags[i]
        << ", sim flags " << sim_log.flags[j] << "; " << s["driver"].dump() << "; sim " << sim.dump().substr(0, 600);
    worst = std::max(worst, std::fabs(can_log.measured_um[i] - sim_log.measured_um[j]));
  }
  std::cout << "samples " << samples << ", traced in both runs " << compared << ", readings over the wire "
            << readings << " and " << lagging << " lagging (worst difference to the sim backend " << worst * 1e3
            << " nm)\n";
  EXPECT_EQ(static_cast<long long>(can_log.sample.size()), s["trace_published"].get<long long>());
  EXPECT_GE(compared, static_cast<long long>(can_log.sample.size()) - sim["trace_dropped"].get<long long>());
  EXPECT_GT(readings, 0) << "no sample came back over the wire";

  // The host's counts agree with each other and with the device's.
  const json& d = s["driver"];
  EXPECT_EQ(d["fault"], "none");
  EXPECT_EQ(d["setpoints_sent"].get<long long>(), samples + 1);  // and the disable frame at the end
  const auto accepted = d["samples_accepted"].get<long long>(), used = d["samples_used"].get<long long>();
  EXPECT_EQ(used + d["superseded"].get<long long>(), accepted);  // each accepted sample used or superseded
  EXPECT_LE(accepted, samples + 1);                              // at most one answer per set-point
  EXPECT_GE(used, readings + lagging);                           // every traced reading was a used sample
  if (s["trace_dropped"].get<long long>() == 0 && compared == samples) {
    EXPECT_EQ(d["lagging_samples"].get<long long>(), lagging);
  }
  EXPECT_EQ(d["frames_rx"].get<long long>(),
            accepted + d["heartbeats"].get<long long>() + d["fault_frames"].get<long long>() +
                d["malformed"].get<long long>() + d["duplicates"].get<long long>() + d["stale"].get<long long>());
  EXPECT_EQ(d["malformed"].get<long long>(), 0);
  EXPECT_EQ(d["duplicates"].get<long long>(), 0);
  EXPECT_EQ(d["stale"].get<long long>(), 0);
  EXPECT_EQ(d["samples_lost"].get<long long>(), 0);
  EXPECT_EQ(d["seq_gaps"].get<long long>(), 0);
  EXPECT_EQ(d["error_frames"].get<long long>(), 0);
  EXPECT_EQ(d["tx_errors"].get<long long>(), 0);
  // The device's closing line: every set-point it read was in order, none missing,
  // duplicated or stale; it read no more than the host sent and sent no fewer answers
  // than the host accepted.
  const std::string dev_log = slurp(tmp("accept.sim.log"));
  long long dev_setpoints = -1, dev_missing = -1, dev_dup = -1, dev_stale = -1, dev_sent = -1, dev_malformed = -1;
  const auto line = dev_log.find(" set-points (");
  ASSERT_NE(line, std::string::npos) << dev_log;
  const auto start = dev_log.rfind("ffcan-sim: ", line);
  ASSERT_EQ(std::sscanf(dev_log.c_str() + start,
                        "ffcan-sim: %lld set-points (%lld missing, %lld duplicate, %lld stale skipped), %*d disable "
                        "frames, %lld samples sent, %*d dropped, %*d heartbeats, %*d faults, %lld malformed",
                        &dev_setpoints, &dev_missing, &dev_dup, &dev_stale, &dev_sent, &dev_malformed),
            6)
      << dev_log;
  EXPECT_EQ(dev_missing, 0);
  EXPECT_EQ(dev_dup, 0);
  EXPECT_EQ(dev_stale, 0);
  EXPECT_EQ(dev_malformed, 0);
  EXPECT_LE(dev_setpoints, d["setpoints_sent"].get<long long>());
  EXPECT_GE(dev_sent, accepted);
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
  // How many periods get a fresh frame depends on the load (a frame the scheduler delays
  // past the next read is superseded, not used); what does not: some frames are used, at
  // most one a period, and every accepted record is used or superseded.
  EXPECT_GT(used, 0);
  EXPECT_LE(used, s["samples"].get<long long>());
  EXPECT_EQ(used + d["superseded"].get<long long>(), d["samples_accepted"].get<long long>());
  // 4 records a frame, the newest used: 3 of every 4 superseded
  EXPECT_GE(d["samples_accepted"].get<long long>(), 4 * used);
  EXPECT_GE(d["superseded"].get<long long>(), 3 * used);
  EXPECT_EQ(d["malformed"].get<long long>(), 0);
  EXPECT_EQ(d["samples_lost"].get<long long>(), 0);
  EXPECT_LT(s["rmse_um"].get<double>(), 0.5);
}

// ffctl for 1 s against ffcan-sim with `--fault KIND` from 0.3 s; its summary (the
// device must exit cleanly when the host closes).
json run_with_device_fault(const std::string& kind, const std::string& tag) {
  const std::string sock = tmp(tag + ".sock");
  const std::string cfg = write_config(tag + ".toml", sock);
  Child dev;
  start_sim(dev, {"--config", cfg, "--fault", kind, "--fault-start", "0.3"}, sock, tmp(tag + ".sim.log"));
  int rc = 0;
  const json s = run_ffctl(cfg, "--duration 1", rc, tag);
  EXPECT_EQ(dev.wait(), 0) << slurp(tmp(tag + ".sim.log"));
  return s;
}

TEST(FfcanSim, StuckDacOnTheDeviceIsAReadbackFault) {
  const json s = run_with_device_fault("stuck_dac", "stuck");
  ASSERT_GE(s["faults"].get<long long>(), 1);
  EXPECT_EQ(s["fault_events"][0]["code"], "dac_readback_mismatch");
  // detected within a few periods of 0.3 s (the answer to a set-point is read one period later)
  EXPECT_GE(s["fault_events"][0]["t_s"].get<double>(), 0.3);
  EXPECT_LT(s["fault_events"][0]["t_s"].get<double>(), 0.35);
  EXPECT_GE(s["driver"]["readback_mismatches"].get<long long>(), 1);
}

TEST(FfcanSim, DeviceErrorIsAReadFault) {
  const json s = run_with_device_fault("driver_error", "err");
  ASSERT_GE(s["faults"].get<long long>(), 1);
  EXPECT_EQ(s["fault_events"][0]["code"], "read_error");
  EXPECT_EQ(s["driver"]["fault"], "device_fault");
  EXPECT_EQ(s["driver"]["fault_frames"].get<long long>(), 1);
}

TEST(FfcanSim, SensorDropoutOnTheDeviceIsASensorTimeout) {
  const json s = run_with_device_fault("sensor_dropout", "drop");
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
  // The lost device is seen by whichever comes first in the sample after the kill: the
  // read (EOF: read_error) or the write (EPIPE: write_error). Both are the detection; which
  // one wins is a race (a loaded machine gave write_error), so both are accepted.
  const std::string first = s["fault_events"][0]["code"].get<std::string>();
  EXPECT_TRUE(first == "read_error" || first == "write_error") << first;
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

// An XY stage of two CAN nodes (configs/xy-can.toml): ffcan-sim serves a node per axis,
// each with its own plant, socket and identifiers, and ffctl drives each axis through its
// own node. Both axes track the raster, each node's counters are its own (the summary's
// driver counters are their sums), nothing on either wire is malformed or lost, and
// ffcan-sim exits 0 once both hosts have gone.
TEST(FfcanSim, OneNodePerAxisOfAnXyStage) {
  const std::string sx = tmp("xy-x.sock"), sy = tmp("xy-y.sock");
  std::string text = pihyst::test::config_text("xy-can.toml");
  for (const auto& [from, to] : {std::pair<std::string, std::string>{"unix:/tmp/pihyst-can-x.sock", "unix:" + sx},
                                 {"unix:/tmp/pihyst-can-y.sock", "unix:" + sy},
                                 {"sensor_timeout_s = 0.02 ", "sensor_timeout_s = 0.2 "}}) {
    for (std::size_t p; (p = text.find(from)) != std::string::npos;) text.replace(p, from.size(), to);
  }
  const std::string cfg = tmp("xy-can.toml"), log = tmp("xy-can.sim.log");
  std::ofstream(cfg) << text;
  Child dev;
  start_sim(dev, {"--config", cfg}, sx, log);
  for (int i = 0; i < 500 && !fs::exists(sy); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_TRUE(fs::exists(sy)) << slurp(log);
  int rc = -1;
  const json j = run_ffctl(cfg, "--duration 1.5", rc, "xy-can");
  ASSERT_EQ(rc, 0) << j.dump();
  EXPECT_EQ(dev.wait(10.0), 0) << slurp(log);
  ASSERT_TRUE(j.contains("axes")) << j.dump();
  ASSERT_EQ(j["axes"].size(), 2u);
  EXPECT_EQ(j["backend"], "can");
  EXPECT_EQ(j["driver"]["fault"], "none");
  std::uint64_t used = 0;
  for (std::size_t a = 0; a < 2; ++a) {
    const json& ax = j["axes"][a];
    EXPECT_EQ(ax["name"], a == 0 ? "x" : "y");
    EXPECT_EQ(ax["driver"]["fault"], "none") << ax.dump();
    EXPECT_GT(ax["driver"]["samples_used"].get<std::uint64_t>(), 200u) << ax.dump();
    for (const char* k : {"malformed", "duplicates", "stale", "unexpected"}) {
      if (ax["driver"].contains(k)) {
        EXPECT_EQ(ax["driver"][k].get<std::uint64_t>(), 0u) << a << " " << k;
      }
    }
    used += ax["driver"]["samples_used"].get<std::uint64_t>();
    // tracking: within 2 % of the 12.5 um stroke (the noise is 0.02 um; two processes on
    // shared cores deliver some samples late, which the error then includes)
    EXPECT_GT(ax["tracking_samples"].get<std::uint64_t>(), 200u) << a;
    EXPECT_LT(ax["rmse_um"].get<double>(), 0.02 * 12.5) << ax.dump();
  }
  EXPECT_EQ(j["driver"]["samples_used"].get<std::uint64_t>(), used);
  const std::string sim_log = slurp(log);
  for (const char* node : {"axis x: ", "axis y: "})
    EXPECT_NE(sim_log.find(std::string("ffcan-sim: ") + node), std::string::npos) << sim_log;
  EXPECT_EQ(sim_log.find(" 0 set-points"), std::string::npos) << "a node served nothing: " << sim_log;
}

// With [[axis]] tables each node has its own transport, identifiers, seed and fault: the
// one-node options are refused, naming where each axis's are; so is a coupled stage.
TEST(FfcanSim, OneNodeOptionsAreRefusedWithManyAxes) {
  std::string text = pihyst::test::config_text("xy-can.toml");
  const std::string cfg = tmp("xy-can-opts.toml"), err = tmp("xy-can-opts.err");
  std::ofstream(cfg) << text;
  EXPECT_EQ(sh(q(PIHYST_FFCAN_SIM) + " --config " + q(cfg) + " --id-base 512 2> " + q(err)), 2);
  EXPECT_NE(slurp(err).find("--id-base: " + cfg + " has 2 [[axis]] tables, a node each with its own (axis[i].backend.can"),
            std::string::npos)
      << slurp(err);
  const std::string coupled = tmp("xy-can-coupled.toml");
  std::string t2 = text;
  t2.replace(t2.find("[loop]"), 6, "[backend.sim.coupling]\nmatrix = [[1.0, 0.03], [0.03, 1.0]]\n\n[loop]");
  std::ofstream(coupled) << t2;
  EXPECT_EQ(sh(q(PIHYST_FFCAN_SIM) + " --config " + q(coupled) + " 2> " + q(err)), 2);
  // (the configuration itself refuses a coupled stage behind devices, at its line)
  EXPECT_NE(slurp(err).find(coupled + ":24: backend.sim.coupling: the simulated stage's coupling takes effect with "
                            "backend.kind = \"sim\"; with \"can\" the devices are the stage"),
            std::string::npos)
      << slurp(err);
}

TEST(FfcanSim, BadOptionsAreRefused) {
  EXPECT_NE(sh(q(PIHYST_FFCAN_SIM) + " --listen tcp:1 2>/dev/null"), 0);
  EXPECT_NE(sh(q(PIHYST_FFCAN_SIM) + " --oversample 4 --listen unix:" + q(tmp("x.sock")) + " 2>/dev/null"), 0);  // needs --fd
  EXPECT_NE(sh(q(PIHYST_FFCAN_SIM) + " --fault gremlins --listen unix:" + q(tmp("y.sock")) + " 2>/dev/null"), 0);
}

// A host that stops sending set-points without closing (hung, SIGSTOPped): after the
// watchdog (default: 3 periods, at least 20 ms) the device disables its output, reports
// fault 5 "watchdog" once and stays faulted.
TEST(FfcanSim, WatchdogDisablesTheOutputWhenSetpointsStop) {
  const std::string sock = tmp("wd.sock"), log = tmp("wd.sim.log");
  Child dev;
  start_sim(dev, {"--listen", "unix:" + sock, "--watchdog-ms", "200"}, sock, log);  // > a stall of this test
  TestHost h(sock);
  ASSERT_TRUE(h.connected());
  for (int i = 0; i < 5; ++i) {
    ASSERT_TRUE(h.setpoint(i, true, 30000));
    ASSERT_TRUE(h.until([&](const can_frame& f) { return is_sample_answering(f, i); }, 5.0)) << slurp(log);
  }
  // no more set-points: the fault frame (base + 0, code 5) comes, then faulted heartbeats
  can_frame fault{};
  ASSERT_TRUE(h.until([](const can_frame& f) { return f.can_id == 0x100; }, 5.0, &fault)) << slurp(log);
  EXPECT_EQ(fault.data[0], 5);  // watchdog
  EXPECT_TRUE(h.until([](const can_frame& f) { return f.can_id == 0x103 && f.data[0] == 4 && f.data[1] == 5; }, 5.0));
  // a set-point now is not applied: no sample answers it
  ASSERT_TRUE(h.setpoint(5, true, 30000));
  EXPECT_FALSE(h.until([](const can_frame& f) { return f.can_id == 0x102; }, 0.3));
  h.close();
  EXPECT_EQ(dev.wait(), 0);
  const std::string l = slurp(log);
  EXPECT_NE(l.find("watchdog: no set-point for"), std::string::npos) << l;
  EXPECT_NE(l.find("output disabled"), std::string::npos) << l;
  EXPECT_NE(l.find("1 faults"), std::string::npos) << l;
}

// The default watchdog is on: a host that goes quiet faults the device with no option.
TEST(FfcanSim, WatchdogIsOnByDefault) {
  const std::string sock = tmp("wd0.sock"), log = tmp("wd0.sim.log");
  Child dev;
  std::vector<std::string> argv = {PIHYST_FFCAN_SIM, "--listen", "unix:" + sock};
  ASSERT_TRUE(dev.start(argv, "", log));
  TestHost h(sock);
  ASSERT_TRUE(h.connected());
  ASSERT_TRUE(h.setpoint(0, true, 30000));
  can_frame fault{};
  ASSERT_TRUE(h.until([](const can_frame& f) { return f.can_id == 0x100; }, 5.0, &fault)) << slurp(log);
  EXPECT_EQ(fault.data[0], 5);
  h.close();
  EXPECT_EQ(dev.wait(), 0);
}

// --watchdog-ms 0 disables it: a quiet host leaves the device running.
TEST(FfcanSim, WatchdogZeroDisablesIt) {
  const std::string sock = tmp("wdoff.sock"), log = tmp("wdoff.sim.log");
  Child dev;
  start_sim(dev, {"--listen", "unix:" + sock, "--watchdog-ms", "0", "--heartbeat-ms", "20"}, sock, log);
  TestHost h(sock);
  ASSERT_TRUE(h.connected());
  ASSERT_TRUE(h.setpoint(0, true, 30000));
  // 5 heartbeats (100 ms and more of silence) in state running (2), and no fault frame
  int running = 0;
  bool fault = false;
  EXPECT_TRUE(h.until(
      [&](const can_frame& f) {
        fault = fault || f.can_id == 0x100;
        if (f.can_id == 0x103 && f.data[0] == 2) ++running;
        return fault || running >= 5;
      },
      10.0));
  EXPECT_FALSE(fault);
  EXPECT_GE(running, 5);
  h.close();
  EXPECT_EQ(dev.wait(), 0);
}

// A host that closes without sending the disable frame: the device disables its output
// before it closes the connection.
TEST(FfcanSim, HostDisconnectDisablesTheOutput) {
  const std::string sock = tmp("disc.sock"), log = tmp("disc.sim.log");
  Child dev;
  start_sim(dev, {"--listen", "unix:" + sock, "--watchdog-ms", "0"}, sock, log);
  {
    TestHost h(sock);
    ASSERT_TRUE(h.connected());
    for (int i = 0; i < 3; ++i) ASSERT_TRUE(h.setpoint(i, true, 40000));
    ASSERT_TRUE(h.until([](const can_frame& f) { return is_sample_answering(f, 2); }, 5.0));
  }
  EXPECT_EQ(dev.wait(), 0);
  const std::string l = slurp(log);
  EXPECT_NE(l.find("host disconnected: output disabled"), std::string::npos) << l;
}

// A device fault disables the output at once, and a faulted device still takes the
// disable frame (the host's fault path sends exactly that).
TEST(FfcanSim, FaultedDeviceDisablesItsOutputAndTakesTheDisableFrame) {
  const std::string sock = tmp("fdis.sock"), log = tmp("fdis.sim.log");
  Child dev;
  start_sim(dev, {"--listen", "unix:" + sock, "--watchdog-ms", "0", "--fault", "driver_error", "--fault-start", "0.005"},
            sock, log);
  TestHost h(sock);
  ASSERT_TRUE(h.connected());
  int seq = 0;
  bool faulted = false;
  for (; seq < 200 && !faulted; ++seq) {  // 1 ms of plant time a set-point
    ASSERT_TRUE(h.setpoint(seq, true, 30000));
    (void)h.until(
        [&](const can_frame& f) {
          faulted = faulted || f.can_id == 0x100;
          return faulted || is_sample_answering(f, seq);
        },
        2.0);
  }
  ASSERT_TRUE(faulted) << slurp(log);
  ASSERT_TRUE(h.setpoint(seq, false, 0));  // the disable frame
  // the heartbeat still says faulted (plant_error)
  EXPECT_TRUE(h.until([](const can_frame& f) { return f.can_id == 0x103 && f.data[0] == 4 && f.data[1] == 1; }, 5.0));
  h.close();
  EXPECT_EQ(dev.wait(), 0);
  const std::string l = slurp(log);
  EXPECT_NE(l.find("fault plant_error"), std::string::npos) << l;
  EXPECT_NE(l.find("output disabled"), std::string::npos) << l;
  EXPECT_NE(l.find("1 disable frames"), std::string::npos) << l;
}

// Duplicate and stale set-points are skipped and counted, never applied.
TEST(FfcanSim, DuplicateAndStaleSetpointsAreSkipped) {
  const std::string sock = tmp("dup.sock"), log = tmp("dup.sim.log");
  Child dev;
  start_sim(dev, {"--listen", "unix:" + sock, "--watchdog-ms", "0"}, sock, log);
  TestHost h(sock);
  ASSERT_TRUE(h.connected());
  ASSERT_TRUE(h.setpoint(10, true, 1000));
  ASSERT_TRUE(h.setpoint(10, true, 2000));  // duplicate
  ASSERT_TRUE(h.setpoint(5, true, 3000));   // stale (behind 10)
  ASSERT_TRUE(h.setpoint(11, true, 4000));
  std::vector<int> echoed;  // D/A echoes of the samples answering set-points
  EXPECT_TRUE(h.until(
      [&](const can_frame& f) {
        if (f.can_id != 0x102 || !(f.data[7] & 0x08)) return false;
        echoed.push_back(f.data[2] | (f.data[3] << 8));
        return f.data[1] == 11;
      },
      5.0));
  EXPECT_EQ(echoed, (std::vector<int>{1000, 4000}));
  h.close();
  EXPECT_EQ(dev.wait(), 0);
  const std::string l = slurp(log);
  EXPECT_NE(l.find("1 duplicate, 1 stale skipped"), std::string::npos) << l;
}

// A host that does not read: the device's frames that do not fit are dropped and
// counted (EAGAIN), the device does not block or take the host for gone.
TEST(FfcanSim, FullSendQueueDropsFramesAndKeepsServing) {
  const std::string sock = tmp("full.sock"), log = tmp("full.sim.log");
  Child dev;
  start_sim(dev, {"--listen", "unix:" + sock, "--watchdog-ms", "0", "--heartbeat-ms", "10000"}, sock, log);
  TestHost h(sock);
  ASSERT_TRUE(h.connected());
  // a unix socket's send buffer (~200 kB) holds a few hundred records
  constexpr int kSetpoints = 1500;
  for (int i = 0; i < kSetpoints; ++i) ASSERT_TRUE(h.setpoint(i & 0xFF, true, i));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // let the device answer all (no timing asserted)
  (void)h.until([](const can_frame&) { return false; }, 0.3);  // drain
  ASSERT_TRUE(h.setpoint(kSetpoints & 0xFF, true, 2000));
  EXPECT_TRUE(h.until([](const can_frame& g) { return is_sample_answering(g, kSetpoints & 0xFF); }, 5.0)) << slurp(log);
  h.close();
  EXPECT_EQ(dev.wait(), 0);
  const std::string l = slurp(log);
  EXPECT_NE(l.find("frames dropped (send queue full)"), std::string::npos) << l;
  EXPECT_EQ(l.find(" 0 frames dropped"), std::string::npos) << l;
}

// [backend.sim]'s D/A must be the protocol's: 16 bits over [backend.can]'s range.
TEST(FfcanSim, PlantDacMustMatchTheProtocol) {
  const std::string sock = tmp("dac.sock");
  struct Case {
    std::string from, to, want;
  };
  for (const Case& c : {Case{"dac_bits = 16", "dac_bits = 12", "backend.sim.dac_bits = 12"},
                        Case{"[backend.sim]\nseed = 1\ndac_bits = 16\ndac_min_v = 0.0\ndac_max_v = 10.0",
                             "[backend.sim]\nseed = 1\ndac_bits = 16\ndac_min_v = 0.0\ndac_max_v = 5.0",
                             "backend.sim.dac_max_v = 5"}}) {
    const std::string cfg = write_config("dac.toml", sock, {{c.from, c.to}});
    ASSERT_NE(slurp(cfg).find(c.to), std::string::npos) << "replacement did not apply: " << c.from;
    const std::string log = tmp("dac.sim.log");
    Child dev;
    ASSERT_TRUE(dev.start({PIHYST_FFCAN_SIM, "--config", cfg}, "", log));
    EXPECT_EQ(dev.wait(10.0), 2) << slurp(log);
    const std::string l = slurp(log);
    EXPECT_NE(l.find(c.want), std::string::npos) << l;
    EXPECT_NE(l.find(c.want.find("bits") != std::string::npos ? "16" : "backend.can.dac_max_v = 10"), std::string::npos) << l;
  }
}

// An identifier base that does not fit says which value and where it came from.
TEST(FfcanSim, IdBaseErrorNamesTheOptionAndValue) {
  const std::string log = tmp("idb.log");
  const int rc = sh(q(PIHYST_FFCAN_SIM) + " --id-base 0x7FD --listen unix:" + q(tmp("idb.sock")) + " 2> " + q(log));
  EXPECT_NE(rc, 0);
  const std::string l = slurp(log);
  EXPECT_NE(l.find("--id-base"), std::string::npos) << l;
  EXPECT_TRUE(l.find("0x7FD") != std::string::npos || l.find("2045") != std::string::npos) << l;
}
