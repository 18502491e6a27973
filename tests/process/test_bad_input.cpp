// Issue 7: the bad-input table. Every row runs a real program (`pihyst` or `ffctl`) as
// a process, in its own scratch directory, on one malformed input (a model file, a CSV,
// an ffctl configuration, a command line) and checks
//   - the exit status and the exact error text on stderr (file, field or line, value),
//   - nothing on stdout (no JSON result, no ffctl summary),
//   - the proof that nothing was written or driven: the output file (pihyst's --out,
//     --csv; ffctl's --lcm-log) does not exist afterwards, no temporary is left, and a
//     pre-existing output file is left byte for byte as it was (each row runs twice:
//     without and with one).
// Inputs that arrive while ffctl runs (faults injected into the simulated plant) are in
// the second table: there the proof is the LCM log, decoded, holding the D/A command at
// safety.safe_output_v from the fault sample to the end. ValidInputsDoWrite shows the
// same checks see output when the input is good, so they can fail.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli_fixture.hpp"
#include "ffctl_fixture.hpp"

namespace {

using pihyst::test::exists;
using pihyst::test::q;
using pihyst::test::sh;
using pihyst::test::slurp;
using Files = std::vector<std::pair<std::string, std::string>>;

enum class Program { pihyst, ffctl };

struct Row {
  std::string name;
  Program program;
  std::string args;              // run in the scratch directory, so paths are relative
  Files files;                   // written into the scratch directory first
  std::string expect;            // must occur in stderr
  int code;                      // expected exit status
  std::vector<std::string> outputs;  // files the command would write: must stay absent / unchanged
  std::string wrapper = "";      // e.g. "unshare -r " (rows that need it skip where it is refused)
};

// The Section III-D model (ill-conditioned: S_0 = -1.603 < 0), one statement per line
// so that the line numbers in the messages below are these.
const std::string kModel =
    "name = \"sec3d\"\n"                                                    // 1
    "[play]\n"                                                              // 2
    "thresholds = [0.0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.2, 1.6, 2.4, 3.2, 4.0, 5.0]\n"  // 3
    "weights = [-1.6030, 2.1478, 4.3923, -3.2764, 0.7664, 0.1845, 0.2283, 0.3222, 0.3515, 0.2176, 0.1358, "
    "-0.3989]\n"                                                            // 4
    "[dead_zone]\n"                                                         // 5
    "thresholds = [0.0, 8.0, 12.0]\n"                                       // 6
    "weights = [0.48538, -0.02548, -0.01384]\n"                             // 7
    "[input]\n"                                                             // 8
    "min = 0.0\n"                                                           // 9
    "max = 10.0\n"                                                          // 10
    "[singularity_free]\n"                                                  // 11
    "c = 1.0\n";                                                            // 12

const std::string kTrajectory = "t,z\n0,1\n0.001,2\n0.002,3\n";  // reachable: plan succeeds
const std::string kInput = "t,x\n0,0\n0.001,5\n0.002,2\n";        // inside [0, 10] V: simulate succeeds

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto p = text.find(from);
  if (p == std::string::npos) {
    ADD_FAILURE() << "no '" << from << "' to replace";
    return text;
  }
  return text.replace(p, from.size(), to);
}
std::string model_with(const std::string& from, const std::string& to) { return replaced(kModel, from, to); }

// configs/sim.toml (the model path absolute) with replacements, as c.toml.
Files config_with(std::vector<std::pair<std::string, std::string>> repl, Files more = {}) {
  more.emplace_back("c.toml", pihyst::test::sim_config_text(std::move(repl)));
  return more;
}
Files csv_trajectory_config(const std::string& csv) {
  return {{"c.toml", pihyst::test::sim_config_with_trajectory("[trajectory]\nkind = \"csv\"\nfile = \"t.csv\"\n\n")},
          {"t.csv", csv}};
}

// pihyst plan/simulate/identify with one bad piece.
Row plan(std::string name, std::string model, std::string traj, std::string expect, std::string method = "") {
  return {std::move(name), Program::pihyst,
          "plan --model m.toml --trajectory t.csv --out out.csv" + (method.empty() ? "" : " --method " + method),
          {{"m.toml", std::move(model)}, {"t.csv", std::move(traj)}}, std::move(expect), 2, {"out.csv"}};
}
Row simulate(std::string name, std::string model, std::string input, std::string expect) {
  return {std::move(name), Program::pihyst, "simulate --model m.toml --input x.csv --out out.csv",
          {{"m.toml", std::move(model)}, {"x.csv", std::move(input)}}, std::move(expect), 2, {"out.csv"}};
}
Row identify(std::string name, std::string data, std::string expect) {
  return {std::move(name), Program::pihyst, "identify --data d.csv --out fitted.toml",
          {{"d.csv", std::move(data)}}, std::move(expect), 2, {"fitted.toml"}};
}
// ffctl on a configuration: refused before the loop starts, so no LCM log.
const std::string kFfctlRun = "--config c.toml --duration 0.2 --summary json --lcm-log run.lcmlog";
Row ffctl(std::string name, Files files, std::string expect, std::string args = kFfctlRun, int code = 2) {
  return {std::move(name), Program::ffctl, std::move(args), std::move(files), std::move(expect), code, {"run.lcmlog"}};
}

std::vector<Row> rows() {
  const std::string plan_ok = "plan --model m.toml --trajectory t.csv --out out.csv";
  const Files plan_files = {{"m.toml", kModel}, {"t.csv", kTrajectory}};
  return {
      // ---- model file (pihyst plan / simulate / info) ----
      plan("ModelMissingKey", model_with("max = 10.0\n", ""), kTrajectory,
           "pihyst: m.toml: missing input.max (volts, highest input the actuator may receive)"),
      plan("ModelMissingSection", model_with("[dead_zone]\nthresholds = [0.0, 8.0, 12.0]\nweights = [0.48538, -0.02548, -0.01384]\n", ""),
           kTrajectory, "pihyst: m.toml: missing section [dead_zone]"),
      plan("ModelWrongTypeString", model_with("min = 0.0", "min = \"zero\""), kTrajectory,
           "pihyst: m.toml:9: input.min = \"zero\": expected a number, got a string"),
      plan("ModelWrongTypeScalarForArray", model_with("thresholds = [0.0, 8.0, 12.0]", "thresholds = 8.0"), kTrajectory,
           "pihyst: m.toml:6: dead_zone.thresholds = 8: expected an array of numbers, got a single number"),
      plan("ModelWrongTypeElement", model_with("[0.48538,", "[true,"), kTrajectory,
           "pihyst: m.toml:7: dead_zone.weights[0] = true: expected a number, got a boolean"),
      plan("ModelNaN", model_with("0.48538", "nan"), kTrajectory,
           "pihyst: m.toml: dead_zone.weights[0] = nan: must be a finite number"),
      plan("ModelNegativeFirstThreshold", model_with("[0.0, 0.05,", "[-0.5, 0.05,"), kTrajectory,
           "pihyst: m.toml: play.thresholds[0] = -0.5: the first threshold must be 0"),
      plan("ModelNegativeThreshold", model_with("0.05, 0.1, 0.2", "0.05, -0.1, 0.2"), kTrajectory,
           "pihyst: m.toml: play.thresholds[2] = -0.1: thresholds must be strictly increasing"),
      plan("ModelUnsortedThresholds", model_with("0.05, 0.1, 0.2", "0.1, 0.05, 0.2"), kTrajectory,
           "pihyst: m.toml: play.thresholds[2] = 0.05: thresholds must be strictly increasing"),
      plan("ModelSizeMismatch", model_with("weights = [-1.6030, 2.1478, 4.3923,", "weights = [-1.6030, 2.1478, "),
           kTrajectory, "pihyst: m.toml: play.weights has 11 elements, expected 12"),
      plan("ModelUnknownKey", model_with("c = 1.0\n", "c = 1.0\ngain = 3.0\n"), kTrajectory,
           "pihyst: m.toml:13: unknown key 'singularity_free.gain' (allowed: c, zero_tolerance, loop_bottom, loop_top)"),
      plan("ModelTomlSyntax", model_with("[input]", "[input"), kTrajectory, "pihyst: m.toml:8: TOML syntax error"),
      plan("ModelEmptyInputRange", model_with("max = 10.0", "max = -1.0"), kTrajectory,
           "pihyst: m.toml: input.max = -1: input range needs finite min < max"),
      plan("ModelRateSlopesWithoutRate",
           model_with("[dead_zone]", "rate_slopes = [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]\n[dead_zone]"), kTrajectory,
           "pihyst: m.toml: missing section [rate] (play.rate_slopes needs rate.sample_period)"),
      plan("ModelIllConditionedRefusedForClassical", kModel, kTrajectory,
           "pihyst: m.toml: play.weights (S_k)[0] = -1.603: classical inverse (eq 9) needs every cumulative play "
           "weight sum S_k clearly positive (S_k > zero_tolerance x max |S_k|; use the singularity-free method) "
           "(method classical)",
           "classical"),
      simulate("ModelBadConstantC", model_with("c = 1.0", "c = 0.0"), kInput,
               "pihyst: m.toml: singularity_free.c = 0: the constant c must be finite and > 0"),
      {"ModelUnknownSectionInfo", Program::pihyst, "info --model m.toml", {{"m.toml", kModel + "[plant]\ngain = 2\n"}},
       "pihyst: m.toml:13: unknown key 'plant' (allowed: name, description, play, dead_zone, input, singularity_free, rate)",
       2, {}},

      // ---- CSV (trajectory t,z; input t,x; identification data t,x,z) ----
      plan("CsvNonNumeric", kModel, "t,z\n0,1\n0.001,abc\n", "pihyst: t.csv line 3, column z: 'abc' is not a number"),
      plan("CsvMissingColumn", kModel, "t,y\n0,1\n", "pihyst: t.csv line 1: header must have the columns t,z (found: t,y)"),
      plan("CsvNaN", kModel, "t,z\n0,1\n0.001,nan\n", "pihyst: t.csv line 3, column z: nan is not a finite number"),
      plan("CsvNonMonotonicTime", kModel, "t,z\n0,1\n0.002,2\n0.001,3\n",
           "pihyst: t.csv line 4, column t: 0.001 is not after the previous t = 0.002 (time must increase)"),
      plan("CsvEmpty", kModel, "", "pihyst: t.csv: empty file (expected a header line and data rows)"),
      plan("CsvHeaderOnly", kModel, "t,z\n", "pihyst: t.csv: no data rows after the header"),
      plan("CsvRaggedRow", kModel, "t,z\n0,1\n0.001\n", "pihyst: t.csv line 3: 1 fields, expected 2 (as in the header)"),
      plan("CsvSetPointBeyondModelRange", kModel, "t,z\n0,1\n0.001,40\n",
           "pihyst: t.csv line 3: z = 40 is outside the model's reachable range [-0.038903207, 15.36543126] (its "
           "major loop over input [0, 10])"),
      simulate("CsvInfInput", kModel, "t,x\n0,0\n0.001,inf\n", "pihyst: x.csv line 3, column x: inf is not a finite number"),
      simulate("CsvInputBeyondModelRange", kModel, "t,x\n0,0\n0.001,11\n",
               "pihyst: x.csv line 3, column x: 11 V is outside the model's input range [0, 10] (m.toml)"),
      identify("CsvIdentifyInputBeyondRange", "t,x,z\n0,0,0\n0.001,12,1\n",
               "pihyst: d.csv line 3, column x: 12 V is outside the input range [0, 10] (--input-min/--input-max)"),
      identify("CsvIdentifyRepeatedColumn", "t,x,x\n0,0,0\n", "pihyst: d.csv line 1: header repeats column 'x'"),

      // ---- pihyst command line ----
      {"CliUnknownOption", Program::pihyst, plan_ok + " --bogus", plan_files,
       "The following argument was not expected: --bogus", 109, {"out.csv"}},
      {"CliMissingArgument", Program::pihyst, "plan --model m.toml --trajectory t.csv --out", plan_files,
       "--out: 1 required TEXT missing", 114, {"out.csv"}},
      {"CliMissingRequiredOption", Program::pihyst, "plan --model m.toml --out out.csv", plan_files,
       "--trajectory is required", 106, {"out.csv"}},
      {"CliNonNumericNumber", Program::pihyst, "repro nonperiodic --seed abc --csv out.csv", {},
       "--seed: 'abc' is not an integer", 105, {"out.csv"}},
      {"CliBadMethod", Program::pihyst, plan_ok + " --method fancy", plan_files,
       "--method: fancy not in {singularity-free,singularity_free,preview,classical}", 105, {"out.csv"}},
      {"CliUnknownCommand", Program::pihyst, "frobnicate --out out.csv", {},
       "pihyst: unknown command 'frobnicate' (expected one of: repro, plan, simulate, info, identify)", 109, {"out.csv"}},
      {"CliNonexistentModelFile", Program::pihyst, "plan --model nothere.toml --trajectory t.csv --out out.csv",
       {{"t.csv", kTrajectory}}, "pihyst: nothere.toml: cannot open model file", 2, {"out.csv"}},
      {"CliNonexistentDataFile", Program::pihyst, "identify --data nothere.csv --out fitted.toml", {},
       "pihyst: nothere.csv: cannot open CSV file (no such file)", 2, {"fitted.toml"}},
      {"CliIdentifyPlaysOutOfRange", Program::pihyst, "identify --data d.csv --out fitted.toml --plays 0",
       {{"d.csv", "t,x,z\n0,0,0\n0.001,1,1\n"}}, "--plays: 0 is outside [1, 200]", 105, {"fitted.toml"}},

      // ---- ffctl configuration (refused before the loop starts) ----
      ffctl("ConfigUnknownKey", config_with({{"priority = 50", "priority = 50\nturbo = true"}}),
            "ffctl: c.toml:52: unknown key 'loop.turbo' (allowed: rate_hz, overrun_policy, realtime, priority, lock_memory, cpu, "
            "start_armed)"),
      ffctl("ConfigWrongType", config_with({{"rate_hz = 10000.0", "rate_hz = \"fast\""}}),
            "ffctl: c.toml:48: loop.rate_hz = \"fast\": expected a number, got a string"),
      ffctl("ConfigRateOutOfRange", config_with({{"rate_hz = 10000.0", "rate_hz = 1e6"}}),
            "ffctl: c.toml:48: loop.rate_hz = 1000000: must be a number in [1, 100000]"),
      ffctl("ConfigPriorityOutOfRange", config_with({{"priority = 50", "priority = 0"}}),
            "ffctl: c.toml:51: loop.priority = 0: must be an integer in [1, 99]"),
      ffctl("ConfigBadMethod", config_with({{"method = \"singularity-free\"", "method = \"magic\""}}),
            "ffctl: c.toml:15: compensator.method = \"magic\": must be \"singularity-free\", \"preview\" or \"classical\""),
      ffctl("ConfigIllConditionedRefusedForClassical",
            config_with({{"method = \"singularity-free\"", "method = \"classical\""},
                         {"models/sim-identified-rate.toml", "models/tan2009-sec3d.toml"}}),
            "/configs/models/tan2009-sec3d.toml: classical compensator: play.weights (S_k)[0] = -1.603: classical "
            "inverse (eq 9) needs every cumulative play weight sum S_k clearly positive"),
      ffctl("ConfigMissingModelFile",
            {{"c.toml", replaced(pihyst::test::sim_config_text(), "file = \"" PIHYST_SOURCE_DIR
                                                                  "/configs/models/sim-identified-rate.toml\"",
                                 "file = \"nothere.toml\"")}},
            "/nothere.toml: cannot open model file"),
      ffctl("ConfigBadModelFile",
            {{"c.toml", replaced(pihyst::test::sim_config_text(), "file = \"" PIHYST_SOURCE_DIR
                                                                  "/configs/models/sim-identified-rate.toml\"",
                                 "file = \"m.toml\"")},
             {"m.toml", model_with("0.48538", "nan")}},
            "/m.toml: dead_zone.weights[0] = nan: must be a finite number"),
      ffctl("ConfigTrajectoryBadFrequency", config_with({{"frequency_hz = 8.0", "frequency_hz = -8.0"}}),
            "ffctl: c.toml:43: trajectory.frequency_hz = -8: must be a number in [1e-06, 50000] Hz"),
      ffctl("ConfigTrajectoryEmptyRange", config_with({{"z_max_um = 15.368", "z_max_um = 0.1"}}),
            "ffctl: c.toml:45: trajectory.z_max_um = 0.1: must be > z_min_um"),
      ffctl("ConfigTrajectoryBadKind", config_with({{"kind = \"triangle\"", "kind = \"zigzag\""}}),
            "ffctl: c.toml:42: trajectory.kind = \"zigzag\": must be \"triangle\", \"ramps\", \"sines\" or \"csv\""),
      ffctl("ConfigTrajectoryCsvNaN", csv_trajectory_config("t,z\n0,1\n0.001,nan\n"),
            "/t.csv line 3, column z: nan is not a finite number"),
      ffctl("ConfigTrajectoryCsvNonMonotonic", csv_trajectory_config("t,z\n0,1\n0,2\n"),
            "/t.csv line 3, column t: 0 is not after the previous t = 0 (time must increase)"),
      ffctl("ConfigSafetyBeyondDacRange", config_with({{"output_max_v = 10.0", "output_max_v = 12.0"}}),
            "ffctl: c.toml:72: safety.output_max_v = 12: must be finite, > safety.output_min_v and <= the driver's "
            "usable maximum 10 V"),
      ffctl("ConfigSafeOutputOutsideLimits", config_with({{"safe_output_v = 0.0", "safe_output_v = 11.0"}}),
            "ffctl: c.toml:70: safety.safe_output_v = 11: must lie in [safety.output_min_v, safety.output_max_v]"),
      ffctl("ConfigModelRangeBeyondSafetyLimits", config_with({{"output_max_v = 10.0", "output_max_v = 9.0"}}),
            "/configs/models/sim-identified-rate.toml: input range [0, 10] V exceeds the usable output range [0, 9] V"),
      ffctl("ConfigDacBitsOutOfRange", config_with({{"dac_bits = 16", "dac_bits = 40"}}),
            "ffctl: c.toml:22: backend.sim.dac_bits = 40: must be an integer in [2, 24]"),
      ffctl("ConfigBadFaultKind", config_with({{"kind = \"none\"", "kind = \"meteor\""}}),
            "ffctl: c.toml:39: backend.sim.fault.kind = \"meteor\": must be \"none\", \"sensor_dropout\", "
            "\"nan_reading\", \"stuck_dac\", \"late_samples\" or \"driver_error\""),
      ffctl("ConfigBadLcmUrl", config_with({{"url = \"\"", "url = \"http://x\""}}),
            "ffctl: c.toml:59: lcm.url = \"http://x\": must start with udpm://, memq://, tcpq:// or file://"),
      ffctl("ConfigTomlSyntax", config_with({{"[loop]", "[loop"}}),
            "ffctl: c.toml:47: TOML syntax: Error while parsing table header"),

      // ---- ffctl command line ----
      ffctl("FfctlNonNumericDuration", config_with({}), "--duration: 'abc' is not a number",
            "--config c.toml --duration abc --lcm-log run.lcmlog", 105),
      ffctl("FfctlNegativeDuration", config_with({}), "--duration: -1 s is outside [0, 10000000] s",
            "--config c.toml --duration -1 --lcm-log run.lcmlog", 105),
      ffctl("FfctlMissingArgument", config_with({}), "--duration: 1 required",
            "--config c.toml --lcm-log run.lcmlog --duration", 114),
      ffctl("FfctlUnknownOption", config_with({}), "The following argument was not expected: --turbo",
            kFfctlRun + " --turbo", 109),
      ffctl("FfctlBadSummaryFormat", config_with({}), "--summary: xml not in {json}",
            "--config c.toml --duration 0.2 --summary xml --lcm-log run.lcmlog", 105),
      ffctl("FfctlNonexistentConfig", {}, "ffctl: nothere.toml: cannot open configuration file (no such file)",
            "--config nothere.toml --duration 0.2 --summary json --lcm-log run.lcmlog"),
      ffctl("FfctlBadLcmUrlOption", config_with({}),
            "ffctl: lcm.url = \"bogus://x\": must start with udpm://, memq://, tcpq:// or file://",
            kFfctlRun + " --lcm-url bogus://x"),
      // Refused when the loop starts (SCHED_FIFO needs CAP_SYS_NICE, which a user
      // namespace does not have): the log opened for the run must not be left behind.
      {"FfctlRealtimeRefused", Program::ffctl, kFfctlRun, config_with({{"realtime = false", "realtime = true"}}),
       "ffctl: loop.realtime = true: SCHED_FIFO priority 50 refused: Operation not permitted", 2, {"run.lcmlog"},
       "unshare -r "},
  };
}

// ctest names the cases after these (gtest_discover_tests shows the parameter).
void PrintTo(const Row& r, std::ostream* os) { *os << r.name; }

const std::string kSentinel = "pre-existing output: must survive a refused run\n";

class BadInput : public pihyst::test::CliFixture, public ::testing::WithParamInterface<Row> {
 protected:
  pihyst::test::CliResult run_row(const Row& row) const {
    for (const auto& [name, text] : row.files) write(name, text);
    const std::string program = row.program == Program::pihyst ? PIHYST_CLI : PIHYST_FFCTL;
    pihyst::test::CliResult r;
    r.code = sh("cd " + q(dir_) + " && " + row.wrapper + q(program) + " " + row.args + " >stdout 2>stderr");
    r.out = slurp(path("stdout"));
    r.err = slurp(path("stderr"));
    return r;
  }
};

TEST_P(BadInput, RefusedWithTheErrorAndNothingWritten) {
  const Row& row = GetParam();
  if (!row.wrapper.empty() && sh(row.wrapper + "true 2>/dev/null") != 0)
    GTEST_SKIP() << "'" << row.wrapper << "' is not permitted here";
  for (bool preexisting : {false, true}) {
    SCOPED_TRACE(preexisting ? "with pre-existing output files" : "without output files");
    for (const auto& o : row.outputs) {
      std::remove(path(o).c_str());
      if (preexisting) write(o, kSentinel);
    }
    const pihyst::test::CliResult r = run_row(row);
    EXPECT_EQ(r.code, row.code) << r.err;
    EXPECT_NE(r.err.find(row.expect), std::string::npos) << "expected: " << row.expect << "\n     got: " << r.err;
    EXPECT_EQ(r.out, "") << "a refused run printed a result / summary";
    for (const auto& o : row.outputs) {
      if (preexisting) {
        EXPECT_EQ(slurp(path(o)), kSentinel) << o << " was changed by a refused run";
      } else {
        EXPECT_FALSE(exists(path(o))) << o << " was written by a refused run";
      }
      EXPECT_FALSE(exists(path(o + ".tmp"))) << o << ".tmp was left behind";
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Table, BadInput, ::testing::ValuesIn(rows()),
                         [](const ::testing::TestParamInfo<Row>& p) { return p.param.name; });

TEST(BadInputTable, HasAtLeastThirtyRowsOverAllLoaders) {
  const auto r = rows();
  EXPECT_GE(r.size(), 30u);
  int model = 0, csv = 0, config = 0, cli = 0;
  for (const Row& row : r) {
    model += row.name.rfind("Model", 0) == 0;
    csv += row.name.rfind("Csv", 0) == 0 || row.name.rfind("ConfigTrajectoryCsv", 0) == 0;
    config += row.name.rfind("Config", 0) == 0;
    cli += row.name.rfind("Cli", 0) == 0 || row.name.rfind("Ffctl", 0) == 0;
  }
  EXPECT_GE(model, 8);
  EXPECT_GE(csv, 8);
  EXPECT_GE(config, 8);
  EXPECT_GE(cli, 8);
}

// ---- bad input that arrives while ffctl runs: faults injected into the simulated plant ----

struct FaultRow {
  std::string name, kind;  // backend.sim.fault.kind
  std::string code;        // the loop's fault code
  long long sample;        // the first faulted loop sample, -1: not exact (wall-clock time-out)
};

void PrintTo(const FaultRow& r, std::ostream* os) { *os << r.name; }

class RuntimeFault : public pihyst::test::CliFixture, public ::testing::WithParamInterface<FaultRow> {};

constexpr double kSafe = 1.5;  // safety.safe_output_v: not 0, so "held at the safe output" is visible

TEST_P(RuntimeFault, DrivesTheActuatorToTheSafeOutput) {
  const FaultRow& row = GetParam();
  write("c.toml", pihyst::test::sim_config_text(
                      {{"kind = \"none\"", "kind = \"" + row.kind + "\"\nstart_s = 0.05\nduration_s = 0.01"},
                       {"safe_output_v = 0.0", "safe_output_v = 1.5"}}));
  const pihyst::test::CliResult r =
      run_program(PIHYST_FFCTL, "--config " + q(path("c.toml")) + " --duration 0.2 --summary json --lcm-log " +
                                    q(path("run.lcmlog")));
  EXPECT_EQ(r.code, 3) << r.err;
  const std::string expect =
      "ffctl: fault " + row.code + " at sample " +
      (row.sample >= 0 ? std::to_string(row.sample) + " (t = " + [&] {
        char b[32];
        std::snprintf(b, sizeof b, "%g", static_cast<double>(row.sample) * 1e-4);
        return std::string(b);
      }() + " s); output held at the safe 1.5 V from that sample on"
                       : std::string());
  EXPECT_NE(r.err.find(expect), std::string::npos) << "expected: " << expect << "\n     got: " << r.err;

  const nlohmann::json s = nlohmann::json::parse(r.out, nullptr, false);
  ASSERT_FALSE(s.is_discarded()) << r.out;
  EXPECT_EQ(s["faults"].get<int>(), 1);
  ASSERT_EQ(s["fault_events"].size(), 1u);
  EXPECT_EQ(s["fault_events"][0]["code"], row.code);
  const long long fault_sample = s["fault_events"][0]["sample"].get<long long>();
  if (row.sample >= 0) {
    EXPECT_EQ(fault_sample, row.sample);
  }
  EXPECT_EQ(s["final_state"], "stopped");

  // The log, decoded: tracking moved the D/A command away from the safe output before
  // the fault; from the fault sample to the end it is the safe output, every sample.
  const pihyst::test::TraceLog log = pihyst::test::read_trace_log(path("run.lcmlog"));
  ASSERT_TRUE(log.opened) << "no LCM log";
  EXPECT_FALSE(exists(path("run.lcmlog.tmp")));
  ASSERT_EQ(log.command_v.size(), s["samples"].get<std::size_t>());
  bool moved_before = false;
  std::size_t held = 0, not_held = 0;
  for (std::size_t i = 0; i < log.command_v.size(); ++i) {
    if (log.sample[i] < fault_sample) {
      moved_before = moved_before || log.command_v[i] != kSafe;
    } else {
      ++(log.command_v[i] == kSafe ? held : not_held);
    }
  }
  EXPECT_TRUE(moved_before) << "the loop never drove the actuator before the fault";
  EXPECT_GT(held, 0u);
  EXPECT_EQ(not_held, 0u) << "samples after the fault not at the safe output";
  ASSERT_FALSE(log.command_v.empty());
  EXPECT_EQ(log.command_v.back(), kSafe);
  ASSERT_FALSE(log.status.empty());
  EXPECT_EQ(log.status.back().final, 1);
  EXPECT_EQ(log.status.back().faults, 1);
}

INSTANTIATE_TEST_SUITE_P(Table, RuntimeFault,
                         ::testing::Values(FaultRow{"NanReading", "nan_reading", "reading_not_finite", 499},
                                           FaultRow{"DriverError", "driver_error", "read_error", 499},
                                           FaultRow{"StuckDac", "stuck_dac", "dac_readback_mismatch", 499},
                                           FaultRow{"SensorDropout", "sensor_dropout", "sensor_timeout", -1}),
                         [](const ::testing::TestParamInfo<FaultRow>& p) { return p.param.name; });

// The control: the same commands on valid input do write, so the checks above can fail.
class ValidInput : public pihyst::test::CliFixture {};

TEST_F(ValidInput, DoWriteTheOutput) {
  write("m.toml", kModel);
  write("t.csv", kTrajectory);
  write("x.csv", kInput);
  const auto p = run("plan --model " + q(path("m.toml")) + " --trajectory " + q(path("t.csv")) + " --out " +
                     q(path("out.csv")));
  EXPECT_EQ(p.code, 0) << p.err;
  EXPECT_EQ(slurp(path("out.csv")).rfind("t,z_desired,x,z_model,error\n", 0), 0u);
  write("sim.csv", kSentinel);
  const auto s = run("simulate --model " + q(path("m.toml")) + " --input " + q(path("x.csv")) + " --out " +
                     q(path("sim.csv")));
  EXPECT_EQ(s.code, 0) << s.err;
  EXPECT_EQ(slurp(path("sim.csv")).rfind("t,x,z\n", 0), 0u);  // replaced the pre-existing file
  write("c.toml", pihyst::test::sim_config_text());
  write("run.lcmlog", kSentinel);
  const auto f = run_program(PIHYST_FFCTL, "--config " + q(path("c.toml")) + " --duration 0.05 --summary json --lcm-log " +
                                               q(path("run.lcmlog")));
  EXPECT_EQ(f.code, 0) << f.err;
  EXPECT_GT(nlohmann::json::parse(f.out, nullptr, false).value("samples", 0), 0);
  EXPECT_GT(pihyst::test::read_trace_log(path("run.lcmlog")).command_v.size(), 0u);
  EXPECT_FALSE(exists(path("run.lcmlog.tmp")));
}

}  // namespace
