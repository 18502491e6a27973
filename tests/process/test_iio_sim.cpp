// ffctl with the IIO backend and iio-sim as two processes over loopback TCP, through the
// real libiio client (its network backend): libiio's iio_info on iio-sim's context, the
// tracking against the in-process sim backend sample by sample, a read time-out and a
// killed simulator mid-run (a fault, then the safe stop), and the bad inputs that need a
// device to be refused (a device or channel it does not have, a range beyond its D/A).
// Each test's iio-sim takes a free port (--port 0) and the test reads it from its log.
// Loop timing is never asserted.
#include <gtest/gtest.h>

#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "config_text.hpp"
#include "ffctl_fixture.hpp"
#include "pihyst/ffctl/ffctl_config.hpp"
#include "process_support.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using pihyst::test::Child;
using pihyst::test::q;
using pihyst::test::sh;
using pihyst::test::slurp;

namespace {

std::string tmp(const std::string& name) { return pihyst::test::scratch_path("iio", name); }

// iio-sim's exact quantisation (its D/A and A/D: 16 bits over 0 ... 10 V; the A/D's 10 V
// span -5 ... 25 um in configs/iio-sim.toml's [backend.sim]).
constexpr double kDacStepV = 10.0 / 65535.0;
constexpr double kAdcStepUm = 30.0 / 65535.0;

// Starts iio-sim on a free port; returns the port (0 on failure, the test failed).
int start_sim(Child& c, const std::vector<std::string>& args, const std::string& log) {
  std::vector<std::string> argv = {PIHYST_IIO_SIM, "--port", "0"};
  argv.insert(argv.end(), args.begin(), args.end());
  if (!c.start(argv, "", log)) {
    ADD_FAILURE() << "iio-sim did not start";
    return 0;
  }
  for (int i = 0; i < 500; ++i) {
    const std::string text = slurp(log);
    const auto p = text.find("listening on 127.0.0.1:");
    if (p != std::string::npos) return std::atoi(text.c_str() + p + 23);
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ADD_FAILURE() << "iio-sim did not listen: " << slurp(log);
  return 0;
}

// configs/iio-sim.toml (model path absolute) at ip:127.0.0.1:PORT with (from, to) replacements.
std::string write_config(const std::string& name, int port, std::vector<std::pair<std::string, std::string>> repl = {}) {
  repl.insert(repl.begin(), {"uri = \"ip:127.0.0.1\"", "uri = \"ip:127.0.0.1:" + std::to_string(port) + "\""});
  const std::string path = tmp(name);
  std::ofstream(path) << pihyst::test::config_text("iio-sim.toml", repl);
  return path;
}

json run_ffctl(const std::string& config, const std::string& extra, int& rc, const std::string& tag) {
  const std::string out = tmp(tag + ".json"), err = tmp(tag + ".err");
  rc = sh(q(PIHYST_FFCTL) + " --config " + q(config) + " --summary json " + extra + " > " + q(out) + " 2> " + q(err));
  const json j = json::parse(slurp(out), nullptr, false);
  return j.is_discarded() ? json() : j;
}

#define REQUIRE_IIO_BACKEND()                                                                                \
  if (!pihyst::ffctl::iio_backend_built())                                                                   \
  GTEST_SKIP() << "this build has no IIO backend (libiio was not found by pkg-config): ffctl refuses "       \
                  "backend.kind = \"iio\""

TEST(IioSim, IioInfoListsItsDevicesChannelsScaleAndOffset) {
  if (sh("command -v iio_info > /dev/null 2>&1") != 0)
    GTEST_SKIP() << "iio_info (libiio-utils) is not installed: scripts/setup.sh installs it";
  Child sim;
  const int port = start_sim(sim, {}, tmp("info.sim.log"));
  ASSERT_GT(port, 0);
  const std::string out = tmp("info.txt");
  ASSERT_EQ(sh("timeout 20 iio_info -u ip:127.0.0.1:" + std::to_string(port) + " > " + q(out) + " 2>&1"), 0) << slurp(out);
  const std::string t = slurp(out);
  for (const char* s : {"iio:device0: pihyst-dac", "iio:device1: pihyst-adc", "voltage0:  (output, index: 0, format: le:U16/16>>0)",
                        "voltage0:  (input, index: 0, format: le:U16/16>>0)", "attr  1: scale value: 0.15259021", "offset value: 0"})
    EXPECT_NE(t.find(s), std::string::npos) << "no '" << s << "' in\n" << t;
  sim.signal(SIGTERM);
  EXPECT_EQ(sim.wait(), 0);
  EXPECT_NE(slurp(tmp("info.sim.log")).find("stopped by signal"), std::string::npos);
}

TEST(IioSim, FfctlThroughLibiioTracksAsTheSimBackend) {
  REQUIRE_IIO_BACKEND();
  // The same file drives both: iio-sim reads its [backend.sim], ffctl its [backend.iio].
  const std::string cfg0 = write_config("track.toml", 0);
  Child dev;
  const int p = start_sim(dev, {"--config", cfg0}, tmp("track2.sim.log"));
  ASSERT_GT(p, 0);
  const std::string iio_cfg = write_config("track-iio.toml", p);
  const std::string sim_cfg = write_config("track-sim.toml", p, {{"kind = \"iio\"", "kind = \"sim\""}});

  int rc = 0;
  const json sim_s = run_ffctl(sim_cfg, "--duration 2 --lcm-log " + q(tmp("sim.lcmlog")), rc, "sim");
  ASSERT_EQ(rc, 0) << slurp(tmp("sim.err"));
  const json s = run_ffctl(iio_cfg, "--duration 2 --lcm-log " + q(tmp("iio.lcmlog")), rc, "iio");
  ASSERT_EQ(rc, 0) << slurp(tmp("iio.err"));
  dev.signal(SIGTERM);
  EXPECT_EQ(dev.wait(), 0) << slurp(tmp("track2.sim.log"));
  ASSERT_TRUE(s.is_object());

  EXPECT_EQ(s["backend"], "iio");
  EXPECT_EQ(sim_s["backend"], "sim");
  EXPECT_EQ(s["faults"].get<long long>(), 0) << s["fault_events"].dump();
  EXPECT_EQ(s["final_state"], "stopped");
  EXPECT_EQ(s["driver"]["fault"], "none");
  EXPECT_EQ(s["driver"]["read_timeouts"].get<long long>(), 0);
  // The summary names each channel and its quantisation step (one code).
  ASSERT_EQ(s["channels"].size(), 2u) << s["channels"].dump();
  EXPECT_EQ(s["channels"][0]["direction"], "output");
  EXPECT_EQ(s["channels"][0]["device"], "pihyst-dac");
  EXPECT_EQ(s["channels"][0]["unit"], "V");
  EXPECT_NEAR(s["channels"][0]["step"].get<double>(), kDacStepV, 1e-15);
  EXPECT_EQ(s["channels"][1]["direction"], "input");
  EXPECT_EQ(s["channels"][1]["device"], "pihyst-adc");
  EXPECT_EQ(s["channels"][1]["unit"], "um");
  EXPECT_NEAR(s["channels"][1]["step"].get<double>(), kAdcStepUm, 1e-15);

  // Sample by sample: the same set-points and commands (feed-forward), and each reading
  // the in-process plant's reading of that sample to the A/D's resolution (iio-sim
  // rounds it to its nearest code: <= half a code, plus round-off).
  const pihyst::test::TraceLog a = pihyst::test::read_trace_log(tmp("iio.lcmlog"));
  const pihyst::test::TraceLog b = pihyst::test::read_trace_log(tmp("sim.lcmlog"));
  ASSERT_TRUE(a.opened && b.opened);
  std::vector<std::size_t> at_b;
  for (std::size_t i = 0; i < b.sample.size(); ++i) {
    const auto k = static_cast<std::size_t>(b.sample[i]);
    if (k >= at_b.size()) at_b.resize(k + 1, b.sample.size());
    at_b[k] = i;
  }
  long long compared = 0;
  double worst = 0;
  for (std::size_t i = 0; i < a.sample.size(); ++i) {
    const auto k = static_cast<std::size_t>(a.sample[i]);
    if (k >= at_b.size() || at_b[k] == b.sample.size()) continue;  // a trace the sim run dropped
    const std::size_t j = at_b[k];
    ASSERT_EQ(a.desired_um[i], b.desired_um[j]) << "sample " << k;
    ASSERT_EQ(a.command_v[i], b.command_v[j]) << "sample " << k;
    ASSERT_NEAR(a.measured_um[i], b.measured_um[j], 0.5 * kAdcStepUm + 1e-9) << "sample " << k;
    worst = std::max(worst, std::fabs(a.measured_um[i] - b.measured_um[j]));
    ++compared;
  }
  std::cout << "compared " << compared << " samples; worst reading difference to the sim backend " << worst * 1e3
            << " nm (half an A/D code: " << 0.5 * kAdcStepUm * 1e3 << " nm)\n";
  EXPECT_GE(compared, 1900);
  // The tracking numbers then agree within the A/D's quantisation.
  EXPECT_NEAR(s["rmse_um"].get<double>(), sim_s["rmse_um"].get<double>(), 0.5 * kAdcStepUm);
  EXPECT_NEAR(s["max_error_um"].get<double>(), sim_s["max_error_um"].get<double>(), 0.5 * kAdcStepUm + 1e-9);
}

// An XY stage through one D/A and one A/D of two channels each (configs/xy-iio.toml): one
// buffer per device carries both axes' samples. Against ffctl's own sim backend with the
// same axes' plants (uncoupled), sample for sample from the per-axis LCM trace: each axis's
// commands are the same and its readings within half an A/D code.
TEST(IioSim, TwoAxesThroughOneBufferPerDeviceTrackAsTheSimBackend) {
  REQUIRE_IIO_BACKEND();
  std::string text = pihyst::test::config_text("xy-iio.toml");
  // two processes on shared cores: a late period is no fault here
  for (std::size_t p; (p = text.find("sensor_timeout_s = 0.02 ")) != std::string::npos;)
    text.replace(p, 24, "sensor_timeout_s = 0.2 ");
  const std::string cfg0 = tmp("xy0.toml");
  std::ofstream(cfg0) << text;
  Child dev;
  const int port = start_sim(dev, {"--config", cfg0}, tmp("xy.sim.log"));
  ASSERT_GT(port, 0);
  EXPECT_NE(slurp(tmp("xy.sim.log")).find("axis y: pihyst-dac voltage1"), std::string::npos) << slurp(tmp("xy.sim.log"));
  auto with = [&](const std::string& name, const std::string& from, const std::string& to) {
    std::string t = text;
    t.replace(t.find(from), from.size(), to);
    const std::string path = tmp(name);
    std::ofstream(path) << t;
    return path;
  };
  const std::string iio_cfg = with("xy-iio.toml", "uri = \"ip:127.0.0.1\"", "uri = \"ip:127.0.0.1:" + std::to_string(port) + "\"");
  std::string sim_text = text;
  sim_text.replace(sim_text.find("kind = \"iio\""), 12, "kind = \"sim\"");
  // the sim backend has no [backend.iio]: the section and each axis's go
  for (const char* section : {"\n[backend.iio]\n", "\n[axis.backend.iio]\n"})
    for (std::size_t a; (a = sim_text.find(section)) != std::string::npos;)
      sim_text.erase(a + 1, sim_text.find("\n\n", a + 1) + 1 - a);
  const std::string sim_cfg = tmp("xy-sim.toml");
  std::ofstream(sim_cfg) << sim_text;

  int rc = 0;
  const json sim_s = run_ffctl(sim_cfg, "--duration 1.2 --lcm-log " + q(tmp("xy-sim.lcmlog")), rc, "xy-sim");
  ASSERT_EQ(rc, 0) << slurp(tmp("xy-sim.err"));
  const json s = run_ffctl(iio_cfg, "--duration 1.2 --lcm-log " + q(tmp("xy-iio.lcmlog")), rc, "xy-iio");
  ASSERT_EQ(rc, 0) << slurp(tmp("xy-iio.err"));
  dev.signal(SIGTERM);
  EXPECT_EQ(dev.wait(), 0) << slurp(tmp("xy.sim.log"));
  EXPECT_EQ(s["backend"], "iio");
  EXPECT_EQ(s["driver"]["fault"], "none");
  ASSERT_EQ(s["channels"].size(), 4u) << s["channels"].dump();
  EXPECT_EQ(s["channels"][2]["axis"], 1);
  EXPECT_EQ(s["channels"][2]["channel"], "voltage1");
  ASSERT_EQ(s["axes"].size(), 2u);

  const auto a = pihyst::test::read_axis_trace_log(tmp("xy-iio.lcmlog"));
  const auto b = pihyst::test::read_axis_trace_log(tmp("xy-sim.lcmlog"));
  struct Sample { double desired, command, measured; };
  auto flatten = [](const pihyst::test::AxisTraceLog& l, std::size_t axis) {
    std::vector<std::pair<std::int64_t, Sample>> v;
    for (const auto& m : l.batches)
      for (std::int32_t k = 0; k < m.n; ++k)
        v.push_back({m.first_sample + k, {m.desired_um[axis][k], m.command_v[axis][k], m.measured_um[axis][k]}});
    return v;
  };
  for (std::size_t axis = 0; axis < 2; ++axis) {
    SCOPED_TRACE("axis " + std::to_string(axis));
    const auto va = flatten(a, axis), vb = flatten(b, axis);
    std::size_t compared = 0;
    for (std::size_t i = 0, j = 0; i < va.size() && j < vb.size();) {
      if (va[i].first < vb[j].first) { ++i; continue; }
      if (va[i].first > vb[j].first) { ++j; continue; }
      ASSERT_EQ(va[i].second.desired, vb[j].second.desired) << "sample " << va[i].first;
      ASSERT_EQ(va[i].second.command, vb[j].second.command) << "sample " << va[i].first;
      ASSERT_NEAR(va[i].second.measured, vb[j].second.measured, 0.5 * kAdcStepUm + 1e-9) << "sample " << va[i].first;
      ++compared, ++i, ++j;
    }
    EXPECT_GE(compared, 1000u);
    EXPECT_NEAR(s["axes"][axis]["rmse_um"].get<double>(), sim_s["axes"][axis]["rmse_um"].get<double>(), 0.5 * kAdcStepUm);
  }
}

// Each axis's channels are its own: two axes on one channel are refused, naming the later one.
TEST(IioSim, TwoAxesOnOneChannelAreRefused) {
  std::string text = pihyst::test::config_text("xy-iio.toml");
  text.replace(text.find("output_channel = 1"), 18, "output_channel = 0");
  const std::string cfg = tmp("xy-dup.toml"), err = tmp("xy-dup.err");
  std::ofstream(cfg) << text;
  EXPECT_EQ(sh(q(PIHYST_FFCTL) + " --config " + q(cfg) + " --duration 0.1 2> " + q(err)), 2);
  EXPECT_NE(slurp(err).find("axis[1].backend.iio.output_channel = 0: axis[0] uses that channel: each axis needs its own"),
            std::string::npos)
      << slurp(err);
}

TEST(IioSim, KilledSimulatorFaultsTheLoopAndStopsIt) {
  REQUIRE_IIO_BACKEND();
  Child dev;
  const std::string cfg0 = write_config("kill0.toml", 0);
  const int port = start_sim(dev, {"--config", cfg0}, tmp("kill.sim.log"));
  ASSERT_GT(port, 0);
  const std::string cfg = write_config("kill.toml", port);
  std::thread killer([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(700));
    dev.signal(SIGKILL);
  });
  int rc = 0;
  const json s = run_ffctl(cfg, "--duration 2", rc, "kill");
  killer.join();
  EXPECT_EQ(dev.wait(), -SIGKILL);
  ASSERT_TRUE(s.is_object()) << slurp(tmp("kill.err"));
  ASSERT_GE(s["faults"].get<long long>(), 1);
  // The lost device is seen by the read (the connection closed) or by the push (its
  // error comes back with the next one): both are the detection.
  const std::string code = s["fault_events"][0]["code"].get<std::string>();
  EXPECT_TRUE(code == "read_error" || code == "write_error") << code;
  EXPECT_EQ(s["driver"]["fault"], "device_lost") << s["driver"].dump();
  EXPECT_EQ(s["final_state"], "stopped");
}

TEST(IioSim, ReadTimeoutMidRunFaultsTheLoopAndIsCounted) {
  REQUIRE_IIO_BACKEND();
  Child dev;
  const std::string cfg0 = write_config("stall0.toml", 0);
  const int port = start_sim(dev, {"--config", cfg0, "--stall-after", "300"}, tmp("stall.sim.log"));
  ASSERT_GT(port, 0);
  const std::string cfg = write_config("stall.toml", port);
  int rc = 0;
  const json s = run_ffctl(cfg, "--duration 2", rc, "stall");
  ASSERT_TRUE(s.is_object()) << slurp(tmp("stall.err"));
  ASSERT_GE(s["faults"].get<long long>(), 1);
  EXPECT_EQ(s["fault_events"][0]["code"], "read_error") << s["fault_events"].dump();
  EXPECT_EQ(s["driver"]["fault"], "read_timeout") << s["driver"].dump();
  EXPECT_EQ(s["driver"]["read_timeouts"].get<long long>(), 1);
  EXPECT_EQ(s["driver"]["reads"].get<long long>(), 300);
  EXPECT_EQ(s["final_state"], "stopped");
  dev.signal(SIGTERM);
  EXPECT_EQ(dev.wait(), 0);
}

// Bad inputs only a device can refuse: exit 2, the key and the device named, no summary
// on stdout, nothing driven (no LCM log, and the simulator saw no D/A sample).
struct DeviceRow {
  const char* name;
  std::pair<std::string, std::string> repl;
  const char* expect;
};

TEST(IioSim, BadInputThatTheDeviceRefusesDrivesNothing) {
  REQUIRE_IIO_BACKEND();
  const DeviceRow rows[] = {
      {"channel", {"output_channel = 0", "output_channel = 3"},
       "backend.iio.output_channel = 3: beyond the device's channels: pihyst-dac has 1 buffered output channel(s) (voltage0)"},
      {"inchannel", {"input_channel = 0", "input_channel = 1"},
       "backend.iio.input_channel = 1: beyond the device's channels: pihyst-adc has 1 buffered input channel(s)"},
      {"device", {"output_device = \"pihyst-dac\"", "output_device = \"ad5791\""},
       "backend.iio.output_device = \"ad5791\": no such device at ip:127.0.0.1:"},  // + the port and its devices
      {"range", {"output_max_v = 10.0", "output_max_v = 12.0"},
       "backend.iio.output_max_v = 12: beyond what the D/A pihyst-dac voltage0 can produce ([0, 10] V"},
  };
  Child dev;
  const std::string cfg0 = write_config("bad0.toml", 0);
  const int port = start_sim(dev, {"--config", cfg0}, tmp("bad.sim.log"));
  ASSERT_GT(port, 0);
  for (const DeviceRow& r : rows) {
    SCOPED_TRACE(r.name);
    const std::string cfg = write_config(std::string("bad-") + r.name + ".toml", port, {r.repl});
    const std::string out = tmp(std::string("bad-") + r.name + ".out"), err = tmp(std::string("bad-") + r.name + ".err"),
                      log = tmp(std::string("bad-") + r.name + ".lcmlog");
    const int rc = sh(q(PIHYST_FFCTL) + " --config " + q(cfg) + " --duration 0.2 --summary json --lcm-log " + q(log) +
                      " > " + q(out) + " 2> " + q(err));
    EXPECT_EQ(rc, 2);
    EXPECT_NE(slurp(err).find(r.expect), std::string::npos) << slurp(err);
    EXPECT_EQ(slurp(out), "");
    EXPECT_FALSE(fs::exists(log));
  }
  dev.signal(SIGTERM);
  EXPECT_EQ(dev.wait(), 0);
  EXPECT_NE(slurp(tmp("bad.sim.log")).find(" 0 D/A samples"), std::string::npos) << slurp(tmp("bad.sim.log"));
}

// The kernel's own IIO test devices: run against iio_dummy where it is loaded.
TEST(IioKernel, IioDummyContextLists) {
  std::string found;
  std::error_code ec;
  if (fs::is_directory("/sys/bus/iio/devices", ec))
    for (const auto& e : fs::directory_iterator("/sys/bus/iio/devices", ec)) {
      const std::string name = slurp((e.path() / "name").string());
      if (name.rfind("iio_dummy", 0) == 0 || name.rfind("dummy", 0) == 0) found = e.path().filename().string();
    }
  if (found.empty())
    GTEST_SKIP() << "no iio_dummy device in /sys/bus/iio/devices (this kernel has not loaded iio_dummy: "
                    "modprobe iio_dummy, then configfs iio/devices/dummy): the local: backend is not tested here";
  if (sh("command -v iio_info > /dev/null 2>&1") != 0) GTEST_SKIP() << "iio_info (libiio-utils) is not installed";
  const std::string out = tmp("dummy.txt");
  EXPECT_EQ(sh("timeout 20 iio_info -u local: > " + q(out) + " 2>&1"), 0) << slurp(out);
  EXPECT_NE(slurp(out).find(found), std::string::npos) << slurp(out);
}

}  // namespace

namespace {

// The Comedi backend against the kernel's comedi_test board (a simulated AI/AO), where
// it is configured (modprobe comedi_test; comedi_config /dev/comediN comedi_test).
TEST(ComediKernel, ComediTestBoardRuns) {
  if (!pihyst::ffctl::comedi_backend_built())
    GTEST_SKIP() << "this build has no Comedi backend (comedilib was not found by pkg-config)";
  std::string device;
  const std::string procfs = slurp("/proc/comedi");
  if (procfs.find("comedi_test") != std::string::npos)
    for (int i = 0; i < 16 && device.empty(); ++i)
      if (fs::exists("/dev/comedi" + std::to_string(i))) device = "/dev/comedi" + std::to_string(i);
  if (device.empty())
    GTEST_SKIP() << "no comedi_test board (/proc/comedi does not list it: this kernel has not loaded and configured "
                    "comedi_test, e.g. modprobe comedi_test; comedi_config /dev/comedi0 comedi_test): the Comedi backend "
                    "is not run here";
  const std::string cfg = tmp("comedi.toml");
  std::ofstream(cfg) << pihyst::test::config_text(
      "comedi.toml", {{"device = \"/dev/comedi0\"", "device = \"" + device + "\""}, {"output_min_v = 0.0", "output_min_v = 0.0"}});
  int rc = 0;
  const json s = run_ffctl(cfg, "--duration 0.2", rc, "comedi");
  ASSERT_TRUE(s.is_object()) << slurp(tmp("comedi.err"));
  EXPECT_EQ(s["backend"], "comedi");
  EXPECT_EQ(s["driver"]["fault"], "none") << s["driver"].dump();
  EXPECT_GT(s["driver"]["writes"].get<long long>(), 0);
}

}  // namespace
