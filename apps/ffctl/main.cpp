// ffctl: the real-time feed-forward daemon (README "ffctl").
//   ffctl [--config FILE.toml] [--duration S] [--summary json] [--lcm-url URL] [--lcm-log PATH]
// Without --duration it runs until SIGINT/SIGTERM (ramp to the safe output, flush the
// traces, exit 0); SIGHUP re-reads the [trajectory] section and hands it to the loop.
#include <signal.h>
#include <time.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "cli_values.hpp"
#include "pihyst/io/input_error.hpp"
#include "pihyst/number_text.hpp"
#include "pihyst/runtime/ffctl.hpp"

namespace {

nlohmann::json to_json_base(const pihyst::runtime::FfctlSummary& s);

nlohmann::json to_json(const pihyst::runtime::FfctlSummary& s) {
  nlohmann::json j = to_json_base(s);
  if (s.method == "preview")
    j["preview"] = {{"reversals", s.preview.reversals},
                    {"inexact_samples", s.preview.inexact_samples},
                    {"infeasible_segments", s.preview.infeasible_segments},
                    {"late_reversals", s.preview.late_reversals},
                    {"unfollowed_overshoots", s.preview.unfollowed_overshoots}};
  if (!s.driver_counters.empty()) {
    nlohmann::json d = {{"fault", s.driver_fault}};
    for (const auto& [k, v] : s.driver_counters) d[k] = v;
    j["driver"] = d;
  }
  return j;
}

nlohmann::json to_json_base(const pihyst::runtime::FfctlSummary& s) {
  nlohmann::json faults = nlohmann::json::array();
  for (const auto& e : s.fault_events)
    faults.push_back({{"code", pihyst::runtime::fault_code_name(e.code)},
                      {"sample", e.sample},
                      {"t_s", static_cast<double>(e.sample) * s.period_s}});
  return {{"samples", s.samples},
          {"tracking_samples", s.tracking_samples},
          {"overruns", s.overruns},
          {"skipped_periods", s.skipped_periods},
          {"rmse_um", s.rmse_um},
          {"max_error_um", s.max_error_um},
          {"latency_us", {{"p50", s.latency_p50_us}, {"p99", s.latency_p99_us}, {"p999", s.latency_p999_us}, {"max", s.latency_max_us}}},
          {"compute_us", {{"p50", s.compute_p50_us}, {"p99", s.compute_p99_us}, {"max", s.compute_max_us}}},
          {"trace_published", s.trace_published},
          {"trace_dropped", s.trace_dropped},
          {"trace_discarded", s.trace_discarded},
          {"trace_sink", s.trace_sink},
          {"faults", s.faults},
          {"fault_events", faults},
          {"slew_limited_samples", s.slew_limited},
          {"clamped_samples", s.clamped},
          {"weights_held_samples", s.weights_held},
          {"commands_accepted", s.commands_accepted},
          {"commands_rejected", s.commands_rejected},
          {"final_state", s.final_state},
          {"stop", {{"end", s.stop_end}, {"s", s.stop_s}}},
          {"method", s.method}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ffctl: real-time Prandtl-Ishlinskii feed-forward controller (pihyst)"};
  std::string config_path, summary, lcm_url, lcm_log;
  double duration = -1.0;
  bool print_default = false, url_given = false;
  app.add_option("--config", config_path, "configuration file (default: the embedded configs/sim.toml)");
  app.add_option("--duration", duration, "run this many seconds (loop time), then stop; default: until SIGINT/SIGTERM")
      ->check(pihyst::app::number_in(0.0, 1e7, "s"));
  app.add_option("--summary", summary, "print a summary at exit: json")->check(pihyst::app::one_of({"json"}));
  auto* url_opt = app.add_option("--lcm-url", lcm_url, "override lcm.url (\"\" : no live bus)");
  app.add_option("--lcm-log", lcm_log, "override lcm.log_file (an LCM log written alongside)");
  app.add_flag("--print-default-config", print_default, "print the embedded configs/sim.toml and exit");
  pihyst::app::refuse_options_as_values(app);
  CLI11_PARSE(app, argc, argv);
  url_given = url_opt->count() > 0;

  if (print_default) {
    std::cout << pihyst::runtime::embedded_default_text();
    return 0;
  }

  // Signals are taken synchronously by this thread; every thread started below
  // inherits the blocked mask, so none is interrupted by them.
  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGINT);
  sigaddset(&sigs, SIGTERM);
  sigaddset(&sigs, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &sigs, nullptr);

  std::unique_ptr<pihyst::runtime::FfctlRunner> runner;
  try {
    pihyst::runtime::FfctlConfig cfg = config_path.empty() ? pihyst::runtime::embedded_default_config()
                                                           : pihyst::runtime::load_ffctl_config(config_path);
    if (url_given) cfg.lcm.url = lcm_url;
    if (!lcm_log.empty()) cfg.lcm.log_file = lcm_log;
    if (url_given || !lcm_log.empty()) cfg.lcm.enabled = true;
    cfg.lcm.validate();
    if (duration >= 0) {
      // loop.max_samples = 0 means "no limit": a duration that rounds to no sample is refused
      const double samples = std::round(duration * cfg.loop.rate_hz);
      if (samples < 1)
        throw pihyst::io::InputError("--duration " + pihyst::number_text(duration) + " s is less than half a loop period (" +
                                     pihyst::number_text(0.5 / cfg.loop.rate_hz) + " s at loop.rate_hz = " +
                                     pihyst::number_text(cfg.loop.rate_hz) + "): it runs no sample");
      cfg.loop.max_samples = static_cast<std::uint64_t>(samples);
    }
    runner = std::make_unique<pihyst::runtime::FfctlRunner>(std::move(cfg));
    runner->start();
  } catch (const std::exception& e) {
    std::cerr << "ffctl: " << e.what() << "\n";
    return 2;
  }
  const auto& cfg = runner->config();
  std::cerr << "ffctl: " << cfg.source << ": " << pihyst::method_name(cfg.method) << " compensator ("
            << cfg.model_path << "), backend " << cfg.backend << ", " << cfg.trajectory.describe() << ", "
            << cfg.loop.rate_hz << " Hz" << (duration >= 0 ? "" : "; until SIGINT/SIGTERM") << "\n";

  int stop_signal = 0;
  while (!runner->finished()) {
    timespec timeout{0, 50 * 1000 * 1000};
    const int sig = sigtimedwait(&sigs, nullptr, &timeout);
    if (sig == SIGINT || sig == SIGTERM) {
      if (!stop_signal) {
        stop_signal = sig;
        runner->request_stop();
      } else {
        // a second signal: no more ramp, the safe output now
        runner->request_stop_now();
      }
    } else if (sig == SIGHUP) {
      if (config_path.empty()) {
        std::cerr << "ffctl: SIGHUP: running the embedded configuration, no file to re-read\n";
        continue;
      }
      try {
        const auto spec = pihyst::runtime::load_trajectory_section(config_path);
        if (runner->change_trajectory(spec))
          std::cerr << "ffctl: SIGHUP: trajectory -> " << spec.describe() << "\n";
        else
          std::cerr << "ffctl: SIGHUP: previous trajectory change still pending, ignored\n";
      } catch (const std::exception& e) {
        std::cerr << "ffctl: SIGHUP: kept the current trajectory: " << e.what() << "\n";
      }
    }
  }
  const pihyst::runtime::FfctlSummary s = runner->finish();
  if (summary == "json") std::cout << to_json(s).dump(2) << std::endl;
  std::cerr << "ffctl: " << s.samples << " samples, rms error " << s.rmse_um << " um, max " << s.max_error_um
            << " um, " << s.overruns << " overruns, " << s.faults << " faults, traces " << s.trace_published
            << " published / " << s.trace_dropped << " dropped"
            << (s.trace_discarded ? " / " + std::to_string(s.trace_discarded) + " discarded (no LCM sink)" : std::string())
            << (stop_signal ? std::string(", stopped by ") + (stop_signal == SIGINT ? "SIGINT" : "SIGTERM") : "")
            << "\n";
  for (const auto& e : s.fault_events)
    std::cerr << "ffctl: fault " << pihyst::runtime::fault_code_name(e.code) << " at sample " << e.sample << " (t = "
              << static_cast<double>(e.sample) * s.period_s << " s); output held at the safe "
              << cfg.loop.safety.safe_output_v << " V from that sample on\n";
  return s.faults > 0 && !stop_signal ? 3 : 0;
}
