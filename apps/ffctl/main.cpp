// ffctl: the real-time feed-forward daemon (docs/ffctl.md).
//   ffctl [--config FILE.toml] [--duration S] [--summary json] [--lcm-url URL] [--lcm-log PATH] [--realtime]
// Without --duration it runs until SIGINT/SIGTERM (ramp to the safe output, flush the
// traces, exit 0); SIGHUP re-reads the [trajectory] section and hands it to the loop.
#include <signal.h>
#include <time.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iterator>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>

#include "cli_values.hpp"
#include "pihyst/driver/stop_token.hpp"
#include "pihyst/io/input_error.hpp"
#include "pihyst/text/number_text.hpp"
#include "pihyst/ffctl/ffctl.hpp"

// SIGHUP with [[axis]] tables: re-reads every axis's [axis.trajectory]; the axes whose table
// changed switch together, the others run on. `base` is what the run has (updated).
static void sighup_axes(pihyst::ffctl::FfctlRunner& runner, const std::string& path, std::vector<pihyst::ffctl::AxisTrajectory>& base) {
  std::vector<pihyst::ffctl::AxisTrajectory> now = pihyst::ffctl::load_axis_trajectories(path);
  if (now.size() != base.size())
    throw std::runtime_error(path + " now has " + std::to_string(now.size()) + " [[axis]] tables, the run " +
                             std::to_string(base.size()) + ": axes are not added or removed at run time");
  std::vector<std::pair<std::size_t, pihyst::runtime::TrajectorySpec>> changes;
  for (std::size_t i = 0; i < now.size(); ++i) {
    if (now[i].name != base[i].name)
      throw std::runtime_error("axis[" + std::to_string(i) + "].name = \"" + now[i].name + "\": the run's axis " +
                               std::to_string(i) + " is \"" + base[i].name + "\" (axes are not renamed or reordered at run time)");
    // the table as written, and for a CSV trajectory the file's samples (edited in place)
    const pihyst::runtime::TrajectorySpec &a = now[i].spec, &b = base[i].spec;
    const bool csv_changed = a.kind == pihyst::runtime::TrajectoryKind::csv && (a.csv.t != b.csv.t || a.csv.z != b.csv.z);
    if (now[i].text != base[i].text || csv_changed) changes.emplace_back(i, now[i].spec);
  }
  if (changes.empty()) {
    std::cerr << "ffctl: SIGHUP: no axis's trajectory changed\n";
    return;
  }
  if (!runner.change_axis_trajectories(changes)) {
    std::cerr << "ffctl: SIGHUP: a previous trajectory change is still pending, ignored\n";
    return;
  }
  std::string msg;
  for (const auto& [i, spec] : changes) {
    msg += "ffctl: SIGHUP: axis " + now[i].name + ": trajectory -> " + spec.describe() + "\n";
    base[i] = now[i];
  }
  std::cerr << msg;
}

int main(int argc, char** argv) {
  CLI::App app{"ffctl: real-time Prandtl-Ishlinskii feed-forward controller (pihyst)"};
  std::string config_path, summary, lcm_url, lcm_log;
  double duration = -1.0;
  bool print_default = false, url_given = false, realtime = false;
  app.add_option("--config", config_path, "configuration file (default: the embedded configs/sim.toml)");
  app.add_option("--duration", duration, "run this many seconds (loop time), then stop; default: until SIGINT/SIGTERM")
      ->check(pihyst::app::number_in(0.0, 1e7, "s"));
  app.add_option("--summary", summary, "print a summary at exit: json")->check(pihyst::app::one_of({"json"}));
  auto* url_opt = app.add_option("--lcm-url", lcm_url, "override lcm.url (\"\" : no live bus)");
  app.add_option("--lcm-log", lcm_log, "override lcm.log_file (an LCM log written alongside)");
  app.add_flag("--realtime", realtime,
               "set loop.realtime and loop.lock_memory (SCHED_FIFO, mlockall; root or CAP_SYS_NICE and CAP_IPC_LOCK)");
  app.add_flag("--print-default-config", print_default, "print the embedded configs/sim.toml and exit");
  // What the documentation lists, from the code itself (docs/ffctl.md is checked against these).
  bool list_config = false, list_summary = false, list_flags = false;
  app.add_flag("--list-config-keys", list_config,
               "print every configuration key (name, type, condition; tab-separated) and exit");
  app.add_flag("--list-summary-keys", list_summary, "print every key --summary json can write and exit");
  app.add_flag("--list-trace-flags", list_flags, "print the trace flags (bit, value, name; tab-separated) and exit");
  pihyst::app::refuse_options_as_values(app);
  CLI11_PARSE(app, argc, argv);
  url_given = url_opt->count() > 0;

  if (print_default) {
    std::cout << pihyst::ffctl::embedded_default_text();
    return 0;
  }
  if (list_config || list_summary || list_flags) {
    if (list_config)
      for (const auto& k : pihyst::ffctl::config_keys()) {
        std::cout << k.name << '\t' << pihyst::ffctl::config_key_type_name(k.type);
        if (k.type == pihyst::ffctl::ConfigKey::Type::integer) std::cout << " in [" << k.min << ", " << k.max << "]";
        std::cout << '\t' << k.when << '\n';
      }
    if (list_summary)
      for (const std::string& k : pihyst::ffctl::summary_keys()) std::cout << k << '\n';
    if (list_flags)
      for (std::size_t i = 0; i < std::size(pihyst::runtime::trace_flag_names); ++i)
        std::cout << i << '\t' << pihyst::runtime::trace_flag_names[i].flag << '\t' << pihyst::runtime::trace_flag_names[i].name
                  << '\n';
    return 0;
  }

  // Signals are taken synchronously by one signal thread; every other thread (this one,
  // the loop, the publisher) inherits the blocked mask, so none is interrupted by them.
  // SIGINT/SIGTERM set the stop token at once: every phase that waits or retries before
  // the loop runs (the CAN connect retries, start-up) checks it and ends within one
  // StopToken slice, and this thread forwards it to a running loop.
  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGINT);
  sigaddset(&sigs, SIGTERM);
  sigaddset(&sigs, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &sigs, nullptr);
  pihyst::driver::StopToken stop;
  std::atomic<int> stop_signal{0}, stop_count{0}, hup_count{0};
  std::atomic<bool> signals_done{false};
  std::thread signal_thread([&] {
    while (!signals_done.load(std::memory_order_acquire)) {
      timespec timeout{0, 20 * 1000 * 1000};
      const int sig = sigtimedwait(&sigs, nullptr, &timeout);
      if (sig == SIGINT || sig == SIGTERM) {
        int none = 0;
        stop_signal.compare_exchange_strong(none, sig);
        stop_count.fetch_add(1);
        stop.request();
      } else if (sig == SIGHUP) {
        hup_count.fetch_add(1);
      }
    }
  });
  struct JoinSignals {
    std::atomic<bool>& done;
    std::thread& t;
    ~JoinSignals() {
      done.store(true, std::memory_order_release);
      t.join();
    }
  } join_signals{signals_done, signal_thread};
  auto signal_name = [&] { return stop_signal.load() == SIGINT ? "SIGINT" : "SIGTERM"; };

  std::unique_ptr<pihyst::ffctl::FfctlRunner> runner;
  try {
    pihyst::ffctl::FfctlConfig cfg = config_path.empty() ? pihyst::ffctl::embedded_default_config()
                                                           : pihyst::ffctl::load_ffctl_config(config_path);
    if (url_given) cfg.lcm.url = lcm_url;
    if (!lcm_log.empty()) cfg.lcm.log_file = lcm_log;
    if (url_given || !lcm_log.empty()) cfg.lcm.enabled = true;
    if (realtime) cfg.loop.realtime = cfg.loop.lock_memory = true;
    cfg.lcm.validate();
    if (duration >= 0) {
      // loop.max_samples = 0 means "no limit": a duration that rounds to no sample is refused
      const double samples = std::round(duration * cfg.loop.rate_hz);
      if (samples < 1)
        throw pihyst::io::InputError("--duration " + pihyst::text::number_text(duration) + " s is less than half a loop period (" +
                                     pihyst::text::number_text(0.5 / cfg.loop.rate_hz) + " s at loop.rate_hz = " +
                                     pihyst::text::number_text(cfg.loop.rate_hz) + "): it runs no sample");
      cfg.loop.max_samples = static_cast<std::uint64_t>(samples);
    }
    runner = std::make_unique<pihyst::ffctl::FfctlRunner>(std::move(cfg), &stop);
    runner->start();
  } catch (const pihyst::driver::StopRequested& e) {
    // a stop before the loop ran: nothing was driven, nothing is left behind; exit 0
    runner.reset();
    std::cerr << "ffctl: stopped by " << signal_name() << " before the loop started (" << e.what() << ")\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "ffctl: " << e.what() << "\n";
    return 2;
  }
  const auto& cfg = runner->config();
  std::cerr << "ffctl: " << cfg.source << ": " << pihyst::method_name(cfg.method) << " compensator ("
            << cfg.model_path << "), backend " << backend_kind_name(cfg.backend) << ", " << cfg.trajectory.describe() << ", "
            << cfg.loop.rate_hz << " Hz" << (duration >= 0 ? "" : "; until SIGINT/SIGTERM") << "\n";

  int stops_forwarded = 0, hups_seen = 0;
  // An [[axis]] file: each axis's trajectory table as the run began, to see which SIGHUP changes.
  std::vector<pihyst::ffctl::AxisTrajectory> hup_axes;
  if (!config_path.empty() && !cfg.axes.empty()) hup_axes = pihyst::ffctl::load_axis_trajectories(config_path);
  while (!runner->finished()) {
    const int stops = stop_count.load();
    if (stops > stops_forwarded) {
      if (stops_forwarded == 0) runner->request_stop();
      if (stops >= 2) runner->request_stop_now();  // a second signal: no more ramp, the safe output now
      stops_forwarded = stops;
    }
    const int hups = hup_count.load();
    if (hups > hups_seen) {
      hups_seen = hups;
      if (config_path.empty()) {
        std::cerr << "ffctl: SIGHUP: running the embedded configuration, no file to re-read\n";
      } else if (runner->loop().stop_requested()) {
        std::cerr << "ffctl: SIGHUP: ignored, ffctl is stopping\n";
      } else {
        try {
          if (!hup_axes.empty()) {
            sighup_axes(*runner, config_path, hup_axes);
          } else {
            const auto spec = pihyst::ffctl::load_trajectory_section(config_path);
            if (runner->change_trajectory(spec))
              std::cerr << "ffctl: SIGHUP: trajectory -> " << spec.describe() << "\n";
            else
              std::cerr << "ffctl: SIGHUP: previous trajectory change still pending, ignored\n";
          }
        } catch (const std::exception& e) {
          std::cerr << "ffctl: SIGHUP: kept the current trajector" << (hup_axes.empty() ? "y" : "ies") << ": " << e.what()
                    << "\n";
        }
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  const pihyst::ffctl::FfctlSummary s = runner->finish();
  const pihyst::runtime::LoopStats& st = s.loop;
  if (summary == "json") std::cout << pihyst::ffctl::summary_json(s).dump(2) << std::endl;
  // The run's report on stderr in one write: std::cerr writes each << at once, and a summary
  // piped through tee (scripts/main.sh) would otherwise land inside its lines.
  std::ostringstream report;
  report << "ffctl: " << st.samples << " samples, rms error " << st.rmse_um << " um, max " << st.max_error_um
            << " um, " << st.overruns << " overruns, " << st.clamped << " clamped, " << st.faults << " faults, traces " << s.trace_published
            << " published / " << st.trace_dropped << " dropped"
            << (s.trace_discarded ? " / " + std::to_string(s.trace_discarded) + " discarded (no LCM sink)" : std::string())
            << (stop_signal.load() ? std::string(", stopped by ") + signal_name() : "") << "\n";
  if (!s.channels.empty()) {  // a DAQ backend: what one code of each channel is
    report << "ffctl: backend " << pihyst::ffctl::backend_kind_name(s.backend) << " channels:";
    for (const pihyst::ffctl::FfctlSummary::Channel& c : s.channels)
      report << " axis " << c.axis << " " << c.direction << " " << c.device << " " << c.channel << " (step " << c.step << " "
                << c.unit << ")" << (&c == &s.channels.back() ? "" : ",");
    report << "; driver fault " << s.driver_fault << "\n";
  }
  report << "ffctl: overruns: " << pihyst::ffctl::overrun_note(s) << "\n";
  if (st.overruns > 0) report << "ffctl: " << pihyst::ffctl::realtime_hint(s) << "\n";
  if (st.clamped > 0)
    report << "ffctl: clamped: " << st.clamped << " commands were clamped to the model's input range ["
              << cfg.model.input_min << ", " << cfg.model.input_max
              << "] V or the safety clamp (clamped_samples; trace flags clamped_low/clamped_high)\n";
  for (std::size_t i = 0; i < st.recorded_fault_events(); ++i) {
    const pihyst::runtime::FaultEvent& e = st.fault_events[i];
    report << "ffctl: fault " << pihyst::runtime::fault_code_name(e.code) << " at sample " << e.sample << " (t = "
              << static_cast<double>(e.sample) * st.period_s << " s); output held at the safe "
              << cfg.loop.safety.safe_output_v << " V from that sample on\n";
  }
  std::cerr << report.str() << std::flush;
  if (!s.log_error.empty()) {
    std::cerr << "ffctl: " << s.log_error << "\n";
    return 4;
  }
  return st.faults > 0 && !stop_signal.load() ? 3 : 0;
}
