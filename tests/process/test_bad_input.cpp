// The bad-input table (docs/cli.md "Bad input"). Every row runs a real program (`pihyst` or `ffctl`) as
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
  std::string setup = "";        // shell command run in the scratch directory first (mkdir, truncate)
  bool needs_mknod = false;      // the setup makes device nodes (root): skipped where mknod is refused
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

// A [creep] section (two thresholds) with the time constants and weights given.
std::string creep_section(const std::string& taus, const std::string& weights) {
  return "[creep]\nthresholds = [0.0, 1.0]\ntime_constants = " + taus + "\nweights = " + weights + "\n";
}

const std::string kTrajectory = "t,z\n0,1\n0.001,2\n0.002,3\n";  // reachable: plan succeeds
const std::string kInput = "t,x\n0,0\n0.001,5\n0.002,2\n";        // inside [0, 10] V: simulate succeeds
// identification data with a uniform 1 ms time column: up and down ramps, no hold
const std::string kRampRecord = "t,x,z\n0,0,0\n0.001,1,1\n0.002,2,2\n0.003,3,3\n0.004,2,2\n0.005,1,1\n0.006,0,0\n0.007,2,2\n";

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
// configs/feedback.toml (feed-forward + PID) or scan-ilc.toml (+ ILC) with replacements, as c.toml.
Files feedback_with(std::vector<std::pair<std::string, std::string>> repl, const std::string& name = "feedback.toml") {
  return {{"c.toml", pihyst::test::config_text(name, repl)}};
}
// configs/xy-raster.toml (two coupled axes, a raster) with every model path made absolute,
// then the replacements, as c.toml.
Files xy_with(const std::vector<std::pair<std::string, std::string>>& repl, const std::string& append = "") {
  std::string text = pihyst::test::config_text("xy-raster.toml");
  for (const auto& [from, to] : repl) text = replaced(text, from, to);
  return {{"c.toml", text + append}};
}
// configs/xy-can.toml (two CAN nodes, one per axis) with every model path made absolute,
// then the replacements, as c.toml.
Files xy_can_with(const std::vector<std::pair<std::string, std::string>>& repl) {
  std::string text = pihyst::test::config_text("xy-can.toml");
  for (const auto& [from, to] : repl) text = replaced(text, from, to);
  return {{"c.toml", text}};
}
// The compensator's [coupling] matrix of xy-raster.toml replaced by `matrix`.
Files xy_coupling(const std::string& matrix) {
  return xy_with({{"[coupling]\nmatrix = [[1.0, 0.03],\n          [0.03, 1.0]]", "[coupling]\nmatrix = " + matrix}});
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
Row with_setup(Row r, std::string setup) {
  r.setup = std::move(setup);
  return r;
}
// Outputs that are not plain files (the output rule, docs/cli.md "Outputs"). Device nodes are copies of /dev/full's
// (its major and minor) made in the row's scratch directory; /dev itself is never written.
const std::string kMknodFull = "mknod full c $((0x$(stat -c %t /dev/full))) $((0x$(stat -c %T /dev/full)))";
const std::string kMakeSocket = "python3 -c \"import socket; socket.socket(socket.AF_UNIX).bind('sock')\"";
Row on_device(Row r, std::string setup) {
  r.setup = std::move(setup);
  r.needs_mknod = true;
  r.outputs.clear();  // the device is the output: it must stay what it is (checked by the setup's node)
  return r;
}
Row on_special(Row r, std::string setup) {
  r.setup = std::move(setup);
  r.outputs.clear();
  return r;
}
Files ramps_config(const std::string& body) {
  return {{"c.toml", pihyst::test::sim_config_with_trajectory("[trajectory]\nkind = \"ramps\"\n" + body + "\n")}};
}
Files sim_steps_config(const std::string& body) {
  return {{"c.toml", pihyst::test::sim_config_with_trajectory("[trajectory]\nkind = \"steps\"\n" + body + "\n")}};
}
Files sines_config(const std::string& body) {
  return {{"c.toml", pihyst::test::sim_config_with_trajectory("[trajectory]\nkind = \"sines\"\n" + body + "\n")}};
}
// A field longer than any message may echo, with a control byte (ESC) at its start.
const std::string kLongField = "\x1b" + std::string(100000, 'a');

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
       "pihyst: m.toml:13: unknown key 'plant' (allowed: name, description, play, dead_zone, input, output, "
       "singularity_free, rate, creep)",
       2, {}},

      // a major loop the file does not give: the default is named as one, not as the file's value
      plan("ModelDefaultLoopTopNamedAsTheDefault",
           "[play]\nthresholds = [0.0]\nweights = [1.0]\n[dead_zone]\nthresholds = [0.0]\nweights = [1.0]\n"
           "[input]\nmin = 0.0\nmax = 10.0\n",
           kTrajectory,
           "pihyst: m.toml: singularity_free.loop_top (not given: its default min(2 x the last play threshold, "
           "input.max); give it) = 0: major loop [bottom, top] must lie in the input range with top - bottom >= 2 x2 "
           "(the loop must contain the overshoot regions) (method singularity-free)"),
      plan("ModelLoopTopNaN", model_with("c = 1.0\n", "c = 1.0\nloop_top = nan\n"), kTrajectory,
           "pihyst: m.toml:13: singularity_free.loop_top = nan: must be a finite number (V; leave the key out for the default)"),
      plan("ModelRateSamplePeriodZero",
           model_with("[dead_zone]", "rate_slopes = [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]\n[dead_zone]") +
               "[rate]\nsample_period = 0\n",
           kTrajectory,
           "pihyst: m.toml: rate.sample_period = 0: must be a finite number > 0 (s, the finite-difference step of the rate "
           "estimate)"),

      // ---- every number that enters a sum is bounded at load, as the play weights are ----
      simulate("ModelCreepWeightOverflows", kModel + creep_section("[0.01, 1.0]", "[0.1, 1e308]"), kInput,
               "pihyst: m.toml: creep.weights[1] = 1e+308: too large: the model's sums, eq (9) or its outputs (and their "
               "squares) would overflow the number type"),
      // finite itself, but its creep output (|K| <= sum|u| max|x| = 1e161) squared is not
      simulate("ModelCreepWeightSquareOverflows", kModel + creep_section("[0.01, 1.0]", "[0.1, 1e160]"), kInput,
               "pihyst: m.toml: creep.weights[1] = 1e+160: too large"),
      plan("ModelCreepThresholdOverflows",
           kModel + replaced(creep_section("[0.01, 1.0]", "[0.1, 0.05]"), "[0.0, 1.0]", "[0.0, 1e308]"), kTrajectory,
           "pihyst: m.toml: creep.thresholds[1] = 1e+308: too large"),
      simulate("ModelRateSlopeOverflows",
               model_with("[dead_zone]", "rate_slopes = [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1e300]\n[dead_zone]") +
                   "[rate]\nsample_period = 0.001\nsource = \"input\"\n",
               kInput, "pihyst: m.toml: play.rate_slopes[11] = 1e+300: too large"),
      // methods appear by name, never as an enum number (compensator.method = 2)
      plan("PlanPreviewOnRateModelNamesTheMethod",
           model_with("[dead_zone]", "rate_slopes = [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0.01]\n[dead_zone]") +
               "[rate]\nsample_period = 0.001\nsource = \"input\"\n",
           kTrajectory,
           "pihyst: m.toml: compensator.method = \"preview\": method not available here: the rate-dependent compensator "
           "supports classical and singularity-free",
           "preview"),
      // ffctl loads the same model file through the same checks: it never runs it
      ffctl("FfctlCreepWeightOverflows",
            config_with({{"file = \"" PIHYST_SOURCE_DIR "/configs/models/sim-identified-rate.toml\"", "file = \"m.toml\""},
                         {"method = \"singularity-free\"", "method = \"preview\""}},
                        {{"m.toml", kModel + creep_section("[0.01, 1.0]", "[0.1, 1e308]")}}),
            "m.toml: creep.weights[1] = 1e+308: too large: the model's sums, eq (9) or its outputs (and their squares) "
            "would overflow the number type"),
      ffctl("FfctlCreepThresholdOverflows",
            config_with({{"file = \"" PIHYST_SOURCE_DIR "/configs/models/sim-identified-rate.toml\"", "file = \"m.toml\""},
                         {"method = \"singularity-free\"", "method = \"preview\""}},
                        {{"m.toml", kModel + replaced(creep_section("[0.01, 1.0]", "[0.1, 0.05]"), "[0.0, 1.0]", "[0.0, 1e300]")}}),
            "m.toml: creep.thresholds[1] = 1e+300: too large"),
      // ---- a rate fed back through the model's own output must be stable (math.md §5.5) ----
      // G = L B / T = 0.48538 x (0.01 x 10 + 0.01 x 5) / 0.001 = 72.807; tau_min = T / ln(1 + 1/G)
      simulate("SimulateUnstableRateFeedbackUnfiltered",
               model_with("[dead_zone]", "rate_slopes = [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0.01]\n[dead_zone]") +
                   "[rate]\nsample_period = 0.001\nsource = \"desired_output\"\ntime_constant = 0.0\n",
               kInput,
               "pihyst: m.toml: rate.time_constant = 0 s: with rate.source = \"desired_output\" a forward run takes the "
               "rate from the model's own output, a loop of gain up to G = 72.807"),
      simulate("SimulateUnstableRateFeedbackFilterTooShort",
               model_with("[dead_zone]", "rate_slopes = [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0.01]\n[dead_zone]") +
                   "[rate]\nsample_period = 0.001\nsource = \"desired_output\"\ntime_constant = 0.01\n",
               kInput, "G = 72.807 (largest dead-zone slope x largest |sum rate_slopes_k p_k| / rate.sample_period), so it "
               "can diverge; it needs G < 1, or rate.time_constant >= 0.07330586321 s (math.md §5.5); nothing was written"),
      // ---- the run's sample period agrees with the rate law's, both named ----
      simulate("SimulateTimeColumnContradictsRatePeriod",
               model_with("[dead_zone]", "rate_slopes = [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0.01]\n[dead_zone]") +
                   "[rate]\nsample_period = 0.0001\nsource = \"input\"\n",
               kInput,
               "pihyst: m.toml: rate.sample_period = 0.0001 s contradicts the sample period of x.csv's time column, "
               "0.001 s: the rate law's rates (math.md §5.2) would be off by their ratio 0.1"),
      plan("PlanTimeColumnContradictsRatePeriod",
           model_with("[dead_zone]", "rate_slopes = [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0.01]\n[dead_zone]") +
               "[rate]\nsample_period = 0.0001\nsource = \"input\"\n",
           "t,z\n0,1\n0.0005,2\n0.001,3\n",
           "pihyst: m.toml: rate.sample_period = 0.0001 s contradicts the sample period of t.csv's time column, "
           "0.0005 s: the rate law's rates (math.md §5.2) would be off by their ratio 0.2"),

      // ---- creep (math.md §8): the [creep] section, the time column, the records' length ----
      simulate("ModelCreepTimeConstantZero", kModel + creep_section("[0.01, 0]", "[0.1, 0.05]"), kInput,
               "pihyst: m.toml: creep.time_constants[1] = 0: time constants must be finite and > 0 (s)"),
      simulate("ModelCreepTimeConstantInfinite", kModel + creep_section("[inf, 1.0]", "[0.1, 0.05]"), kInput,
               "pihyst: m.toml: creep.time_constants[0] = inf: time constants must be finite and > 0 (s)"),
      simulate("ModelCreepTimeConstantNegative", kModel + creep_section("[0.01, -2]", "[0.1, 0.05]"), kInput,
               "pihyst: m.toml: creep.time_constants[1] = -2: time constants must be finite and > 0 (s)"),
      simulate("ModelCreepWeightNaN", kModel + creep_section("[0.01, 1.0]", "[0.1, nan]"), kInput,
               "pihyst: m.toml: creep.weights[1] = nan: must be a finite number"),
      simulate("ModelCreepWeightsWrongSize", kModel + creep_section("[0.01, 1.0]", "[0.1, 0.05, 1]"), kInput,
               "pihyst: m.toml: creep.weights has 3 elements, expected 2 (one per threshold, tau averaged) or 4 (per "
               "threshold and time constant, thresholds-major)"),
      simulate("ModelCreepUnknownKey", kModel + "[creep]\nthresholds = [0.0]\ntau = [1.0]\n", kInput,
               "pihyst: m.toml:15: unknown key 'creep.tau' (allowed: thresholds, time_constants, weights)"),
      simulate("SimulateCreepTimeNotUniform", kModel + creep_section("[0.01, 1.0]", "[0.1, 0.05]"),
               "t,x\n0,0\n0.001,5\n0.0025,2\n",
               "pihyst: x.csv line 3, column t: the step 0.001 s differs from the mean sample period 0.00125 s by more "
               "than 1 % (the model's creep ([creep] in m.toml) needs a uniform time column)"),
      plan("PlanCreepTimeNotUniform", kModel + creep_section("[0.01, 1.0]", "[0.1, 0.05]"), "t,z\n0,1\n0.001,2\n0.0025,3\n",
           "pihyst: t.csv line 3, column t: the step 0.001 s differs from the mean sample period 0.00125 s by more "
           "than 1 % (the model's creep ([creep] in m.toml) needs a uniform time column)"),
      {"IdentifyCreepTimeNotUniform", Program::pihyst,
       "identify --data d.csv --plays 2 --dead-zones 1 --creep 1 --out fitted.toml",
       {{"d.csv", "t,x,z\n0,0,0\n0.001,1,1\n0.002,2,2\n0.003,3,3\n0.0045,2,2\n0.005,1,1\n0.006,0,0\n0.007,2,2\n"}},
       "pihyst: d.csv line 6, column t: the step 0.0015 s differs from the mean sample period 0.001 s by more than 1 % "
       "(--creep needs a uniform time column)",
       2, {"fitted.toml"}},
      {"IdentifyCreepRecordTooShort", Program::pihyst,
       "identify --data d.csv --plays 2 --dead-zones 1 --creep 1 --creep-time-constants 0.01,1000 --out fitted.toml",
       {{"d.csv", kRampRecord}},
       "creep time constant 1000 s (creep.time_constants[1]) and the longest record, d.csv, 0.007 s long: the records "
       "are too short to see the creep (need at least tau / 100)",
       2, {"fitted.toml"}},
      {"IdentifyCreepTimeConstantNotPositive", Program::pihyst,
       "identify --data d.csv --plays 2 --dead-zones 1 --creep 1 --creep-time-constants 0.01,0 --out fitted.toml",
       {{"d.csv", kRampRecord}},
       "pihyst: --creep-time-constants: tau[1] = 0 must be finite and > 0 (s)", 2, {"fitted.toml"}},
      {"IdentifyCreepSourceMisspelled", Program::pihyst,
       "identify --data d.csv --plays 2 --dead-zones 1 --creep 2 --creep-source hold --out fitted.toml",
       {{"d.csv", kRampRecord}},
       "--creep-source: hold not in {joint,holds}", 105, {"fitted.toml"}},
      {"IdentifyCreepSourceWithoutCreep", Program::pihyst,
       "identify --data d.csv --plays 2 --dead-zones 1 --creep-source holds --out fitted.toml",
       {{"d.csv", kRampRecord}},
       "pihyst: --creep-source holds needs --creep N (the number of creep thresholds)", 2, {"fitted.toml"}},
      {"IdentifyCreepHoldSettleNegative", Program::pihyst,
       "identify --data d.csv --plays 2 --dead-zones 1 --creep 2 --creep-hold-settle -1 --out fitted.toml",
       {{"d.csv", kRampRecord}},
       "pihyst: --creep-hold-settle -1 must be finite and >= 0 (s)", 2, {"fitted.toml"}},
      {"IdentifyCreepFromHoldsWithoutAHold", Program::pihyst,
       "identify --data d.csv --plays 2 --dead-zones 1 --creep 2 --creep-source holds --creep-time-constants 0.01 "
       "--out fitted.toml",
       {{"d.csv", kRampRecord}},
       "pihyst: identify (d.csv): creep source 'holds': the records hold their input nowhere for 0.01 + 0.1 s after a "
       "change (within 3e-06 V)",
       2, {"fitted.toml"}},

      // ---- CSV (trajectory t,z; input t,x; identification data t,x,z) ----
      plan("CsvNonNumeric", kModel, "t,z\n0,1\n0.001,abc\n", "pihyst: t.csv line 3, column z: 'abc' is not a number"),
      plan("CsvMissingColumn", kModel, "t,y\n0,1\n", "pihyst: t.csv line 1: header must have the columns t,z (found: t,y)"),
      plan("CsvNaN", kModel, "t,z\n0,1\n0.001,nan\n", "pihyst: t.csv line 3, column z: nan is not a finite number"),
      plan("CsvNonMonotonicTime", kModel, "t,z\n0,1\n0.002,2\n0.001,3\n",
           "pihyst: t.csv line 4, column t: 0.001 is not after the previous t = 0.002 (time must increase)"),
      plan("CsvEmpty", kModel, "", "pihyst: t.csv: empty file (expected a header line and data rows)"),
      plan("CsvHeaderOnly", kModel, "t,z\n", "pihyst: t.csv: empty: no data rows after the header"),
      plan("CsvRaggedRow", kModel, "t,z\n0,1\n0.001\n", "pihyst: t.csv line 3: 1 fields, expected 2 (as in the header)"),
      plan("CsvSetPointBeyondModelRange", kModel, "t,z\n0,1\n0.001,40\n",
           "pihyst: t.csv line 3: z = 40 is outside the model's reachable range [-0.038903207, 15.36543126] (its "
           "major loop over input [0, 10])"),
      simulate("CsvInfInput", kModel, "t,x\n0,0\n0.001,inf\n", "pihyst: x.csv line 3, column x: inf is not a finite number"),
      simulate("CsvInputBeyondModelRange", kModel, "t,x\n0,0\n0.001,11\n",
               "pihyst: x.csv line 3, column x: 11 V is outside the model's input range [0, 10] (m.toml)"),
      {"CsvIdentifyInputBeyondRange", Program::pihyst, "identify --data d.csv --input-max 10 --out fitted.toml",
       {{"d.csv", "t,x,z\n0,0,0\n0.001,12,1\n"}},
       "pihyst: d.csv line 3, column x: 12 V is above --input-max 10 V", 2, {"fitted.toml"}},
      {"CsvIdentifyInputBeyondGivenRange", Program::pihyst, "identify --data d.csv --input-min 0 --input-max 10 --out fitted.toml",
       {{"d.csv", "t,x,z\n0,0,0\n0.001,-1,1\n"}},
       "pihyst: d.csv line 3, column x: -1 V is outside the input range [0, 10] (--input-min/--input-max)", 2,
       {"fitted.toml"}},
      {"IdentifyInputNeverMoves", Program::pihyst, "identify --data d.csv --out fitted.toml",
       {{"d.csv", "t,x,z\n0,2,0\n0.001,2,1\n0.002,2,2\n"}},
       "pihyst: identify: the input range [2, 2] V is empty (the records' x never moves; give --input-min and --input-max)", 2,
       {"fitted.toml"}},
      {"IdentifySkipStartLeavesNothing", Program::pihyst, "identify --data d.csv --skip-start 1 --out fitted.toml",
       {{"d.csv", kRampRecord}}, "pihyst: d.csv: --skip-start 1 s leaves none of its 8 samples to fit", 2, {"fitted.toml"}},
      {"IdentifySkipStartNegative", Program::pihyst, "identify --data d.csv --skip-start -0.5 --out fitted.toml",
       {{"d.csv", kRampRecord}}, "pihyst: --skip-start -0.5 must be finite and >= 0 (s)", 2, {"fitted.toml"}},
      {"ValidateEmptyRecord", Program::pihyst, "validate --model m.toml --data d.csv",
       {{"m.toml", kModel}, {"d.csv", "t,x,z\n"}}, "pihyst: d.csv: empty: no data rows after the header", 2, {}},
      {"ValidateInputOutsideTheModel", Program::pihyst, "validate --model m.toml --data d.csv",
       {{"m.toml", kModel}, {"d.csv", "t,x,z\n0,0,0\n0.001,11,1\n"}},
       "pihyst: d.csv line 3, column x: 11 V is outside the model's input range [0, 10]", 2, {}},
      {"ValidateSkipStartLeavesNothing", Program::pihyst, "validate --model m.toml --data d.csv --skip-start 5",
       {{"m.toml", kModel}, {"d.csv", kRampRecord}}, "pihyst: d.csv: --skip-start 5 s leaves none of its 8 samples to validate",
       2, {}},
      {"ModelOutputOffsetNotFinite", Program::pihyst, "info --model m.toml", {{"m.toml", kModel + "[output]\noffset = nan\n"}},
       "pihyst: m.toml:14: output.offset = nan: must be a finite number within +-1e+12", 2, {}},
      {"ModelOutputOffsetHuge", Program::pihyst, "info --model m.toml", {{"m.toml", kModel + "[output]\noffset = 1e300\n"}},
       "pihyst: m.toml:14: output.offset = 1e+300: must be a finite number within +-1e+12", 2, {}},
      {"ModelOutputUnknownKey", Program::pihyst, "info --model m.toml", {{"m.toml", kModel + "[output]\ngain = 2\n"}},
       "pihyst: m.toml:14: unknown key 'output.gain' (allowed: offset)", 2, {}},
      identify("CsvIdentifyRepeatedColumn", "t,x,x\n0,0,0\n", "pihyst: d.csv line 1: header repeats column 'x'"),
      // records of many axes (t, x0..x{A-1}, z0..z{A-1}): a column missing for an axis, an axis that never moves
      identify("IdentifyAxesColumnMissing", "t,x0,x1,z0\n0,0,0,0\n1,1,1,1\n",
               "pihyst: d.csv: missing column z1 (axis 1's reading, um): a record of 2 axes has the columns t, x0..x1, "
               "z0..z1"),
      identify("IdentifyAxisNeverMoves", "t,x0,x1,z0,z1\n0,0,2,0,0\n1,1,2,1,0.03\n2,2,2,2,0.06\n",
               "pihyst: d.csv: axis 1 (column x1) never moves (every x1 = 2 V): its hysteresis and the coupling K "
               "(column 1) are not identifiable; record it moving"),

      // ---- input files: the bounded reader (size limit, regular file, directory) ----
      with_setup({"ModelIsADirectory", Program::pihyst, "plan --model mdir --trajectory t.csv --out out.csv",
                  {{"t.csv", kTrajectory}}, "pihyst: mdir: is a directory, not a model file", 2, {"out.csv"}},
                 "mkdir -p mdir"),
      {"ModelIsNotARegularFile", Program::pihyst, "plan --model /dev/zero --trajectory t.csv --out out.csv",
       {{"t.csv", kTrajectory}}, "pihyst: /dev/zero: not a regular file (a model file must be a regular file)", 2,
       {"out.csv"}},
      with_setup({"ModelTooLarge", Program::pihyst, "plan --model big.toml --trajectory t.csv --out out.csv",
                  {{"t.csv", kTrajectory}},
                  "pihyst: big.toml: 17825792 bytes, more than the 16777216 bytes a model file may have", 2, {"out.csv"}},
                 "truncate -s 17M big.toml"),
      {"ModelEmptyPath", Program::pihyst, "plan --model '' --trajectory t.csv --out out.csv", {{"t.csv", kTrajectory}},
       "pihyst: '': no model file given (the path is empty)", 2, {"out.csv"}},
      with_setup({"CsvIsADirectory", Program::pihyst, "plan --model m.toml --trajectory tdir --out out.csv",
                  {{"m.toml", kModel}}, "pihyst: tdir: is a directory, not a CSV file", 2, {"out.csv"}},
                 "mkdir -p tdir"),
      {"CsvIsNotARegularFile", Program::pihyst, "plan --model m.toml --trajectory /dev/zero --out out.csv",
       {{"m.toml", kModel}}, "pihyst: /dev/zero: not a regular file (a CSV file must be a regular file)", 2, {"out.csv"}},
      with_setup({"CsvTooLarge", Program::pihyst, "simulate --model m.toml --input big.csv --out out.csv",
                  {{"m.toml", kModel}},
                  "pihyst: big.csv: 537919488 bytes, more than the 536870912 bytes a CSV file may have", 2, {"out.csv"}},
                 "truncate -s 513M big.csv"),
      with_setup({"CsvIdentifyDataIsAFifo", Program::pihyst, "identify --data fifo.csv --out fitted.toml", {},
                  "pihyst: fifo.csv: not a regular file (a CSV file must be a regular file)", 2, {"fitted.toml"}},
                 "test -p fifo.csv || mkfifo fifo.csv"),
      // ---- CSV fields: echoed truncated and escaped; numbers out of a double's range ----
      plan("CsvHugeFieldIsTruncated", kModel, "t,z\n0,1\n0.001," + kLongField + "\n",
           "pihyst: t.csv line 3, column z: '\\x1b" + std::string(79, 'a') + "...[99921 more bytes]' is not a number"),
      {"CsvUtf16WithByteOrderMark", Program::pihyst, "plan --model m.toml --trajectory t.csv --out out.csv",
       {{"m.toml", kModel}, {"t.csv", std::string("\xFF\xFEt\0,\0z\0\n\0" "0\0,\0" "1\0\n\0", 18)}},
       "pihyst: t.csv: is UTF-16 (little-endian) text; pihyst reads UTF-8 (or ASCII): save the CSV file as UTF-8", 2,
       {"out.csv"}},
      {"ModelUtf16WithoutByteOrderMark", Program::pihyst, "info --model m.toml",
       {{"m.toml", std::string("n\0a\0m\0e\0 \0=\0 \0\"\0x\0\"\0\n\0", 22)}},
       "pihyst: m.toml: is UTF-16 (little-endian, no byte-order mark) text; pihyst reads UTF-8 (or ASCII): save the model "
       "file as UTF-8",
       2, {}},
      plan("CsvNulInFieldIsEscaped", kModel, std::string("t,z\n0,1\n0.001,2\0003\n", 18),
           "pihyst: t.csv line 3, column z: '2\\03' is not a number"),
      plan("CsvNumberBeyondDouble", kModel, "t,z\n0,1\n0.001,1e-400\n",
           "pihyst: t.csv line 3, column z: 1e-400 is not a finite number (beyond the range of a double)"),
      plan("CsvHugeHeaderIsTruncated", kModel, "t," + std::string(100000, 'y') + "\n0,1\n",
           "pihyst: t.csv line 1: header must have the columns t,z (found: t," + std::string(78, 'y') +
               "...[99922 more bytes], 2 columns)"),
      plan("CsvTimeNotAfterAtTenDigits", kModel, "t,z\n0,1\n0.0010000000001,2\n0.001,3\n",
           "pihyst: t.csv line 4, column t: 0.001 is not after the previous t = 0.0010000000001 (time must increase)"),
      simulate("CsvInputJustAboveRange", kModel, "t,x\n0,0\n0.001,10.0000000001\n",
               "pihyst: x.csv line 3, column x: 10.0000000001 V is outside the model's input range [0, 10]"),

      // ---- outputs: refused before any work, no temporary ----
      {"CliEmptyOut", Program::pihyst, "plan --model m.toml --trajectory t.csv --out ''", plan_files,
       "pihyst: --out '': the output path is empty (it must name a file)", 2, {".tmp"}},
      with_setup({"CliOutEndsInSlash", Program::pihyst, "plan --model m.toml --trajectory t.csv --out d/", plan_files,
                  "pihyst: --out d/: names a directory (ends in '/'); it must name a file", 2, {"d/.tmp"}},
                 "mkdir -p d"),
      with_setup({"CliOutIsADirectory", Program::pihyst, "plan --model m.toml --trajectory t.csv --out d", plan_files,
                  "pihyst: --out d: is a directory; it must name a file", 2, {"d/.tmp"}},
                 "mkdir -p d"),
      {"CliOutInMissingDirectory", Program::pihyst, "simulate --model m.toml --input x.csv --out nodir/out.csv",
       {{"m.toml", kModel}, {"x.csv", kInput}}, "pihyst: --out nodir/out.csv: the directory nodir does not exist", 2,
       {"out.csv.tmp"}},
      {"CliReproCsvIsADirectory", Program::pihyst, "repro eq9 --csv out.csv/", {},
       "pihyst: --csv out.csv/: names a directory (ends in '/'); it must name a file", 2, {"out.csv"}},
      // not plain files: a full device is an error naming the path, not a success;
      // what cannot be written to is refused before any work
      on_device({"CliOutIsAFullDevice", Program::pihyst, "simulate --model m.toml --input x.csv --out full",
                 {{"m.toml", kModel}, {"x.csv", kInput}}, "pihyst: --out full: write failed (No space left on device)", 2, {}},
                kMknodFull),
      on_device({"CliOutIsALinkToAFullDevice", Program::pihyst, "plan --model m.toml --trajectory t.csv --out out.csv",
                 plan_files, "pihyst: --out out.csv: write failed (No space left on device)", 2, {}},
                kMknodFull + " && ln -s full out.csv"),
      on_device({"CliReproCsvIsAFullDevice", Program::pihyst, "repro eq9 --csv full", {},
                 "pihyst: --csv full: write failed (No space left on device)", 2, {}},
                kMknodFull),
      on_special({"CliOutIsASocket", Program::pihyst, "plan --model m.toml --trajectory t.csv --out sock", plan_files,
                  "pihyst: --out sock: is a socket; an output must be a file, a FIFO or a character device", 2, {}},
                 kMakeSocket),
      on_special({"CliOutIsAFifoWithoutReader", Program::pihyst, "simulate --model m.toml --input x.csv --out p",
                  {{"m.toml", kModel}, {"x.csv", kInput}}, "pihyst: --out p: is a FIFO with no reader (start the reader first)", 2,
                  {}},
                 "mkfifo p"),
      on_special({"CliOutIsADanglingLinkIntoAMissingDirectory", Program::pihyst,
                  "simulate --model m.toml --input x.csv --out out.csv", {{"m.toml", kModel}, {"x.csv", kInput}},
                  "pihyst: --out out.csv: is a symbolic link to nodir/out.csv, whose directory nodir does not exist", 2, {}},
                 "ln -s nodir/out.csv out.csv"),
      on_special({"CliOutIsALinkToADirectory", Program::pihyst, "plan --model m.toml --trajectory t.csv --out out.csv",
                  plan_files, "pihyst: --out out.csv: is a directory; it must name a file", 2, {}},
                 "mkdir -p d && ln -s d out.csv"),

      // ---- pihyst command line ----
      {"CliMissingValueBeforeOption", Program::pihyst, "plan --model --trajectory t.csv --out out.csv", plan_files,
       "--model: missing its value (the next argument '--trajectory' is an option)", 105, {"out.csv"}},
      {"CliMissingValueBeforeOptionIdentify", Program::pihyst, "identify --data d.csv --plays --out fitted.toml",
       {{"d.csv", "t,x,z\n0,0,0\n0.001,1,1\n"}},
       "--plays: missing its value (the next argument '--out' is an option)", 105, {"fitted.toml"}},
      {"CliMissingValueBeforeOptionMethod", Program::pihyst, "plan --model m.toml --trajectory t.csv --method --out out.csv",
       plan_files, "--method: missing its value (the next argument '--out' is an option)", 105, {"out.csv"}},
      {"CliSeedNegative", Program::pihyst, "repro nonperiodic --seed -1 --csv out.csv", {},
       "--seed: -1 is outside [0, 18446744073709551615]", 105, {"out.csv"}},
      {"CliSeedOverflow", Program::pihyst, "repro nonperiodic --seed 99999999999999999999 --csv out.csv", {},
       "--seed: 99999999999999999999 is outside [0, 18446744073709551615]", 105, {"out.csv"}},
      {"CliSeedNotAnInteger", Program::pihyst, "repro nonperiodic --seed 1.5 --csv out.csv", {},
       "--seed: '1.5' is not an integer", 105, {"out.csv"}},
      {"CliIdentifyPlaysDisagreeWithThresholds", Program::pihyst,
       "identify --data d.csv --plays 3 --thresholds 0 1 2 3 --out fitted.toml", {{"d.csv", "t,x,z\n0,0,0\n0.001,1,1\n"}},
       "pihyst: --plays 3 disagrees with the 4 --thresholds given (give one or the other)", 2, {"fitted.toml"}},
      {"CliIdentifyInputRangeReversed", Program::pihyst, "identify --data d.csv --input-min 10 --input-max 0 --out fitted.toml",
       {{"d.csv", "t,x,z\n0,0,0\n0.001,1,1\n"}}, "pihyst: --input-min 10 must be below --input-max 0", 2,
       {"fitted.toml"}},
      {"CliIdentifyNonFiniteThreshold", Program::pihyst, "identify --data d.csv --thresholds 0 nan --out fitted.toml",
       {{"d.csv", "t,x,z\n0,0,0\n0.001,1,1\n"}}, "--thresholds: nan is not a finite number", 105, {"fitted.toml"}},
      {"CliTable2BadThresholdsExitTwo", Program::pihyst, "repro table2 --thresholds 0,1,1,3 --write-model out.toml", {},
       "pihyst: table2.play_thresholds[2] = 1: must start at 0 and increase", 2, {"out.toml"}},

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
      {"CliListWithAnEmptyItem", Program::pihyst, "repro table2 --thresholds 0,,1", {},
       "pihyst: --thresholds 0,,1: an empty item in the comma-separated list", 2, {}},
      {"CliListWithATrailingComma", Program::pihyst, "identify --data d.csv --out fitted.toml --dz-thresholds 0,2,",
       {{"d.csv", kRampRecord}}, "pihyst: --dz-thresholds 0,2,: an empty item in the comma-separated list", 2, {"fitted.toml"}},
      {"CliUnknownCommand", Program::pihyst, "frobnicate --out out.csv", {},
       "pihyst: unknown command 'frobnicate' (expected one of: repro, plan, simulate, validate, info, identify)", 109, {"out.csv"}},
      {"CliNonexistentModelFile", Program::pihyst, "plan --model nothere.toml --trajectory t.csv --out out.csv",
       {{"t.csv", kTrajectory}}, "pihyst: nothere.toml: cannot open model file", 2, {"out.csv"}},
      {"CliNonexistentDataFile", Program::pihyst, "identify --data nothere.csv --out fitted.toml", {},
       "pihyst: nothere.csv: cannot open CSV file (no such file)", 2, {"fitted.toml"}},
      {"CliIdentifyPlaysOutOfRange", Program::pihyst, "identify --data d.csv --out fitted.toml --plays 0",
       {{"d.csv", "t,x,z\n0,0,0\n0.001,1,1\n"}}, "--plays: 0 is outside [1, 200]", 105, {"fitted.toml"}},

      // ---- ffctl configuration (refused before the loop starts) ----
      ffctl("ConfigUnknownKey", config_with({{"priority = 50", "priority = 50\nturbo = true"}}),
            "ffctl: c.toml:52: unknown key 'loop.turbo' (allowed: rate_hz, overrun_policy, realtime, priority, lock_memory, cpu, "
            "cpu_dma_latency_us, cpu_dma_latency_required, start_armed)"),
      ffctl("ConfigWrongType", config_with({{"rate_hz = 10000.0", "rate_hz = \"fast\""}}),
            "ffctl: c.toml:48: loop.rate_hz = \"fast\": expected a number, got a string"),
      ffctl("ConfigRateOutOfRange", config_with({{"rate_hz = 10000.0", "rate_hz = 1e6"}}),
            "ffctl: c.toml:48: loop.rate_hz = 1000000: must be a number in [1, 100000]"),
      ffctl("ConfigPriorityOutOfRange", config_with({{"priority = 50", "priority = 0"}}),
            "ffctl: c.toml:51: loop.priority = 0: must be an integer in [1, 99]"),
      ffctl("ConfigCpuDmaLatencyOutOfRange", config_with({{"priority = 50", "priority = 50\ncpu_dma_latency_us = -5"}}),
            "ffctl: c.toml:52: loop.cpu_dma_latency_us = -5: must be an integer in [-1, 1000000]"),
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
            "ffctl: c.toml:42: trajectory.kind = \"zigzag\": must be \"triangle\", \"ramps\", \"sines\", \"csv\", \"steps\" "
            "or, for a pair of axes, \"raster\""),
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

      // ---- ffctl: many axes (docs/ffctl.md "Many axes") ----
      ffctl("ConfigAxisNamesDuplicate", xy_with({{"name = \"y\"", "name = \"x\""}}),
            "ffctl: c.toml:51: axis[1].name = \"x\": duplicate: axis[0] has that name (each axis needs its own)"),
      ffctl("ConfigCouplingNotSquare", xy_coupling("[[1.0, 0.03, 0.0], [0.03, 1.0, 0.0]]"),
            "ffctl: c.toml:18: coupling.matrix[0] = an array: has 3 numbers, expected 2 (2 x 2)"),
      ffctl("ConfigCouplingTooFewRows", xy_coupling("[[1.0, 0.03]]"),
            "ffctl: c.toml:18: coupling.matrix = an array: has 1 rows, expected 2 (2 x 2, one row and column per [[axis]])"),
      ffctl("ConfigCouplingSingular", xy_coupling("[[1.0, 0.5], [2.0, 1.0]]"),
            "ffctl: c.toml:18: coupling.matrix = inf: the coupling matrix is singular"),
      ffctl("ConfigCouplingIllConditioned", xy_coupling("[[1.0, 1.0], [1.0, 1.000000001]]"),
            "ffctl: c.toml:18: coupling.matrix = 3999999791: the coupling matrix's condition number (2-norm, sigma_max/sigma_min) is above the "
            "bound 1e6"),
      ffctl("ConfigCouplingNaN", xy_coupling("[[1.0, nan], [0.03, 1.0]]"),
            "ffctl: c.toml:18: coupling.matrix[0][1] = nan: must be a finite number"),
      ffctl("ConfigPlantCouplingNaN",
            xy_with({{"[backend.sim.coupling]\nmatrix = [[1.0, 0.03],\n          [0.03, 1.0]]",
                      "[backend.sim.coupling]\nmatrix = [[1.0, 0.03], [nan, 1.0]]"}}),
            "ffctl: c.toml:13: backend.sim.coupling.matrix[1][0] = nan: must be a finite number"),
      ffctl("ConfigDecoupledSetpointsUnreachable", xy_coupling("[[1.0, 0.3], [0.3, 1.0]]"),
            "ffctl: axis[0].trajectory.z_min_um = 1.5: decoupled by [coupling], axis x's inverse aims at w = K⁻¹ z over "
            "-2.967032967..14.89010989 um, which leaves its model's reachable range [0, 15.34814986] um"),
      ffctl("ConfigMoreAxesThanTheCapacity",
            xy_with({}, "[[axis]]\nname = \"z\"\n[[axis]]\nname = \"u\"\n[[axis]]\nname = \"v\"\n"),
            "axis: 5 [[axis]] tables: the loop takes 1 to 4 axes (its capacity, ControlLoop::max_axes)"),
      ffctl("ConfigAxisIlcPeriodNotTheTrajectorys", xy_with({}, "[axis.ilc]\nenabled = true\nperiod_samples = 1000\n"),
            "axis[1].ilc.period_samples = 1000: must equal the trajectory's period: the trajectory's period is 2 s = "
            "20000 samples at loop.rate_hz = 10000"),
      ffctl("ConfigAxisIlcRasterPeriodNotWholeSamples",
            xy_with({{"line_rate_hz = 8.0\nlines = 8\nz_min_um = 1.5\nz_max_um = 14.0\n",
                      "line_rate_hz = 3.0\nlines = 8\nz_min_um = 1.5\nz_max_um = 14.0\n"},
                     {"line_rate_hz = 8.0               # lines per second", "line_rate_hz = 3.0 # lines per second"}},
                    "[axis.ilc]\nenabled = true\nperiod_samples = 53333\n"),
            "axis[1].ilc.period_samples = 53333: the trajectory's period is 5.333333333 s = 53333.33333 samples at loop.rate_hz = "
            "10000, not a whole number of samples"),
      ffctl("ConfigRasterLinesDiffer", xy_with({{"lines = 8\nz_min_um", "lines = 6\nz_min_um"}}),
            "ffctl: c.toml:68: axis[1].trajectory.lines = 6: must equal the fast axis's (axis[0].trajectory.lines = 8)"),
      ffctl("ConfigRasterWithoutItsPair", xy_with({{"axis = \"slow\"", "axis = \"fast\""}}),
            "ffctl: c.toml:65: trajectory.kind = \"raster\" is for a pair of axes: one with trajectory.axis = \"fast\" and one with \"slow\" "
            "(found 2 fast, 0 slow)"),

      // ---- ffctl: a CAN node per axis (configs/xy-can.toml) ----
      ffctl("ConfigCanNodesIdsOverlapOnOneBus",
            xy_can_with({{"unix:/tmp/pihyst-can-x.sock", "can:vcan9"}, {"unix:/tmp/pihyst-can-y.sock", "can:vcan9"},
                         {"id_base = 0x110", "id_base = 0x102"}}),
            "ffctl: c.toml:66: axis[1].backend.can.id_base = 0x102: its identifiers 0x102...0x105 overlap axis[0] (\"x\")'s "
            "0x100...0x103 on can:vcan9 (each node needs 4 identifiers of its own)"),
      ffctl("ConfigCanNodesShareAUnixPath", xy_can_with({{"unix:/tmp/pihyst-can-y.sock", "unix:/tmp/pihyst-can-x.sock"}}),
            "ffctl: c.toml:65: axis[1].backend.can.transport = \"unix:/tmp/pihyst-can-x.sock\": axis[0] (\"x\") uses it; a "
            "unix: stand-in carries one node, so each axis needs its own path (a can: bus carries every axis's node)"),
      ffctl("ConfigCanNodeIdBaseTooHigh", xy_can_with({{"id_base = 0x110", "id_base = 0x7FE"}}),
            "ffctl: c.toml:66: axis[1].backend.can.id_base = 0x7FE: must be at most 0x7FC"),
      ffctl("ConfigAxisCanNodeOnTheSimBackend", xy_with({}, "[axis.backend.can]\nid_base = 0x110\n"),
            "axis[1].backend.can: an [[axis]] table's [backend] holds only [backend.sim] (the axis's plant) and, with "
            "backend.kind = \"can\", [backend.can]"),

      // ---- ffctl: the stop is bounded, the work per sample too ----
      ffctl("ConfigRampTooSlowToStop", config_with({{"ramp_rate_v_per_s = 100.0", "ramp_rate_v_per_s = 1e-300"}}),
            "safety.ramp_rate_v_per_s = 1e-300: cannot ramp to safety.safe_output_v = 0 V from the far end of [0, 10] V "
            "within safety.max_stop_s = 1 s (needs >= 10 V/s)"),
      ffctl("ConfigRampSlowerThanMaxStop", config_with({{"ramp_rate_v_per_s = 100.0", "ramp_rate_v_per_s = 0.01"}}),
            "safety.ramp_rate_v_per_s = 0.01: cannot ramp"),
      ffctl("ConfigMaxStopZero", config_with({{"max_stop_s = 1.0", "max_stop_s = 0.0"}}),
            "safety.max_stop_s = 0: must be a number in (0, 60] s"),
      ffctl("ConfigMaxStopNaN", config_with({{"max_stop_s = 1.0", "max_stop_s = nan"}}),
            "safety.max_stop_s = nan: must be a finite number"),
      ffctl("ConfigMaxStopTooLong", config_with({{"max_stop_s = 1.0", "max_stop_s = 3600.0"}}),
            "safety.max_stop_s = 3600: must be a number in (0, 60] s"),
      ffctl("ConfigTrajectoryRampsTooFast", ramps_config("velocity_max_um_s = 1e300"),
            "trajectory.velocity_max_um_s = 1e+300: must be at most min_swing_um x loop.rate_hz = 10000 um/s"),
      ffctl("ConfigTrajectoryRampsTooSlow", ramps_config("velocity_min_um_s = 1e-300"),
            "trajectory.velocity_min_um_s = 1e-300: must be a finite number >= 1e-06 um/s"),
      ffctl("ConfigTrajectoryTriangleHugeFrequency", config_with({{"frequency_hz = 8.0", "frequency_hz = 1e300"}}),
            "trajectory.frequency_hz = 1e+300: must be a number in [1e-06, 50000] Hz"),
      ffctl("ConfigTrajectoryTriangleTurnaroundAboveOne",
            config_with({{"z_max_um = 15.368", "z_max_um = 15.368\nturnaround = 1.5"}}),
            "ffctl: c.toml:46: trajectory.turnaround = 1.5: must be a finite number in [0, 1] (the fraction of each "
            "half-period spent turning around)"),
      ffctl("ConfigTrajectoryTriangleTurnaroundNegative",
            config_with({{"z_max_um = 15.368", "z_max_um = 15.368\nturnaround = -0.2"}}),
            "trajectory.turnaround = -0.2: must be a finite number in [0, 1]"),
      ffctl("ConfigTrajectoryTriangleTurnaroundNaN", config_with({{"z_max_um = 15.368", "z_max_um = 15.368\nturnaround = nan"}}),
            "ffctl: c.toml:46: trajectory.turnaround = nan: must be a finite number"),
      ffctl("ConfigTrajectoryTriangleAboveNyquist", config_with({{"frequency_hz = 8.0", "frequency_hz = 6000.0"}}),
            "trajectory.frequency_hz = 6000: must be at most half the loop rate (5000 Hz at loop.rate_hz = 10000)"),
      ffctl("ConfigTrajectoryTriangleUnreachable", config_with({{"z_max_um = 15.368", "z_max_um = 1e6"}}),
            "trajectory.z_max_um = 1000000: set-points 0.525..1000000 um leave the model's reachable range"),
      ffctl("ConfigTrajectoryTriangleBeyondLimit", config_with({{"z_max_um = 15.368", "z_max_um = 1e7"}}),
            "trajectory.z_max_um = 10000000: must be a finite number in [-1000000, 1000000] um"),
      ffctl("ConfigTrajectorySinesHugeAmplitude", sines_config("amplitudes_um = [1e300]\nfrequencies_hz = [5.0]"),
            "trajectory.amplitudes_um[0] = 1e+300: must be a finite number in [-1000000, 1000000] um"),
      ffctl("ConfigTrajectorySinesFrequencyRatio", sines_config("amplitudes_um = [1.0, 1.0]\nfrequencies_hz = [0.01, 100.0]"),
            "trajectory.frequencies_hz = 100: the fastest component may be at most 100 times the slowest"),
      ffctl("ConfigTrajectorySinesAboveNyquist", sines_config("amplitudes_um = [1.0]\nfrequencies_hz = [6000.0]"),
            "trajectory.frequencies_hz[0] = 6000: must be at most half the loop rate"),
      ffctl("ConfigTrajectoryStepsHoldZero", sim_steps_config("levels_um = [1.0, 10.0]\nholds_s = [1.0, 0.0]"),
            "trajectory.holds_s[1] = 0: must be a finite number in (0, 10000000] s"),
      ffctl("ConfigTrajectoryStepsHoldsMismatch", sim_steps_config("levels_um = [1.0, 10.0]\nholds_s = [1.0]"),
            "trajectory.holds_s: has 1 elements, expected 2 (one per level)"),
      ffctl("ConfigTrajectoryStepsLevelUnreachable", sim_steps_config("levels_um = [1.0, 1e5]\nholds_s = [1.0, 1.0]"),
            "trajectory.levels_um = 100000: set-points 1..100000 um leave the model's reachable range"),
      ffctl("ConfigTrajectoryStepsLevelNaN", sim_steps_config("levels_um = [1.0, nan]\nholds_s = [1.0, 1.0]"),
            "trajectory.levels_um[1] = nan: must be a finite number"),
      ffctl("ConfigTrajectoryStepsHoldBelowPeriod", sim_steps_config("levels_um = [1.0, 10.0]\nholds_s = [1.0, 1e-5]"),
            "trajectory.holds_s[1] = 1e-05: must last at least one loop period"),
      ffctl("ConfigTrajectoryCsvFarOutside", csv_trajectory_config("t,z\n0,1\n0.001,900\n"),
            "um leave the model's reachable range"),
      ffctl("ConfigTrajectoryCsvBeyondLimit", csv_trajectory_config("t,z\n0,1\n0.001,1e9\n"),
            "must be a finite number in [-1000000, 1000000] um"),
      ffctl("ConfigPlantResonanceAboveNyquist",
            config_with({{"dynamics = false", "dynamics = true"}, {"natural_frequency_hz = 3000.0", "natural_frequency_hz = 1e7"}}),
            "backend.sim.natural_frequency_hz = 10000000: must be below half the loop rate (5000 Hz at loop.rate_hz = 10000)"),
      ffctl("ConfigPlantCreepPercentNegative",
            config_with({{"[backend.sim.fault]", "[backend.sim.creep]\nenabled = true\npercent_per_decade = -1.0\n\n[backend.sim.fault]"}}),
            "backend.sim.creep.percent_per_decade = -1: must be a finite number in [0, 10] %"),
      ffctl("ConfigPlantCreepPercentNaN",
            config_with({{"[backend.sim.fault]", "[backend.sim.creep]\nenabled = true\npercent_per_decade = nan\n\n[backend.sim.fault]"}}),
            "backend.sim.creep.percent_per_decade = nan: must be a finite number"),
      ffctl("ConfigPlantCreepBandTooNarrow",
            config_with({{"[backend.sim.fault]", "[backend.sim.creep]\nenabled = true\nmax_time_s = 0.002\n\n[backend.sim.fault]"}}),
            "backend.sim.creep.max_time_s = 0.002: must be a finite number from 10 to 1e9 times creep.min_time_s"),
      ffctl("ConfigPlantCreepMinTimeZero",
            config_with({{"[backend.sim.fault]", "[backend.sim.creep]\nenabled = true\nmin_time_s = 0.0\n\n[backend.sim.fault]"}}),
            "backend.sim.creep.min_time_s = 0: must be a finite number in [1e-06, 1000] s"),
      ffctl("ConfigPlantCreepPerDecadeOutOfRange",
            config_with({{"[backend.sim.fault]", "[backend.sim.creep]\nenabled = true\nper_decade = 50\n\n[backend.sim.fault]"}}),
            "backend.sim.creep.per_decade = 50: must be an integer in [1, 10]"),
      ffctl("ConfigPlantCreepUnknownKey",
            config_with({{"[backend.sim.fault]", "[backend.sim.creep]\nenabled = true\ntau = 1.0\n\n[backend.sim.fault]"}}),
            "backend.sim.creep.tau"),
      ffctl("ConfigPlantDampingUnbounded",
            config_with({{"dynamics = false", "dynamics = true"}, {"damping_ratio = 0.3", "damping_ratio = 1e9"}}),
            "backend.sim.damping_ratio = 1000000000: must be a number in (0, 100]"),
      ffctl("ConfigModelPathEmpty",
            {{"c.toml", replaced(pihyst::test::sim_config_text(), "file = \"" PIHYST_SOURCE_DIR
                                                                  "/configs/models/sim-identified-rate.toml\"",
                                 "file = \"\"")}},
            "ffctl: '': no model file given (the path is empty)"),
      with_setup(ffctl("FfctlConfigIsADirectory", {}, "ffctl: cdir: is a directory, not a configuration file",
                       "--config cdir --duration 0.2 --summary json --lcm-log run.lcmlog"),
                 "mkdir -p cdir"),
      ffctl("FfctlConfigIsNotARegularFile", {}, "ffctl: /dev/zero: not a regular file (a configuration file must be a regular file)",
            "--config /dev/zero --duration 0.2 --summary json --lcm-log run.lcmlog"),
      with_setup(ffctl("FfctlConfigTooLarge", {}, "ffctl: big.toml: 2097152 bytes, more than the 1048576 bytes a configuration file may have",
                       "--config big.toml --duration 0.2 --summary json --lcm-log run.lcmlog"),
                 "truncate -s 2M big.toml"),
      // The LCM log path is checked before the first set-point: refused, nothing driven.
      with_setup(ffctl("FfctlLcmLogIsADirectory", config_with({}), "ffctl: lcm.log_file logdir: is a directory; it must name a file",
                       "--config c.toml --duration 0.2 --summary json --lcm-log logdir"),
                 "mkdir -p logdir"),
      ffctl("FfctlLcmLogInMissingDirectory", config_with({}),
            "ffctl: lcm.log_file nodir/run.lcmlog: the directory nodir does not exist",
            "--config c.toml --duration 0.2 --summary json --lcm-log nodir/run.lcmlog"),
      on_special(ffctl("FfctlLcmLogIsASocket", config_with({}),
                       "ffctl: lcm.log_file sock: is a socket; an output must be a file, a FIFO or a character device",
                       "--config c.toml --duration 0.2 --summary json --lcm-log sock"),
                 kMakeSocket),
      on_special(ffctl("FfctlLcmLogIsAFifoWithoutReader", config_with({}),
                       "ffctl: lcm.log_file p: is a FIFO with no reader (start the reader first)",
                       "--config c.toml --duration 0.2 --summary json --lcm-log p"),
                 "mkfifo p"),
      on_special(ffctl("FfctlLcmLogIsADanglingLinkIntoAMissingDirectory", config_with({}),
                       "ffctl: lcm.log_file run.lcmlog: is a symbolic link to logs/run.lcmlog, whose directory logs does not exist",
                       "--config c.toml --duration 0.2 --summary json --lcm-log run.lcmlog"),
                 "ln -s logs/run.lcmlog run.lcmlog"),
      // The run goes on when its log cannot be written; the log error is the exit status 4
      // (no --summary here: the table's rows print nothing on stdout).
      on_device(ffctl("FfctlLcmLogIsAFullDevice", config_with({}), "ffctl: lcm.log_file full: write failed (No space left on device)",
                      "--config c.toml --duration 0.2 --lcm-log full", 4),
                kMknodFull),

      // ---- feedback and learning ([control], [control.pid], [control.notch], [ilc]) ----
      // The IIO backend (docs/ffctl.md "DAQ backend"), configs/iio-sim.toml. Port 1 on
      // loopback: nothing listens there (the rows that need a device: test_iio_sim).
      ffctl("FfctlIioNoContextAtTheUri", feedback_with({{"uri = \"ip:127.0.0.1\"", "uri = \"ip:127.0.0.1:1\""}}, "iio-sim.toml"),
            PIHYST_HAVE_IIO ? "ffctl: backend.iio.uri = \"ip:127.0.0.1:1\": no IIO context at the URI ("
                            : "ffctl: backend.kind = \"iio\": this ffctl was built without libiio"),
      ffctl("FfctlIioUriScheme", feedback_with({{"uri = \"ip:127.0.0.1\"", "uri = \"usb:1.2.3\""}}, "iio-sim.toml"),
            "backend.iio.uri = \"usb:1.2.3\": must be \"ip:HOST\" or \"ip:HOST:PORT\""),
      ffctl("FfctlIioZeroSensorGain", feedback_with({{"input_um_per_v = 3.0", "input_um_per_v = 0.0"}}, "iio-sim.toml"),
            "backend.iio.input_um_per_v = 0: must be a finite, non-zero sensor gain"),
      ffctl("FfctlIioTimeoutBelowAMillisecond", feedback_with({{"timeout_s = 0.05", "timeout_s = 0.0001"}}, "iio-sim.toml"),
            "backend.iio.timeout_s = 0.0001: must be in [0.001, 10] s"),
      ffctl("FfctlIioOneDeviceBothWays",
            feedback_with({{"input_device = \"pihyst-adc\"", "input_device = \"pihyst-dac\""}}, "iio-sim.toml"),
            "backend.iio.input_device = \"pihyst-dac\": must differ from backend.iio.output_device"),
      ffctl("FfctlIioChannelIndexNegative", feedback_with({{"output_channel = 0", "output_channel = -1"}}, "iio-sim.toml"),
            "backend.iio.output_channel = -1: must be an integer in [0, 1023]"),
      ffctl("FfctlIioOutputRangeEmpty", feedback_with({{"output_max_v = 10.0", "output_max_v = 0.0"}}, "iio-sim.toml"),
            "backend.iio.output_max_v = 0: must be finite and greater than output_min_v"),
      // The Comedi backend, configs/comedi.toml: no board at the device file.
      ffctl("FfctlComediDeviceAbsent",
            feedback_with({{"device = \"/dev/comedi0\"", "device = \"/nonexistent/comedi0\""}}, "comedi.toml"),
            PIHYST_HAVE_COMEDI ? "ffctl: backend.comedi.device = \"/nonexistent/comedi0\": cannot open it (No such file or "
                                 "directory); is the board's Comedi driver loaded"
                               : "ffctl: backend.kind = \"comedi\": this ffctl was built without comedilib"),
      ffctl("FfctlComediUnknownReference", feedback_with({{"input_aref = \"ground\"", "input_aref = \"differential\""}}, "comedi.toml"),
            "backend.comedi.input_aref = \"differential\": must be \"ground\", \"common\", \"diff\" or \"other\""),
      ffctl("FfctlComediRangeIndexNegative", feedback_with({{"output_range = 0", "output_range = -1"}}, "comedi.toml"),
            "backend.comedi.output_range = -1: must be an integer in [0, 255]"),
      ffctl("FfctlPidNegativeGain", feedback_with({{"kp = 0.0667", "kp = -0.1"}}),
            "control.pid.kp = -0.1: a gain must be a finite number >= 0"),
      ffctl("FfctlPidNonFiniteGain", feedback_with({{"ki = 1000.0", "ki = inf"}}), "control.pid.ki = inf: must be a finite number"),
      ffctl("FfctlPidNegativeBackCalculation", feedback_with({{"back_calculation = 1000.0", "back_calculation = -5"}}),
            "control.pid.back_calculation = -5: a gain must be a finite number >= 0"),
      ffctl("FfctlNotchAtNyquist", feedback_with({{"frequencies_hz = [1000.0]", "frequencies_hz = [5000.0]"}}),
            "control.notch.frequencies_hz[0] = 5000: a filter frequency must be > 0 and below the Nyquist frequency"),
      ffctl("FfctlNotchAboveNyquist", feedback_with({{"frequencies_hz = [1000.0]", "frequencies_hz = [7500.0]"}}),
            "control.notch.frequencies_hz[0] = 7500: a filter frequency must be > 0 and below the Nyquist frequency"),
      ffctl("FfctlLowPassAtNyquist", feedback_with({{"low_pass_hz = 0.0", "low_pass_hz = 5000.0"}}),
            "control.low_pass_hz = 5000: a filter frequency must be > 0 and below the Nyquist frequency"),
      ffctl("FfctlControlModeMisspelled", feedback_with({{"mode = \"both\"", "mode = \"feedbak\""}}),
            "control.mode = \"feedbak\": must be \"feedforward\", \"feedback\" or \"both\""),
      ffctl("FfctlControlInjectMisspelled", feedback_with({{"inject = \"displacement\"", "inject = \"volts\""}}),
            "control.inject = \"volts\": must be \"displacement\""),
      ffctl("FfctlIlcPeriodAboveCapacity",
            feedback_with({{"period_samples = 500", "period_samples = 200000"}}, "scan-ilc.toml"),
            "ilc.period_samples = 200000: is longer than the loop's ILC capacity of 100000 samples"),
      ffctl("FfctlIlcPeriodNotTheTrajectorys", feedback_with({{"period_samples = 500", "period_samples = 250"}}, "scan-ilc.toml"),
            "ilc.period_samples = 250: must equal the trajectory's period: the trajectory's period is 0.05 s = 500 samples"),
      ffctl("FfctlIlcOnNonPeriodicTrajectory",
            feedback_with({{"kind = \"triangle\"                # period 50 ms = 500 samples (ilc.period_samples)\n"
                            "frequency_hz = 20.0\n",
                            "kind = \"ramps\"\n"},
                           {"turnaround = 0.8", "# turnaround = 0.8"}},
                          "scan-ilc.toml"),
            "ilc.enabled = true: learning needs a periodic trajectory; trajectory.kind = \"ramps\" is not"),
      // a whole number of samples is whole to rounding, not to 1e-6 of the period:
      // 10.000008 s and 5.000001 s at 10 kHz are 100000.08 and 50000.01 samples
      ffctl("FfctlIlcPeriodNotWholeSamples",
            feedback_with({{"frequency_hz = 20.0\n", "frequency_hz = 0.09999992000006401\n"},
                           {"period_samples = 500", "period_samples = 100000"}},
                          "scan-ilc.toml"),
            "ilc.period_samples = 100000: the trajectory's period is 10.000008 s = 100000.08 samples at loop.rate_hz = "
            "10000, not a whole number of samples"),
      ffctl("FfctlIlcPeriodNotWholeSamplesHundredth",
            feedback_with({{"frequency_hz = 20.0\n", "frequency_hz = 0.199999960000008\n"},
                           {"period_samples = 500", "period_samples = 50000"}},
                          "scan-ilc.toml"),
            "ilc.period_samples = 50000: the trajectory's period is 5.000001 s = 50000.01 samples at loop.rate_hz = "
            "10000, not a whole number of samples"),
      // a range refusal gives the range, and output_min/output_max which must exceed which
      ffctl("FfctlIlcGainAboveTwo", feedback_with({{"gain = 0.3", "gain = 5.0"}}, "scan-ilc.toml"),
            "ilc.gain = 5: must be in (0, 2]"),
      ffctl("FfctlNotchDepthTooDeep", feedback_with({{"depths_db = [20.0]", "depths_db = [300.0]"}}, "scan-ilc.toml"),
            "control.notch.depths_db[0] = 300: must be in (0, 200] dB"),
      ffctl("FfctlPidSetpointWeightAboveOne", feedback_with({{"setpoint_weight = 1.0", "setpoint_weight = 1.5"}}, "scan-ilc.toml"),
            "control.pid.setpoint_weight = 1.5: must be in [0, 1]"),
      ffctl("FfctlPidOutputMinAboveMax", feedback_with({{"output_min = -3.0", "output_min = 4.0"}}, "scan-ilc.toml"),
            "control.pid.output_max = 3: must be greater than output_min (the PID's output range)"),
      ffctl("FfctlPidOutputMaxEqualsMin", feedback_with({{"output_max = 3.0", "output_max = -3.0"}}, "scan-ilc.toml"),
            "control.pid.output_max = -3: must be greater than output_min (the PID's output range)"),
      // methods appear by name, never as an enum number
      ffctl("FfctlPreviewOnRateModelNamesTheMethod",
            config_with({{"method = \"singularity-free\"", "method = \"preview\""}}),
            "compensator.method = preview: not available for a rate-dependent model (play.rate_slopes); use "
            "singularity-free or classical"),
      ffctl("FfctlPreviewWithIlcNamesTheMethod",
            feedback_with({{"method = \"singularity-free\"", "method = \"preview\""}}, "scan-ilc.toml"),
            "compensator.method = \"preview\": the preview inverse plans its reversals from the set-points it previews"),
      ffctl("FfctlIlcNegativeGain", feedback_with({{"gain = 0.3", "gain = -0.5"}}, "scan-ilc.toml"), "ilc.gain = -0.5"),
      ffctl("FfctlIlcResonanceAtNyquist",
            feedback_with({{"plant_resonance_hz = 0.0", "plant_resonance_hz = 5000.0"}}, "scan-ilc.toml"),
            "ilc.plant_resonance_hz = 5000"),
      ffctl("FfctlIlcDampingNotPositive",
            feedback_with({{"plant_resonance_hz = 0.0", "plant_resonance_hz = 1000.0"}, {"plant_damping = 0.05", "plant_damping = 0.0"}},
                          "scan-ilc.toml"),
            "ilc.plant_damping = 0"),

      // ---- ffctl command line ----
      ffctl("FfctlDurationZero", config_with({}),
            "ffctl: --duration 0 s is less than half a loop period (5e-05 s at loop.rate_hz = 10000): it runs no sample",
            "--config c.toml --duration 0 --summary json --lcm-log run.lcmlog"),
      ffctl("FfctlDurationBelowHalfAPeriod", config_with({}),
            "ffctl: --duration 4e-05 s is less than half a loop period",
            "--config c.toml --duration 0.00004 --summary json --lcm-log run.lcmlog"),
      ffctl("FfctlDurationMissingValue", config_with({}), "--duration: missing its value (the next argument '--summary' is an option)",
            "--config c.toml --duration --summary json --lcm-log run.lcmlog", 105),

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
    if (!row.setup.empty()) {
      EXPECT_EQ(sh("cd " + q(dir_) + " && " + row.setup), 0) << row.setup;
    }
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
  if (row.needs_mknod && sh("cd " + q(dir_) + " && " + kMknodFull + " 2>/dev/null && rm -f full") != 0)
    GTEST_SKIP() << "mknod of a character device is not permitted here (root only)";
  for (bool preexisting : {false, true}) {
    SCOPED_TRACE(preexisting ? "with pre-existing output files" : "without output files");
    for (const auto& o : row.outputs) {
      std::remove(path(o).c_str());
      if (preexisting) write(o, kSentinel);
    }
    // the special files of an output row are made again by its setup
    if (row.outputs.empty() && !row.setup.empty()) (void)sh("cd " + q(dir_) + " && rm -rf full sock p out.csv d run.lcmlog");
    const pihyst::test::CliResult r = run_row(row);
    EXPECT_EQ(r.code, row.code) << r.err;
    EXPECT_NE(r.err.find(row.expect), std::string::npos) << "expected: " << row.expect << "\n     got: " << r.err;
    EXPECT_EQ(r.out, "") << "a refused run printed a result / summary";
    if (row.needs_mknod) {
      EXPECT_EQ(sh("cd " + q(dir_) + " && test -c full"), 0) << "the device node was replaced";
    }
    for (const auto& o : row.outputs) {
      if (preexisting) {
        EXPECT_EQ(slurp(path(o)), kSentinel) << o << " was changed by a refused run";
      } else {
        EXPECT_FALSE(exists(path(o))) << o << " was written by a refused run";
      }
      EXPECT_FALSE(exists(path(o + ".tmp"))) << o << ".tmp was left behind";
    }
    // nor a unique temporary of the atomic writer (".NAME.XXXXXX") anywhere in the scratch directory
    EXPECT_EQ(pihyst::test::sh("cd " + q(dir_) + " && ! find . -name '.*.[A-Za-z0-9][A-Za-z0-9][A-Za-z0-9][A-Za-z0-9][A-Za-z0-9][A-Za-z0-9]' | grep -q ."), 0) << "a temporary was left behind";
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
  // the user's files that a fixed temporary name would have overwritten or consumed
  write("out.csv.tmp", kSentinel);
  write(".tmp", kSentinel);
  const auto p = run("plan --model " + q(path("m.toml")) + " --trajectory " + q(path("t.csv")) + " --out " +
                     q(path("out.csv")));
  EXPECT_EQ(p.code, 0) << p.err;
  EXPECT_EQ(slurp(path("out.csv")).rfind("t,z_desired,x,z_model,error\n", 0), 0u);
  EXPECT_EQ(slurp(path("out.csv.tmp")), kSentinel);
  EXPECT_EQ(slurp(path(".tmp")), kSentinel);
  write("sim.csv", kSentinel);
  const auto s = run("simulate --model " + q(path("m.toml")) + " --input " + q(path("x.csv")) + " --out " +
                     q(path("sim.csv")));
  EXPECT_EQ(s.code, 0) << s.err;
  EXPECT_EQ(slurp(path("sim.csv")).rfind("t,x,z\n", 0), 0u);  // replaced the pre-existing file
  write("c.toml", pihyst::test::sim_config_text());
  write("run.lcmlog", kSentinel);
  write("run.lcmlog.tmp", kSentinel);
  const auto f = run_program(PIHYST_FFCTL, "--config " + q(path("c.toml")) + " --duration 0.05 --summary json --lcm-log " +
                                               q(path("run.lcmlog")));
  EXPECT_EQ(f.code, 0) << f.err;
  EXPECT_GT(nlohmann::json::parse(f.out, nullptr, false).value("samples", 0), 0);
  EXPECT_GT(pihyst::test::read_trace_log(path("run.lcmlog")).command_v.size(), 0u);
  EXPECT_EQ(slurp(path("run.lcmlog.tmp")), kSentinel);  // the log's temporary had a unique name
}

}  // namespace
