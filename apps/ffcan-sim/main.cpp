// ffcan-sim: a CAN device simulator. Serves the simulated plant (SimPlant, the same one
// ffctl's "sim" backend runs in process) behind the pihyst CAN protocol
// (docs/can-protocol.md), on a SocketCAN interface or on a unix:PATH stand-in, so that
// ffctl with the CAN backend drives a separate process:
//   ffcan-sim --config configs/can.toml &
//   ffctl --config configs/can.toml --duration 2 --summary json
// For every set-point frame it applies the code, advances the plant one period and
// answers with a sample frame (FD: --oversample samples a frame). It sends a sample when
// a host connects (the plant's first period, as the in-process backend reads it), a
// heartbeat every --heartbeat-ms, and a fault frame when the plant reports an error.
// Safe output (docs/can-protocol.md "Watchdog"): a fault, the disable frame (also when
// faulted), a host that stops sending set-points for --watchdog-ms while the output is
// enabled, and a host that disconnects all disable the plant's output.
// It exits cleanly on SIGINT/SIGTERM, or when the host closes the connection (unless
// --keep-listening).
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <iostream>
#include <sstream>
#include <string>

#include <CLI/CLI.hpp>

#include "pihyst/can/can_protocol.hpp"
#include "pihyst/can/can_socket.hpp"
#include "pihyst/ffctl/ffctl_config.hpp"
#include "pihyst/runtime/sim_plant.hpp"
#include "cli_values.hpp"
#include "pihyst/text/number_text.hpp"

#include "device.hpp"

namespace can = pihyst::can;
using pihyst::ffcan_sim::Device;
using pihyst::ffcan_sim::mono_ns;
using pihyst::ffcan_sim::Stats;
using pihyst::driver::DriverError;

namespace {

volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ffcan-sim: the simulated piezo plant behind the pihyst CAN protocol (docs/can-protocol.md)"};
  std::string config_path, listen, fault_kind;
  bool fd_flag = false, keep_listening = false;
  long long id_base = -1, seed = -1;
  double rate_hz = 0, heartbeat_ms = 100, fault_start = -1, fault_duration = -1, watchdog_ms = -1;
  int oversample = 1;
  app.add_option("--config", config_path,
                 "an ffctl configuration: [backend.sim] is the plant, [backend.can] the transport/id_base/fd, "
                 "loop.rate_hz the period (default: the embedded configs/sim.toml plant at 1 kHz on "
                 "unix:/tmp/pihyst-can.sock)");
  app.add_option("--listen", listen, "unix:PATH (AF_UNIX SOCK_SEQPACKET) or can:IFNAME (SocketCAN)");
  app.add_flag("--fd", fd_flag, "send CAN FD sample frames");
  app.add_option("--id-base", id_base, "identifier base (0..0x7FC)")->check(pihyst::app::integer_in<long long>());
  app.add_option("--rate-hz", rate_hz, "set-point rate the plant period is matched to")->check(pihyst::app::number_in(1.0, 100000.0, "Hz"));
  app.add_option("--seed", seed, "plant noise seed")->check(pihyst::app::integer_in<long long>(0, 1LL << 62));
  app.add_option("--heartbeat-ms", heartbeat_ms, "heartbeat period, ms")->check(pihyst::app::number_in(1.0, 10000.0, "ms"));
  app.add_option("--oversample", oversample, "FD: samples a set-point (plant periods of 1/(rate*N)): 1, 2, 3, 4, 6 or 8")
      ->check(pihyst::app::one_of({"1", "2", "3", "4", "6", "8"}));
  app.add_option("--fault", fault_kind, "inject a plant fault: sensor_dropout, nan_reading, stuck_dac, late_samples, "
                                        "driver_error");
  app.add_option("--fault-start", fault_start, "fault start, s of plant time")->check(pihyst::app::number_in(0.0, 1e7, "s"));
  app.add_option("--fault-duration", fault_duration, "fault duration, s (0: until the end)")->check(pihyst::app::number_in(0.0, 1e7, "s"));
  app.add_flag("--keep-listening", keep_listening, "unix: accept the next host after one disconnects");
  app.add_option("--watchdog-ms", watchdog_ms,
                 "no set-point for this long while the output is enabled: disable it and fault (watchdog); "
                 "0: off (default: 3 set-point periods, at least 20 ms)")
      ->check(pihyst::app::number_in(0.0, 60000.0, "ms"));
  pihyst::app::refuse_options_as_values(app);
  CLI11_PARSE(app, argc, argv);

  int lsock = -1, sock = -1;
  std::string unix_path;
  try {
    pihyst::ffctl::FfctlConfig cfg = config_path.empty() ? pihyst::ffctl::embedded_default_config()
                                                           : pihyst::ffctl::load_ffctl_config(config_path);
    if (config_path.empty()) cfg.loop.rate_hz = 1000.0;
    if (listen.empty()) listen = cfg.can.transport;
    if (fd_flag) cfg.can.fd = true;
    std::string id_base_from = config_path.empty() ? "the default" : "backend.can.id_base in " + config_path;
    if (id_base != -1) {
      if (id_base < 0 || id_base > static_cast<long long>(can::kMaxIdBase)) {
        std::ostringstream m;
        m << "--id-base " << id_base << " (0x" << std::hex << std::uppercase << id_base
          << "): must be in 0 ... 0x7FC, so that base + 3 stays an 11-bit standard identifier (<= 0x7FF)";
        throw DriverError(m.str());
      }
      cfg.can.id_base = static_cast<std::uint32_t>(id_base);
      id_base_from = "--id-base";
    }
    if (rate_hz > 0) cfg.loop.rate_hz = rate_hz;
    if (seed >= 0) cfg.sim.seed = static_cast<std::uint64_t>(seed);
    if (oversample > 1 && !cfg.can.fd) throw DriverError("--oversample " + std::to_string(oversample) + " needs --fd");
    if (!fault_kind.empty()) {
      bool found = false;
      using pihyst::runtime::FaultKind;
      for (FaultKind k : {FaultKind::none, FaultKind::sensor_dropout, FaultKind::nan_reading, FaultKind::stuck_dac,
                          FaultKind::late_samples, FaultKind::driver_error})
        if (fault_kind == pihyst::runtime::fault_kind_name(k)) {
          cfg.sim.fault.kind = k;
          found = true;
        }
      if (!found)
        throw DriverError("--fault " + fault_kind +
                          ": unknown fault kind (sensor_dropout, nan_reading, stuck_dac, late_samples, driver_error)");
    }
    if (fault_start >= 0) cfg.sim.fault.start_s = fault_start;
    if (fault_duration >= 0) cfg.sim.fault.duration_s = fault_duration;
    const pihyst::can::TransportSpec t = pihyst::can::parse_transport(listen, "--listen");
    const can::IdMap ids(cfg.can.id_base);
    if (!ids.valid()) {
      std::ostringstream m;
      m << "id_base 0x" << std::hex << std::uppercase << cfg.can.id_base << " (from " << id_base_from
        << "): must be at most 0x7FC, so that base + 3 stays an 11-bit standard identifier (<= 0x7FF)";
      throw DriverError(m.str());
    }
    // The plant's D/A is what the protocol's code drives: 16 bits over [backend.can]'s range.
    using pihyst::text::number_text;
    if (cfg.sim.dac_bits != 16)
      throw DriverError("backend.sim.dac_bits = " + std::to_string(cfg.sim.dac_bits) +
                        ": must be 16, the protocol's D/A code (0 ... 65535, docs/can-protocol.md)");
    if (cfg.sim.dac_min_v != cfg.can.dac_min_v)
      throw DriverError("backend.sim.dac_min_v = " + pihyst::text::number_text(cfg.sim.dac_min_v) + " differs from backend.can.dac_min_v = " +
                        pihyst::text::number_text(cfg.can.dac_min_v) + ": the plant's D/A range must be the one the codes span");
    if (cfg.sim.dac_max_v != cfg.can.dac_max_v)
      throw DriverError("backend.sim.dac_max_v = " + pihyst::text::number_text(cfg.sim.dac_max_v) + " differs from backend.can.dac_max_v = " +
                        pihyst::text::number_text(cfg.can.dac_max_v) + ": the plant's D/A range must be the one the codes span");
    // Default watchdog: 3 set-point periods, but never below 20 ms (scheduling jitter of a
    // non-real-time host must not look like a dead one).
    const double period_s = 1.0 / cfg.loop.rate_hz;
    if (watchdog_ms < 0) watchdog_ms = std::max(3.0 * period_s * 1e3, 20.0);
    const auto watchdog_ns = static_cast<std::int64_t>(watchdog_ms * 1e6);

    struct sigaction sa {};
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0;  // no SA_RESTART: poll() returns EINTR
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
    signal(SIGPIPE, SIG_IGN);

    Device dev(cfg.sim, ids, cfg.can.fd, oversample, period_s, cfg.can.dac_min_v, cfg.can.dac_max_v, watchdog_ns);
    if (t.kind == pihyst::can::TransportKind::can) {
      const std::uint32_t sp_id[1] = {ids.id(can::FrameKind::setpoint)};
      sock = pihyst::can::open_can_raw(t.name, cfg.can.fd, sp_id, 1, false);
    } else {
      unix_path = t.name;
      lsock = pihyst::can::listen_unix_seqpacket(unix_path);
    }
    std::cerr << "ffcan-sim: serving the simulated plant on " << listen << " (id base 0x" << std::hex
              << cfg.can.id_base << std::dec << (cfg.can.fd ? ", CAN FD" : ", classic CAN") << ", " << cfg.loop.rate_hz
              << " Hz, seed " << cfg.sim.seed << ", fault " << pihyst::runtime::fault_kind_name(cfg.sim.fault.kind)
              << ", watchdog " << (watchdog_ns > 0 ? pihyst::text::number_text(watchdog_ms) + " ms" : std::string("off")) << ")"
              << std::endl;

    const auto hb_ns = static_cast<std::int64_t>(heartbeat_ms * 1e6);
    std::int64_t next_hb = mono_ns();
    bool served = false;
    if (sock >= 0) {
      dev.start_session(sock);
      ++dev.stats.connections;
    }
    while (!g_stop) {
      const std::int64_t now = mono_ns();
      if (sock >= 0 && now >= next_hb) {
        dev.heartbeat();
        next_hb = now + hb_ns;
      }
      pollfd p{sock >= 0 ? sock : lsock, POLLIN, 0};
      std::int64_t wake = next_hb;
      const std::int64_t wd = dev.watchdog_deadline();
      if (sock >= 0 && wd >= 0 && wd < wake) wake = wd;
      // rounded up, so that the watchdog is checked after its deadline, not spun on
      const int wait_ms = sock >= 0 ? static_cast<int>(std::max<std::int64_t>(0, (wake - now + 999999) / 1000000)) : 100;
      const int r = ::poll(&p, 1, wait_ms);
      if (r < 0) {
        if (errno == EINTR) continue;
        throw DriverError(std::string("poll failed: ") + std::strerror(errno));
      }
      if (r == 0) {  // nothing pending: every set-point that came has been applied
        if (sock >= 0) dev.check_watchdog(mono_ns());
        continue;
      }
      if (sock < 0) {  // a host connects
        if (served && !keep_listening) break;
        sock = ::accept4(lsock, nullptr, nullptr, SOCK_CLOEXEC);
        if (sock < 0) continue;
        ++dev.stats.connections;
        dev.reset_link();
        dev.start_session(sock);
        dev.heartbeat();
        next_hb = mono_ns() + hb_ns;
        continue;
      }
      unsigned char rec[pihyst::can::kCanFdRecordSize + 8];
      const ssize_t n = ::recv(sock, rec, sizeof rec, MSG_DONTWAIT);
      bool gone = false;
      std::string why;
      if (n < 0) {
        if (errno == EAGAIN || errno == EINTR) continue;
        why = std::string("recv failed: ") + std::strerror(errno);
        gone = true;
      } else if (n == 0) {
        gone = true;  // SOCK_SEQPACKET: the host closed
        why = "the host closed the connection";
      } else if (!dev.on_record(rec, static_cast<std::size_t>(n))) {
        gone = true;
        why = dev.link_error();
      } else {
        // Checked once the queue is empty, so that set-points queued while this process
        // was not scheduled are applied first, and so that a stream of other frames does
        // not hide a host that sends no set-points.
        pollfd more{sock, POLLIN, 0};
        if (::poll(&more, 1, 0) == 0) dev.check_watchdog(mono_ns());
      }
      if (gone) {
        dev.end_session(lsock < 0 ? "link lost" : "host disconnected");
        if (lsock < 0) throw DriverError(why);
        ::close(sock);
        sock = -1;
        served = true;
        std::cerr << "ffcan-sim: host disconnected (" << why << ")" << std::endl;
        if (!keep_listening) break;
      }
    }
    if (sock >= 0) dev.end_session("stopping");
    const Stats& s = dev.stats;
    std::cerr << "ffcan-sim: " << s.setpoints << " set-points (" << s.setpoint_gaps << " missing, "
              << s.setpoint_duplicates << " duplicate, " << s.setpoint_stale << " stale skipped), " << s.disable_frames
              << " disable frames, " << s.samples_sent << " samples sent, " << s.samples_dropped << " dropped, "
              << s.heartbeats << " heartbeats, " << s.faults << " faults, " << s.malformed << " malformed frames, "
              << s.frames_dropped << " frames dropped (send queue full)" << (g_stop ? ", stopped by signal" : "")
              << std::endl;
  } catch (const std::exception& e) {
    std::cerr << "ffcan-sim: " << e.what() << std::endl;
    if (!unix_path.empty()) ::unlink(unix_path.c_str());
    return 2;
  }
  if (sock >= 0) ::close(sock);
  if (lsock >= 0) ::close(lsock);
  if (!unix_path.empty()) ::unlink(unix_path.c_str());
  return 0;
}
