#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include <pihyst/ffctl/ffctl.hpp>
#include <pihyst/ffctl/ffctl_config.hpp>
#include <pihyst/text/number_text.hpp>

using namespace pihyst::runtime;
using namespace pihyst::driver;
using namespace pihyst::ffctl;

namespace {

const std::string kModel = std::string(PIHYST_SOURCE_DIR) + "/configs/models/tan2009-sec3d.toml";

// 7 lines; a case's extra text starts on line 8.
std::string base(const std::string& trajectory_extra = "") {
  return "[model]\n"
         "file = \"" + kModel + "\"\n"
         "[trajectory]\n"
         "kind = \"triangle\"\n"
         "frequency_hz = 8.0\n"
         "z_min_um = 0.6\n"
         "z_max_um = 15.0\n" + trajectory_extra;
}

std::string error_of(const std::string& text) {
  try {
    (void)parse_ffctl_config(text, "t.toml", PIHYST_SOURCE_DIR);
  } catch (const pihyst::io::InputError& e) {
    return e.what();
  }
  return "(accepted)";
}

// Two [[axis]] tables (triangles, the paper's static model), then `extra` at the top level.
std::string two_axes(const std::string& extra = "", const std::string& axis1_extra = "") {
  auto axis = [](const std::string& name, const std::string& more) {
    return "[[axis]]\nname = \"" + name + "\"\n[axis.model]\nfile = \"" + kModel +
           "\"\n[axis.trajectory]\nkind = \"triangle\"\nfrequency_hz = 8.0\nz_min_um = 2.0\nz_max_um = 13.0\n" + more;
  };
  return extra + axis("x", "") + axis("y", axis1_extra);
}

TEST(FfctlConfig, ShippedSimConfigParses) {
  const FfctlConfig c = load_ffctl_config(std::string(PIHYST_SOURCE_DIR) + "/configs/sim.toml");
  EXPECT_EQ(c.method, pihyst::Method::singularity_free);
  EXPECT_EQ(c.trajectory.kind, TrajectoryKind::triangle);
  EXPECT_DOUBLE_EQ(c.trajectory.triangle.frequency_hz, 8.0);
  EXPECT_DOUBLE_EQ(c.loop.rate_hz, 10000.0);
  EXPECT_EQ(c.model.play_thresholds.size(), 12u);
  EXPECT_EQ(c.sim.dac_bits, 16);
  EXPECT_DOUBLE_EQ(c.sim.sensor_resolution_um, 0.08);
  EXPECT_EQ(c.lcm.url, "");
  EXPECT_EQ(c.lcm.batch_size, 100);
}

TEST(FfctlConfig, ShippedCanConfigParses) {
  const FfctlConfig c = load_ffctl_config(std::string(PIHYST_SOURCE_DIR) + "/configs/can.toml");
  EXPECT_EQ(c.backend, BackendKind::can);
  EXPECT_EQ(c.can.transport, "unix:/tmp/pihyst-can.sock");
  EXPECT_FALSE(c.can.fd);
  EXPECT_EQ(c.can.id_base, 0x100u);
  EXPECT_DOUBLE_EQ(c.can.heartbeat_timeout_s, 0.5);
  EXPECT_DOUBLE_EQ(c.loop.rate_hz, 1000.0);
  EXPECT_DOUBLE_EQ(c.loop.safety.output_max_v, 10.0);  // the CAN D/A range
  EXPECT_EQ(c.sim.dac_bits, 16);                       // the plant ffcan-sim serves
  const FfctlConfig fd = parse_ffctl_config(base("[backend]\nkind = \"can\"\n[backend.can]\ntransport = \"can:vcan0\"\n"
                                                 "fd = true\nid_base = 0x7FC\n"),
                                            "t.toml", PIHYST_SOURCE_DIR);
  EXPECT_EQ(fd.can.transport, "can:vcan0");
  EXPECT_TRUE(fd.can.fd);
  EXPECT_EQ(fd.can.id_base, 0x7FCu);
}

TEST(FfctlConfig, EmbeddedDefaultIsTheShippedSimConfig) {
  const FfctlConfig e = embedded_default_config();
  const FfctlConfig f = load_ffctl_config(std::string(PIHYST_SOURCE_DIR) + "/configs/sim.toml");
  EXPECT_EQ(e.model.play_weights, f.model.play_weights);
  EXPECT_EQ(e.model.dz_weights, f.model.dz_weights);
  EXPECT_EQ(e.trajectory.describe(), f.trajectory.describe());
  EXPECT_EQ(e.sim.weight_beta, f.sim.weight_beta);
  EXPECT_EQ(e.loop.safety.slew_rate_v_per_s, f.loop.safety.slew_rate_v_per_s);
  // docs/ffctl.md: the embedded default has no live bus (a file without lcm.url gets udpm)
  EXPECT_EQ(e.lcm.url, "");
  EXPECT_EQ(f.lcm.url, "");
}

TEST(FfctlConfig, MinimalConfigTakesDefaults) {
  const FfctlConfig c = parse_ffctl_config(base(), "t.toml", PIHYST_SOURCE_DIR);
  EXPECT_EQ(c.lcm.url, "udpm://239.255.76.67:7667?ttl=0");
  EXPECT_FALSE(c.lcm.commands);
  EXPECT_EQ(c.loop.priority, 50);
  EXPECT_FALSE(c.loop.realtime);
  EXPECT_EQ(c.sim.fault.kind, FaultKind::none);
  EXPECT_EQ(parse_ffctl_config(base("[compensator]\nmethod = \"preview\"\n"), "t.toml", PIHYST_SOURCE_DIR).method,
            pihyst::Method::preview);
}

struct BadCase {
  std::string extra;     // appended after line 7
  std::string expected;  // the whole message, at the refused key's line (the section's for a key it lacks)
};

TEST(FfctlConfig, BadInputNamesFieldAndValue) {
  const std::vector<BadCase> cases = {
      {"[loops]\n", "t.toml:8: unknown key 'loops' (allowed: model, compensator, backend, trajectory, loop, lcm, safety, control, ilc, axis, coupling)"},
      {"[loop]\nrate_hz = \"fast\"\n", "t.toml:9: loop.rate_hz = \"fast\": expected a number, got a string"},
      {"[loop]\nrate_hz = 0\n", "t.toml:9: loop.rate_hz = 0: must be a number in [1, 100000]"},
      {"[loop]\npriority = 120\n", "t.toml:9: loop.priority = 120: must be an integer in [1, 99]"},
      {"[loop]\nrealtime = 1\n", "t.toml:9: loop.realtime = 1: expected true or false, got an integer"},
      {"[loop]\nperiod = 1\n",
       "t.toml:9: unknown key 'loop.period' (allowed: rate_hz, overrun_policy, realtime, priority, lock_memory, cpu, cpu_dma_latency_us, cpu_dma_latency_required, start_armed)"},
      {"[compensator]\nmethod = \"kuhnen\"\n",
       "t.toml:9: compensator.method = \"kuhnen\": must be \"singularity-free\", \"preview\" or \"classical\""},
      {"[backend]\nkind = \"canopen\"\n",
       "t.toml:9: backend.kind = \"canopen\": must be \"sim\" (the simulated plant, in process), \"can\" (SocketCAN, "
       "docs/can-protocol.md), \"iio\" (analog channels through libiio) or \"comedi\" (through comedilib; "
       "docs/ffctl.md \"DAQ backend\")"},
      {"[backend]\nkind = \"can\"\n",
       "t.toml:8: backend.kind = \"can\" needs a [backend.can] section (transport = \"unix:PATH\" or \"can:IFNAME\")"},
      {"[backend.can]\ntransport = \"tcp:x\"\n",
       "t.toml:9: backend.can.transport = \"tcp:x\": must be \"can:IFNAME\" (SocketCAN) or \"unix:PATH\" (AF_UNIX "
       "SOCK_SEQPACKET, e.g. ffcan-sim)"},
      {"[backend.can]\ntransport = \"can:\"\n",
       "t.toml:9: backend.can.transport = \"can:\": an interface name has 1 to 15 characters"},
      {"[backend.can]\ntransport = \"unix:\"\n",
       "t.toml:9: backend.can.transport = \"unix:\": a socket path has 1 to 107 characters"},
      {"[backend.can]\ntransport = 5\n", "t.toml:9: backend.can.transport = 5: expected a string, got an integer"},
      {"[backend.can]\nid_base = 0x7FD\n",
       "t.toml:9: backend.can.id_base = 0x7FD: must be at most 0x7FC (2044): base + 3 must stay an 11-bit standard "
       "identifier (<= 0x7FF)"},
      {"[backend.can]\nid_base = -1\n", "t.toml:9: backend.can.id_base = -1: must be an integer in [0, 536870911]"},
      {"[backend.can]\nid_base = 1.5\n", "t.toml:9: backend.can.id_base = 1.5: expected an integer, got a number"},
      {"[backend.can]\nfd = \"yes\"\n", "t.toml:9: backend.can.fd = \"yes\": expected true or false, got a string"},
      {"[backend.can]\nheartbeat_timeout_s = -1\n",
       "t.toml:9: backend.can.heartbeat_timeout_s = -1: must be a number in [0, 60] s (0: not checked)"},
      {"[backend.can]\ntimeout_s = inf\n", "t.toml:9: backend.can.timeout_s = inf: must be a finite number"},
      {"[backend.can]\nconnect_timeout_s = 1000\n",
       "t.toml:9: backend.can.connect_timeout_s = 1000: must be a number in [0, 600] s"},
      {"[backend.can]\ndac_max_v = 0\n", "t.toml:9: backend.can.dac_max_v = 0: must be finite and > backend.can.dac_min_v = 0"},
      {"[backend.can]\nbitrate = 500000\n",
       "t.toml:9: unknown key 'backend.can.bitrate' (allowed: transport, fd, id_base, timeout_s, heartbeat_timeout_s, "
       "connect_timeout_s, dac_min_v, dac_max_v)"},
      {"[backend]\nkind = \"can\"\n[backend.can]\ntimeout_s = 0.0001\n",
       "t.toml:11: backend.can.timeout_s = 0.0001: must be less than half the loop period (5e-05 s at loop.rate_hz = "
       "10000)"},
      {"[backend]\nkind = \"can\"\n[backend.can]\ndac_max_v = 8.0\n",
       kModel + ": input range [0, 10] V exceeds the usable output range [0, 8] V (safety.output_min_v/max_v within "
                "the D/A and amplifier ranges); narrow [input] in the model file"},
      {"[backend.sim]\ndac_bits = 30\n", "t.toml:9: backend.sim.dac_bits = 30: must be an integer in [2, 24]"},
      {"[backend.sim]\nsensor_noise_um = -1\n", "t.toml:9: backend.sim.sensor_noise_um = -1: must be finite and >= 0"},
      {"[backend.sim]\nweight_alpha = [1.0]\n",
       "t.toml:8: backend.sim.play_thresholds, weight_alpha and weight_beta go together (give all three)"},
      {"[backend.sim.fault]\nkind = \"gremlins\"\n",
       "t.toml:9: backend.sim.fault.kind = \"gremlins\": must be \"none\", \"sensor_dropout\", \"nan_reading\", "
       "\"stuck_dac\", \"late_samples\" or \"driver_error\""},
      {"amplitudes_um = [1.0]\n",
       "t.toml:8: unknown key 'trajectory.amplitudes_um' (allowed: kind, frequency_hz, z_min_um, z_max_um, turnaround)"},
      {"[lcm]\nurl = \"http://x\"\n",
       "t.toml:9: lcm.url = \"http://x\": must start with udpm://, memq://, tcpq:// or file://"},
      {"[lcm]\nbatch_size = 0\n", "t.toml:9: lcm.batch_size = 0: must be an integer in [1, 10000]"},
      {"[lcm]\nring_capacity = 1000\n", "t.toml:9: lcm.ring_capacity = 1000: must be an integer in [1024, 16777216]"},
      {"[lcm]\nring_capacity = 3000\n", "t.toml:9: lcm.ring_capacity = 3000: must be a power of two in [1024, 16777216]"},
      {"[lcm]\ncommands = true\nurl = \"\"\n",
       "t.toml:9: lcm.commands = true: needs lcm.url (commands arrive on the live bus)"},
      {"[lcm]\ntrace_channel = \"a b\"\n",
       "t.toml:9: lcm.trace_channel = \"a b\": must be 1-63 characters of letters, digits, _ - / ."},
      {"[safety]\nslew_rate_v_per_s = nan\n", "t.toml:9: safety.slew_rate_v_per_s = nan: must be a finite number"},
      {"[safety]\nsafe_output_v = 12.0\n",
       "t.toml:9: safety.safe_output_v = 12: must lie in [safety.output_min_v, safety.output_max_v]"},
      {"[safety]\nsensor_timeout_s = 2\n", "t.toml:9: safety.sensor_timeout_s = 2: must be a number in [0, 1] s"},
      {"[safety]\noutput_max_v = 10.5\n",
       "t.toml:9: safety.output_max_v = 10.5: must be finite, > safety.output_min_v and <= the driver's usable maximum 10 V"},
      {"[safety]\noutput_max_v = 9.0\n",
       kModel + ": input range [0, 10] V exceeds the usable output range [0, 9] V (safety.output_min_v/max_v within "
                "the D/A and amplifier ranges); narrow [input] in the model file"},
      {"[backend.sim]\namplifier_max_v = 80.0\n",
       kModel + ": input range [0, 10] V exceeds the usable output range [0, 8] V (safety.output_min_v/max_v within "
                "the D/A and amplifier ranges); narrow [input] in the model file"},
  };
  for (const BadCase& c : cases) EXPECT_EQ(error_of(base() + c.extra), c.expected) << c.extra;
}

TEST(FfctlConfig, BadTrajectoryNamesFieldAndValue) {
  auto traj = [](const std::string& body) { return "[model]\nfile = \"" + kModel + "\"\n[trajectory]\n" + body; };
  EXPECT_EQ(error_of(traj("kind = \"square\"\n")),
            "t.toml:4: trajectory.kind = \"square\": must be \"triangle\", \"ramps\", \"sines\", \"csv\", \"steps\" or, "
            "for a pair of axes, \"raster\"");
  EXPECT_EQ(error_of(traj("kind = \"triangle\"\nfrequency_hz = -8\n")),
            "t.toml:5: trajectory.frequency_hz = -8: must be a number in [1e-06, 50000] Hz");
  EXPECT_EQ(error_of(traj("frequency_hz = 8\n")),
            "t.toml:3: missing trajectory.kind (\"triangle\", \"ramps\", \"sines\", \"csv\", \"steps\" or, for a pair of "
            "axes, \"raster\")");
  EXPECT_EQ(error_of(traj("kind = \"csv\"\n")),
            "t.toml:3: missing trajectory.file (a CSV with columns t,z) for kind = \"csv\"");
  EXPECT_EQ(error_of(traj("kind = \"sines\"\namplitudes_um = [1.0, 2.0]\nfrequencies_hz = [3.0]\n")),
            "t.toml:6: trajectory.frequencies_hz: has 1 elements, expected 2 (one per amplitude)");
  EXPECT_EQ(error_of(traj("kind = \"ramps\"\nvelocity_min_um_s = 0\n")),
            "t.toml:5: trajectory.velocity_min_um_s = 0: must be a finite number >= 1e-06 um/s");
  const std::string missing = error_of(traj("kind = \"csv\"\nfile = \"no/such.csv\"\n"));
  EXPECT_NE(missing.find("no/such.csv"), std::string::npos) << missing;
}

TEST(FfctlConfig, MissingPiecesAreNamed) {
  EXPECT_EQ(error_of("[trajectory]\nkind = \"triangle\"\n"), "t.toml: missing section [model] (file = \"MODEL.toml\")");
  EXPECT_EQ(error_of("[model]\n[trajectory]\nkind = \"triangle\"\n"),
            "t.toml:1: missing model.file (a model file, see docs/model-file.md)");
  EXPECT_EQ(error_of("[model]\nfile = \"" + kModel + "\"\n"), "t.toml: missing section [trajectory]");
  const std::string nofile = error_of("[model]\nfile = \"nope.toml\"\n[trajectory]\nkind = \"triangle\"\n");
  EXPECT_NE(nofile.find("nope.toml"), std::string::npos) << nofile;
  const std::string syntax = error_of("[model\n");
  EXPECT_EQ(syntax.rfind("t.toml:1: TOML syntax:", 0), 0u) << syntax;
}

// Refusals that come from the parts the configuration builds.
// Refused when the configuration is read (validated once), not when ffctl starts.
std::string refusal(const std::string& text) {
  try {
    (void)parse_ffctl_config(text, "t.toml", PIHYST_SOURCE_DIR);
  } catch (const pihyst::io::InputError& e) {
    return e.what();
  }
  return "accepted";
}

std::string write_temp(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + "/pihyst_" + std::to_string(::getpid()) + "_" + name;
  std::ofstream(path) << text;
  return path;
}

TEST(FfctlConfig, SimPlantFromAModelFile) {
  const std::string model = write_temp("plant_model.toml",
                                       "[play]\nthresholds = [0, 1]\nweights = [2, 1]\n"
                                       "[dead_zone]\nthresholds = [0]\nweights = [1]\n"
                                       "[input]\nmin = 0\nmax = 5\n[output]\noffset = -100\n");
  // 7 lines, as base()'s: the model compensates its own plant, in the sensor's coordinates
  auto with = [&](const std::string& sim) {
    return "[model]\nfile = \"" + model + "\"\n[trajectory]\nkind = \"triangle\"\nfrequency_hz = 8.0\n"
           "z_min_um = -99\nz_max_um = -92\n[backend.sim]\nmodel_file = \"" + model + "\"\n" + sim;
  };
  // the plant is the model; the keys after it override what it sized
  const FfctlConfig c = parse_ffctl_config(with("sensor_max_um = -70\namplifier_gain = 20\n"), "t.toml", PIHYST_SOURCE_DIR);
  EXPECT_EQ(c.sim_model_path, model);
  EXPECT_EQ(c.sim.play_thresholds, (std::vector<double>{0.0, 1.0}));
  EXPECT_EQ(c.sim.weight_alpha, (std::vector<double>{2.0, 1.0}));
  EXPECT_EQ(c.sim.weight_beta, (std::vector<double>{0.0, 0.0}));
  EXPECT_EQ(c.sim.sensor_offset_um, -100.0);
  EXPECT_EQ(c.sim.dac_max_v, 5.0);
  EXPECT_EQ(c.sim.amplifier_gain, 20.0);
  EXPECT_EQ(c.sim.amplifier_max_v, 100.0);  // 20 x 5 V: the gain is read before the model
  EXPECT_NEAR(c.sim.sensor_min_um, -107.0, 1e-12);  // -100 + 0 - 14/2 (by hand)
  EXPECT_EQ(c.sim.sensor_max_um, -70.0);            // given
  // the actuator once: a model file and the plant's own arrays are refused
  EXPECT_EQ(refusal(with("dz_weights = [1]\n")),
            "t.toml:8: backend.sim.model_file and backend.sim.dz_weights both give the actuator: give one");
  const std::string missing = refusal(base("[backend.sim]\nmodel_file = \"no-such-model.toml\"\n"));
  EXPECT_NE(missing.find("no-such-model.toml: cannot open model file (no such file)"), std::string::npos) << missing;
}

TEST(FfctlConfig, CompensatorRefusalsNameTheModel) {
  EXPECT_EQ(refusal(base("[compensator]\nmethod = \"classical\"\n")),
            kModel + ": classical compensator: play.weights (S_k)[0] = -1.603: classical inverse (eq 9) needs every "
                     "cumulative play weight sum S_k clearly positive (S_k > zero_tolerance x max |S_k|; use the "
                     "singularity-free method)");
  // N x M are capacities: any model up to the loop's maximum is taken, a larger one is
  // refused with the limits.
  const std::string five = write_temp("five_plays.toml",
                                      "[play]\nthresholds = [0, 1, 2, 3, 4]\nweights = [1, 0.1, 0.1, 0.1, 0.1]\n"
                                      "[dead_zone]\nthresholds = [0]\nweights = [1]\n[input]\nmin = 0.0\nmax = 10.0\n");
  // (a triangle within the models' reach: 0..10 um; the default 15 um is beyond these)
  EXPECT_EQ(refusal("[model]\nfile = \"" + five + "\"\n[trajectory]\nkind = \"triangle\"\nz_max_um = 10.0\n"), "accepted");
  auto plays = [](std::size_t n) {
    std::string r = "[play]\nthresholds = [", w = "weights = [";
    for (std::size_t k = 0; k < n; ++k) {
      r += (k ? ", " : "") + std::to_string(0.01 * static_cast<double>(k));
      w += k ? ", 0.001" : "1";
    }
    return r + "]\n" + w + "]\n[dead_zone]\nthresholds = [0]\nweights = [1]\n[input]\nmin = 0.0\nmax = 10.0\n";
  };
  const std::string most = write_temp("max_plays.toml", plays(max_loop_plays));
  EXPECT_EQ(refusal("[model]\nfile = \"" + most + "\"\n[trajectory]\nkind = \"triangle\"\nz_max_um = 10.0\n"), "accepted");
  const std::string over = write_temp("too_many_plays.toml", plays(max_loop_plays + 1));
  EXPECT_EQ(refusal("[model]\nfile = \"" + over + "\"\n[trajectory]\nkind = \"triangle\"\n"),
            over + ": model has 129 plays and 1 dead zones; the real-time loop takes at most 128 plays and 8 dead zones");
}

// A rate-dependent model (play.rate_slopes): the loop recomputes the weights every
// sample; its rate estimate steps once per loop period, and it has no preview.
constexpr const char* kRateModel =
    "[play]\nthresholds = [0, 1, 2, 3]\nweights = [1, 0.2, 0.2, 0.2]\nrate_slopes = [-0.001, 0, 0, 0]\n"
    "[dead_zone]\nthresholds = [0]\nweights = [1]\n[input]\nmin = 0.0\nmax = 10.0\n"
    "[rate]\nsource = \"desired_output\"\nsample_period = 0.0001\n";

TEST(FfctlConfig, RateDependentModelIsCheckedAgainstTheLoop) {
  const std::string rate = write_temp("rate_model.toml", kRateModel);
  const std::string head = "[model]\nfile = \"" + rate + "\"\n[trajectory]\nkind = \"triangle\"\nz_min_um = 0.5\nz_max_um = 3\n";
  EXPECT_EQ(refusal(head), "accepted");
  FfctlConfig ok = parse_ffctl_config(head, "t.toml", PIHYST_SOURCE_DIR);
  FfctlRunner runner(ok);  // builds the rate-dependent compensator for the loop
  EXPECT_EQ(refusal(head + "[compensator]\nmethod = \"preview\"\n"),
            rate + ": compensator.method = preview: not available for a rate-dependent model (play.rate_slopes); use "
                   "singularity-free or classical");
  EXPECT_EQ(refusal(head + "[loop]\nrate_hz = 1000.0\n"),
            rate + ": rate.sample_period = 0.0001 s but the loop period is 0.001 s (loop.rate_hz = 1000); "
                   "the rate is estimated once per loop sample, so they must be equal");
}

TEST(FfctlConfig, OverrunPolicy) {
  EXPECT_EQ(parse_ffctl_config(base(""), "t.toml", PIHYST_SOURCE_DIR).loop.overrun_policy, OverrunPolicy::catch_up);
  EXPECT_EQ(parse_ffctl_config(base("[loop]\noverrun_policy = \"skip\"\n"), "t.toml", PIHYST_SOURCE_DIR)
                .loop.overrun_policy,
            OverrunPolicy::skip);
  EXPECT_EQ(refusal(base("[loop]\noverrun_policy = \"drop\"\n")),
            "t.toml:9: loop.overrun_policy = \"drop\": must be \"catch-up\" or \"skip\"");
}

}  // namespace

namespace {

TEST(FfctlConfig, EveryShippedConfigParsesAndBuilds) {
  for (const char* name : {"sim", "ramps", "sines", "can"}) {  // "can" connects at start(), not here
    SCOPED_TRACE(name);
    const FfctlConfig c = load_ffctl_config(std::string(PIHYST_SOURCE_DIR) + "/configs/" + name + ".toml");
    EXPECT_NO_THROW(FfctlRunner r(c));
  }
  EXPECT_EQ(load_ffctl_config(std::string(PIHYST_SOURCE_DIR) + "/configs/ramps.toml").trajectory.kind, TrajectoryKind::ramps);
  EXPECT_EQ(load_ffctl_config(std::string(PIHYST_SOURCE_DIR) + "/configs/sines.toml").trajectory.kind, TrajectoryKind::sines);
}

}  // namespace

namespace {

// The allowed list of an unknown-key refusal: "(allowed: a, b, c)" -> {a, b, c}.
std::vector<std::string> allowed_in(const std::string& message) {
  const auto open = message.find("(allowed: ");
  std::vector<std::string> keys;
  if (open == std::string::npos) return keys;
  std::string list = message.substr(open + 10, message.size() - open - 11);
  for (std::size_t at = 0; at <= list.size();) {
    const auto comma = list.find(", ", at);
    keys.push_back(list.substr(at, comma == std::string::npos ? std::string::npos : comma - at));
    if (comma == std::string::npos) break;
    at = comma + 2;
  }
  return keys;
}

// The table config_keys() lists is the one the parser reads with: every section refuses
// an unknown key naming exactly the table's keys of that section.
TEST(FfctlConfig, KeyTableIsWhatTheParserAllows) {
  const std::vector<ConfigKey> table = config_keys();
  auto keys_of = [&](const std::string& section, const std::string& kind) {
    std::vector<std::string> v;
    for (const ConfigKey& k : table) {
      const auto dot = k.name.rfind('.');
      const std::string sec = dot == std::string::npos ? "" : k.name.substr(0, dot);
      if (sec == section && (k.when.empty() || k.when == "trajectory.kind = \"" + kind + "\""))
        v.push_back(k.name.substr(dot == std::string::npos ? 0 : dot + 1));
    }
    return v;
  };
  // A file that has the section, with one key it does not know.
  struct Section {
    std::string name, text, kind;
  };
  const std::string traj = "[trajectory]\nkind = \"";
  const std::string model = "[model]\nfile = \"" + kModel + "\"\n";
  const std::vector<Section> sections = {
      {"", "not_a_key = 1\n" + model + traj + "triangle\"\n", ""},
      {"model", "[model]\nnot_a_key = 1\n" + traj + "triangle\"\n", ""},
      {"compensator", base("[compensator]\nnot_a_key = 1\n"), ""},
      {"backend", base("[backend]\nnot_a_key = 1\n"), ""},
      {"backend.can", base("[backend.can]\nnot_a_key = 1\n"), ""},
      {"backend.iio", base("[backend.iio]\nnot_a_key = 1\n"), ""},
      {"backend.comedi", base("[backend.comedi]\nnot_a_key = 1\n"), ""},
      {"backend.sim", base("[backend.sim]\nnot_a_key = 1\n"), ""},
      {"backend.sim.fault", base("[backend.sim.fault]\nnot_a_key = 1\n"), ""},
      {"backend.sim.disturbance", base("[backend.sim.disturbance]\nnot_a_key = 1\n"), ""},
      {"backend.sim.creep", base("[backend.sim.creep]\nnot_a_key = 1\n"), ""},
      {"control", base("[control]\nnot_a_key = 1\n"), ""},
      {"control.pid", base("[control.pid]\nnot_a_key = 1\n"), ""},
      {"control.notch", base("[control.notch]\nnot_a_key = 1\n"), ""},
      {"ilc", base("[ilc]\nnot_a_key = 1\n"), ""},
      {"loop", base("[loop]\nnot_a_key = 1\n"), ""},
      {"lcm", base("[lcm]\nnot_a_key = 1\n"), ""},
      {"safety", base("[safety]\nnot_a_key = 1\n"), ""},
      {"trajectory", model + traj + "triangle\"\nnot_a_key = 1\n", "triangle"},
      {"trajectory", model + traj + "ramps\"\nnot_a_key = 1\n", "ramps"},
      {"trajectory", model + traj + "sines\"\nnot_a_key = 1\n", "sines"},
      {"trajectory", model + traj + "csv\"\nnot_a_key = 1\n", "csv"},
      {"trajectory", model + traj + "steps\"\nnot_a_key = 1\n", "steps"},
      {"trajectory", model + traj + "raster\"\nnot_a_key = 1\n", "raster"},
      {"coupling", two_axes("[coupling]\nnot_a_key = 1\n"), ""},
      {"backend.sim.coupling", two_axes("[backend.sim.coupling]\nnot_a_key = 1\n"), ""},
  };
  std::size_t listed = 0;
  for (const Section& s : sections) {
    const std::string m = error_of(s.text);
    EXPECT_NE(m.find("unknown key '" + (s.name.empty() ? "" : s.name + ".") + "not_a_key'"), std::string::npos) << m;
    const std::vector<std::string> want = keys_of(s.name, s.kind);
    EXPECT_EQ(allowed_in(m), want) << s.name << " " << s.kind;
    listed += want.size();
  }
  // every entry is in some section's list (trajectory.kind in all six of its kinds), but
  // axis.name (an [[axis]] table lists its sections too: MultiAxisConfig below)
  EXPECT_EQ(listed, table.size() + 5 - 1);
  for (const ConfigKey& k : table) {
    if (k.type == ConfigKey::Type::integer) {
      EXPECT_LT(k.min, k.max) << k.name;
    }
    EXPECT_STRNE(config_key_type_name(k.type), "unknown") << k.name;
  }
}

// A validator's refusal (ConfigError: field, index, value, reason) points at the line of
// the refused array element.
TEST(FfctlConfig, ValidatorErrorPointsAtTheElement) {
  const std::string text = base(
      "[backend.sim]\n"
      "play_thresholds = [\n"
      "  0.0,\n"
      "  0.5,\n"
      "  0.4,\n"
      "]\n"
      "weight_alpha = [1.0, 0.1, 0.1]\n"
      "weight_beta = [0.0, 0.0, 0.0]\n");
  EXPECT_EQ(error_of(text),
            "t.toml:12: backend.sim.play_thresholds[2] = 0.4: thresholds must be strictly increasing");
  SimPlantConfig c = SimPlantConfig::defaults();
  c.play_thresholds[3] = c.play_thresholds[2];
  try {
    c.validate();
    ADD_FAILURE() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "backend.sim.play_thresholds");
    EXPECT_EQ(e.index(), 3u);
    EXPECT_EQ(e.value(), pihyst::text::number_text(c.play_thresholds[2]));
    EXPECT_EQ(e.reason(), "thresholds must be strictly increasing");
  }
}

// compensator.method and `pihyst plan --method` read with one parser (pihyst::text::parse_method).
TEST(FfctlConfig, MethodSpellings) {
  for (const auto& [text, method] : std::vector<std::pair<std::string, pihyst::Method>>{
           {"singularity-free", pihyst::Method::singularity_free},
           {"singularity_free", pihyst::Method::singularity_free},
           {"classical", pihyst::Method::classical},
           {"preview", pihyst::Method::preview}}) {
    const std::string m = "[compensator]\nmethod = \"" + text + "\"\nallow_ill_conditioned = true\n";
    EXPECT_EQ(parse_ffctl_config(base(m), "t.toml", PIHYST_SOURCE_DIR).method, method) << text;
  }
}

}  // namespace

// A creep model's trajectory check (math.md §8.2): H = x on [0, 10] V (y in [0, 10]), no
// dead zone, one creep operator r = 0 with weight 1, whose state stays in [0, 10] V: z in
// [0, 20] (by hand; at rest z = 2x reaches it); the check allows 10 % of that span (2) beyond.
TEST(FfctlConfig, CreepModelReachesItsCreepShare) {
  const pihyst::io::ModelFile m = pihyst::io::parse_model(
      "[play]\nthresholds = [0.0, 5.0]\nweights = [1.0, 0.0]\n[dead_zone]\nthresholds = [0.0]\nweights = [1.0]\n"
      "[input]\nmin = 0.0\nmax = 10.0\n[creep]\nthresholds = [0.0]\ntime_constants = [0.01]\nweights = [1.0]\n",
      "creep.toml");
  TrajectorySpec spec;
  spec.kind = TrajectoryKind::triangle;
  spec.triangle = {1.0, 0.0, 21.5};
  EXPECT_NO_THROW(check_trajectory_reachable(spec, m, "creep.toml"));  // beyond H's [0, 10] + 1
  spec.triangle = {1.0, 0.0, 22.5};
  EXPECT_THROW(check_trajectory_reachable(spec, m, "creep.toml"), ConfigError);
}

namespace {

// Many axes: [[axis]] tables, [coupling] and [backend.sim.coupling] (docs/ffctl.md "Many axes").
TEST(FfctlConfig, MultiAxisConfig) {
  const std::string k = "[coupling]\nmatrix = [[1.0, 0.02], [0.03, 1.0]]\n"
                        "[backend.sim.coupling]\nmatrix = [[1.0, 0.04], [0.05, 1.0]]\n";
  const FfctlConfig c = parse_ffctl_config(two_axes(k, "[axis.backend.sim]\nsensor_noise_um = 0.05\n"), "t.toml",
                                           PIHYST_SOURCE_DIR);
  ASSERT_EQ(c.axes.size(), 2u);
  EXPECT_EQ(c.axes[0].name, "x");
  EXPECT_EQ(c.axes[1].name, "y");
  EXPECT_EQ(c.coupling, (std::vector<double>{1.0, 0.02, 0.03, 1.0}));  // row-major, as written
  EXPECT_EQ(c.sim_coupling, (std::vector<double>{1.0, 0.04, 0.05, 1.0}));
  EXPECT_DOUBLE_EQ(c.axes[1].sim.sensor_noise_um, 0.05);
  EXPECT_DOUBLE_EQ(c.axes[0].sim.sensor_noise_um, SimPlantConfig::defaults().sensor_noise_um);
  EXPECT_NE(c.axes[0].sim.seed, c.axes[1].sim.seed);  // each axis its own noise
  EXPECT_DOUBLE_EQ(c.trajectory.triangle.z_max_um, 13.0);  // the one-axis fields are axis 0's

  // the shipped raster
  const FfctlConfig r = load_ffctl_config(std::string(PIHYST_SOURCE_DIR) + "/configs/xy-raster.toml");
  ASSERT_EQ(r.axes.size(), 2u);
  EXPECT_EQ(r.axes[0].trajectory.kind, TrajectoryKind::raster);
  EXPECT_EQ(r.axes[0].trajectory.raster.axis, RasterAxis::fast);
  EXPECT_EQ(r.axes[1].trajectory.raster.axis, RasterAxis::slow);
  EXPECT_EQ(r.coupling.size(), 4u);
}

// [coupling] file: the K of a coupled model file (as pihyst identify writes it) for the
// same axes in the same order; other axes, or a matrix beside it, are refused.
TEST(FfctlConfig, CouplingFromACoupledModelFile) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("pihyst_cfg_coupled_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  {
    std::ofstream(dir / "x.toml") << std::ifstream(kModel).rdbuf();
  }
  auto write = [&](const std::string& a, const std::string& b) {
    std::ofstream(dir / "stage.toml") << "[coupling]\nmatrix = [[1.0, 0.031], [0.029, 1.0]]\n\n[[axis]]\nname = \"" << a
                                      << "\"\n[axis.model]\nfile = \"x.toml\"\n\n[[axis]]\nname = \"" << b
                                      << "\"\n[axis.model]\nfile = \"x.toml\"\n";
  };
  write("x", "y");
  const std::string k = "[coupling]\nfile = \"" + (dir / "stage.toml").string() + "\"\n";
  const FfctlConfig c = parse_ffctl_config(two_axes(k), "t.toml", PIHYST_SOURCE_DIR);
  EXPECT_EQ(c.coupling, (std::vector<double>{1.0, 0.031, 0.029, 1.0}));
  write("y", "x");
  EXPECT_NE(error_of(two_axes(k)).find("coupling.file = \"" + (dir / "stage.toml").string() +
                                       "\": its axes are y, x; this file's [[axis]] tables are x, y (the same axes, in the same order)"),
            std::string::npos)
      << error_of(two_axes(k));
  EXPECT_NE(error_of(two_axes(k + "matrix = [[1.0, 0.0], [0.0, 1.0]]\n")).find("coupling.file and coupling.matrix both give K"),
            std::string::npos);
  fs::remove_all(dir);
}

// A Comedi board's channel pair per axis: [axis.backend.comedi] gives each axis its channels,
// ranges, references and scaling; the device and subdevices stay the file's.
TEST(FfctlConfig, ComediChannelPairPerAxis) {
  const std::string top = "[backend]\nkind = \"comedi\"\n[backend.comedi]\ndevice = \"/dev/comedi7\"\n";
  auto axis = [](const std::string& name, int ch, const std::string& more) {
    return "[[axis]]\nname = \"" + name + "\"\n[axis.model]\nfile = \"" + kModel +
           "\"\n[axis.backend.comedi]\noutput_channel = " + std::to_string(ch) + "\ninput_channel = " + std::to_string(ch) +
           "\ninput_um_per_v = 3.0\ninput_um_offset = -5.0\n" + more +
           "[axis.trajectory]\nkind = \"triangle\"\nfrequency_hz = 8.0\nz_min_um = 2.0\nz_max_um = 13.0\n";
  };
  const FfctlConfig c =
      parse_ffctl_config(top + axis("x", 0, "") + axis("y", 2, "input_range = 1\ninput_aref = \"diff\"\n"), "t.toml", PIHYST_SOURCE_DIR);
  ASSERT_EQ(c.comedi.axes_channels.size(), 2u);
  EXPECT_EQ(c.comedi.device, "/dev/comedi7");
  EXPECT_EQ(c.comedi.axes_channels[1].output_channel, 2);
  EXPECT_EQ(c.comedi.axes_channels[1].input_range, 1);
  EXPECT_EQ(c.comedi.axes_channels[1].input_aref, "diff");
  EXPECT_EQ(c.comedi.axes_channels[0].input_aref, "ground");
  EXPECT_DOUBLE_EQ(c.axes[1].comedi_axis.input_um_per_v, 3.0);
  // two axes on one channel, the device in an axis's table, a bad reference: refused, named
  EXPECT_NE(error_of(top + axis("x", 0, "") + axis("y", 0, "")).find("axis[1].backend.comedi.output_channel = 0: axis[0] uses that channel"),
            std::string::npos)
      << error_of(top + axis("x", 0, "") + axis("y", 0, ""));
  EXPECT_NE(error_of(top + axis("x", 0, "") + axis("y", 1, "device = \"/dev/comedi1\"\n")).find("axis[1].backend.comedi.device: the device"),
            std::string::npos);
  EXPECT_NE(error_of(top + axis("x", 0, "") + axis("y", 1, "output_aref = \"floating\"\n")).find("axis[1].backend.comedi.output_aref"),
            std::string::npos)
      << error_of(top + axis("x", 0, "") + axis("y", 1, "output_aref = \"floating\"\n"));
}

TEST(FfctlConfig, MultiAxisBadInputNamesTheAxisField) {
  EXPECT_NE(error_of(two_axes("", "[axis.trajectory.x]\n")).find("unknown key 'axis[1].trajectory.x'"), std::string::npos)
      << error_of(two_axes("", "[axis.trajectory.x]\n"));
  // a per-axis key's error names the axis
  EXPECT_NE(error_of(two_axes("", "[axis.safety]\nslew_rate_v_per_s = -1.0\n")).find("axis[1].safety.slew_rate_v_per_s = -1"),
            std::string::npos)
      << error_of(two_axes("", "[axis.safety]\nslew_rate_v_per_s = -1.0\n"));
  std::string same = two_axes();
  same.replace(same.find("name = \"y\""), 10, "name = \"x\"");
  const std::string dup = error_of(same);
  EXPECT_NE(dup.find("axis[1].name = \"x\": duplicate: axis[0] has that name"), std::string::npos) << dup;
  EXPECT_NE(error_of(two_axes("[coupling]\nmatrix = [[1.0, 0.0]]\n")).find("coupling.matrix = an array: has 1 rows, expected 2 (2 x 2"),
            std::string::npos)
      << error_of(two_axes("[coupling]\nmatrix = [[1.0, 0.0]]\n"));
  EXPECT_NE(error_of(two_axes("[coupling]\nmatrix = [[1.0, nan], [0.0, 1.0]]\n")).find("coupling.matrix[0][1] = nan: must be a finite number"),
            std::string::npos)
      << error_of(two_axes("[coupling]\nmatrix = [[1.0, nan], [0.0, 1.0]]\n"));
  EXPECT_NE(error_of(two_axes("[coupling]\nmatrix = [[1.0, 2.0], [0.5, 1.0]]\n")).find("coupling.matrix"), std::string::npos);
  EXPECT_NE(error_of(two_axes("[coupling]\nmatrix = [[1.0, 1.0], [1.0, 1.000000001]]\n")).find("above the bound 1e6"),
            std::string::npos)
      << error_of(two_axes("[coupling]\nmatrix = [[1.0, 1.0], [1.0, 1.000000001]]\n"));
  EXPECT_NE(error_of("[coupling]\nmatrix = [[1.0]]\n" + base()).find("coupling: a coupling matrix needs [[axis]] tables"),
            std::string::npos);
  // a top-level per-axis section in a file with [[axis]] tables
  EXPECT_NE(error_of("[safety]\nmax_stop_s = 1.0\n" + two_axes()).find("[safety] is an axis's"), std::string::npos);
  // more axes than the loop's capacity
  std::string five;
  for (int i = 0; i < 5; ++i) five += two_axes().substr(0, two_axes().find("[[axis]]", 1)).replace(17, 1, std::to_string(i));
  EXPECT_NE(error_of(five).find("5 [[axis]] tables: the loop takes 1 to 4 axes"), std::string::npos) << error_of(five);
}

}  // namespace
