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
#include <memory>
#include <string>
#include <utility>
#include <vector>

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

// What one node serves: its axis's plant and CAN settings, and where they came from.
struct NodeSpec {
  std::string name;  // the axis ("" for a one-axis file)
  pihyst::runtime::SimPlantConfig sim;
  pihyst::can::CanDriverConfig can;
  std::string listen;         // its transport
  std::string id_base_from;   // where its id_base came from (for a refusal)
  std::string sim_prefix;     // its plant's keys ("backend.sim." or "axis[i].backend.sim.")
};

// One served node: its device (plant and protocol) and its socket(s).
struct Node {
  std::string name;
  std::unique_ptr<Device> dev;
  int lsock = -1, sock = -1;
  std::string unix_path;
  std::int64_t next_hb = 0;
  bool served = false;  // a host came and went
  bool done = false;    // no more hosts for this node
  Node() = default;
  Node(const Node&) = delete;
  Node& operator=(const Node&) = delete;
  // moved (the vector grows): the sockets and the path go with it
  Node(Node&& o) noexcept
      : name(std::move(o.name)), dev(std::move(o.dev)), lsock(std::exchange(o.lsock, -1)), sock(std::exchange(o.sock, -1)),
        unix_path(std::exchange(o.unix_path, {})), next_hb(o.next_hb), served(o.served), done(o.done) {}
  Node& operator=(Node&&) = delete;
  ~Node() {
    if (sock >= 0) ::close(sock);
    if (lsock >= 0) ::close(lsock);
    if (!unix_path.empty()) ::unlink(unix_path.c_str());
  }
  std::string label() const { return name.empty() ? std::string() : "axis " + name + ": "; }
};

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

  std::vector<Node> nodes;
  try {
    pihyst::ffctl::FfctlConfig cfg = config_path.empty() ? pihyst::ffctl::embedded_default_config()
                                                           : pihyst::ffctl::load_ffctl_config(config_path);
    if (config_path.empty()) cfg.loop.rate_hz = 1000.0;
    if (rate_hz > 0) cfg.loop.rate_hz = rate_hz;
    // One node per axis of an [[axis]] file (each its own plant, transport and identifiers:
    // [axis.backend.sim], [axis.backend.can]); else the file's one node.
    const bool many = cfg.axes.size() > 1;
    std::vector<NodeSpec> specs;
    if (many) {
      for (const char* opt : {"--listen", "--id-base", "--seed", "--fault", "--fault-start", "--fault-duration"})
        if (app.count(opt) > 0)
          throw DriverError(std::string(opt) + ": " + config_path + " has " + std::to_string(cfg.axes.size()) +
                            " [[axis]] tables, a node each with its own (axis[i].backend.can.transport and id_base, "
                            "axis[i].backend.sim.seed and fault)");
      if (!cfg.sim_coupling.empty())
        throw DriverError("backend.sim.coupling in " + config_path +
                          ": ffcan-sim serves each axis as a node of its own, with its own plant (uncoupled); the "
                          "coupled stage runs in ffctl with backend.kind = \"sim\"");
      for (std::size_t i = 0; i < cfg.axes.size(); ++i) {
        NodeSpec n{cfg.axes[i].name, cfg.axes[i].sim, cfg.axes[i].can, cfg.axes[i].can.transport,
                   "axis[" + std::to_string(i) + "].backend.can.id_base in " + config_path,
                   "axis[" + std::to_string(i) + "].backend.sim."};
        if (fd_flag) n.can.fd = true;
        specs.push_back(std::move(n));
      }
    } else {
      NodeSpec n{"", cfg.sim, cfg.can, listen.empty() ? cfg.can.transport : listen,
                 config_path.empty() ? "the default" : "backend.can.id_base in " + config_path, "backend.sim."};
      if (fd_flag) n.can.fd = true;
      if (id_base != -1) {
        if (id_base < 0 || id_base > static_cast<long long>(can::kMaxIdBase)) {
          std::ostringstream m;
          m << "--id-base " << id_base << " (0x" << std::hex << std::uppercase << id_base
            << "): must be in 0 ... 0x7FC, so that base + 3 stays an 11-bit standard identifier (<= 0x7FF)";
          throw DriverError(m.str());
        }
        n.can.id_base = static_cast<std::uint32_t>(id_base);
        n.id_base_from = "--id-base";
      }
      if (seed >= 0) n.sim.seed = static_cast<std::uint64_t>(seed);
      if (!fault_kind.empty()) {
        bool found = false;
        using pihyst::runtime::FaultKind;
        for (FaultKind k : {FaultKind::none, FaultKind::sensor_dropout, FaultKind::nan_reading, FaultKind::stuck_dac,
                            FaultKind::late_samples, FaultKind::driver_error})
          if (fault_kind == pihyst::runtime::fault_kind_name(k)) {
            n.sim.fault.kind = k;
            found = true;
          }
        if (!found)
          throw DriverError("--fault " + fault_kind +
                            ": unknown fault kind (sensor_dropout, nan_reading, stuck_dac, late_samples, driver_error)");
      }
      if (fault_start >= 0) n.sim.fault.start_s = fault_start;
      if (fault_duration >= 0) n.sim.fault.duration_s = fault_duration;
      specs.push_back(std::move(n));
    }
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

    for (NodeSpec& sp : specs) {
      if (oversample > 1 && !sp.can.fd) throw DriverError("--oversample " + std::to_string(oversample) + " needs --fd");
      const pihyst::can::TransportSpec t = pihyst::can::parse_transport(sp.listen, many ? "transport" : "--listen");
      const can::IdMap ids(sp.can.id_base);
      if (!ids.valid()) {
        std::ostringstream m;
        m << "id_base 0x" << std::hex << std::uppercase << sp.can.id_base << " (from " << sp.id_base_from
          << "): must be at most 0x7FC, so that base + 3 stays an 11-bit standard identifier (<= 0x7FF)";
        throw DriverError(m.str());
      }
      // The plant's D/A is what the protocol's code drives: 16 bits over [backend.can]'s range.
      using pihyst::text::number_text;
      const std::string& ps = sp.sim_prefix;
      const std::string cs = many ? ps.substr(0, ps.size() - 4) + "can." : std::string("backend.can.");
      if (sp.sim.dac_bits != 16)
        throw DriverError(ps + "dac_bits = " + std::to_string(sp.sim.dac_bits) +
                          ": must be 16, the protocol's D/A code (0 ... 65535, docs/can-protocol.md)");
      if (sp.sim.dac_min_v != sp.can.dac_min_v)
        throw DriverError(ps + "dac_min_v = " + number_text(sp.sim.dac_min_v) + " differs from " + cs + "dac_min_v = " +
                          number_text(sp.can.dac_min_v) + ": the plant's D/A range must be the one the codes span");
      if (sp.sim.dac_max_v != sp.can.dac_max_v)
        throw DriverError(ps + "dac_max_v = " + number_text(sp.sim.dac_max_v) + " differs from " + cs + "dac_max_v = " +
                          number_text(sp.can.dac_max_v) + ": the plant's D/A range must be the one the codes span");
      Node& n = nodes.emplace_back();  // owned at once: a later failure closes (and unlinks) what was made
      n.name = sp.name;
      n.dev = std::make_unique<Device>(sp.sim, ids, sp.can.fd, oversample, period_s, sp.can.dac_min_v, sp.can.dac_max_v,
                                       watchdog_ns);
      if (t.kind == pihyst::can::TransportKind::can) {
        const std::uint32_t sp_id[1] = {ids.id(can::FrameKind::setpoint)};
        n.sock = pihyst::can::open_can_raw(t.name, sp.can.fd, sp_id, 1, false);
      } else {
        n.lsock = pihyst::can::listen_unix_seqpacket(t.name);
        n.unix_path = t.name;  // ours to unlink at exit
      }
      std::cerr << "ffcan-sim: serving the simulated plant" << (many ? " of axis " + sp.name : std::string()) << " on "
                << sp.listen << " (id base 0x" << std::hex << sp.can.id_base << std::dec
                << (sp.can.fd ? ", CAN FD" : ", classic CAN") << ", " << cfg.loop.rate_hz << " Hz, seed " << sp.sim.seed
                << ", fault " << pihyst::runtime::fault_kind_name(sp.sim.fault.kind) << ", watchdog "
                << (watchdog_ns > 0 ? number_text(watchdog_ms) + " ms" : std::string("off")) << ")" << std::endl;
    }

    const auto hb_ns = static_cast<std::int64_t>(heartbeat_ms * 1e6);
    for (Node& n : nodes) {
      n.next_hb = mono_ns();
      if (n.sock >= 0) {
        n.dev->start_session(n.sock);
        ++n.dev->stats.connections;
      }
    }
    // Serves every node until a signal, or until each node's host has gone (unless
    // --keep-listening). A node's frames are handled one record per wake-up, in turn.
    std::vector<pollfd> fds;
    std::vector<std::size_t> of;  // fds[k] is node of[k]'s
    while (!g_stop) {
      const std::int64_t now = mono_ns();
      fds.clear();
      of.clear();
      std::int64_t wake = now + 100000000;  // listening only: look again in 100 ms
      for (std::size_t i = 0; i < nodes.size(); ++i) {
        Node& n = nodes[i];
        if (n.done) continue;
        if (n.sock >= 0) {
          if (now >= n.next_hb) {
            n.dev->heartbeat();
            n.next_hb = now + hb_ns;
          }
          wake = std::min(wake, n.next_hb);
          const std::int64_t wd = n.dev->watchdog_deadline();
          if (wd >= 0) wake = std::min(wake, wd);
        }
        fds.push_back(pollfd{n.sock >= 0 ? n.sock : n.lsock, POLLIN, 0});
        of.push_back(i);
      }
      if (fds.empty()) break;  // every node's host has gone
      // rounded up, so that the watchdog is checked after its deadline, not spun on
      const int wait_ms = static_cast<int>(std::max<std::int64_t>(0, (wake - now + 999999) / 1000000));
      const int r = ::poll(fds.data(), fds.size(), wait_ms);
      if (r < 0) {
        if (errno == EINTR) continue;
        throw DriverError(std::string("poll failed: ") + std::strerror(errno));
      }
      if (r == 0) {  // nothing pending: every set-point that came has been applied
        for (Node& n : nodes)
          if (n.sock >= 0 && !n.done) n.dev->check_watchdog(mono_ns());
        continue;
      }
      for (std::size_t k = 0; k < fds.size(); ++k) {
        if (!fds[k].revents) continue;
        Node& n = nodes[of[k]];
        if (n.sock < 0) {  // a host connects
          if (n.served && !keep_listening) {
            n.done = true;
            continue;
          }
          n.sock = ::accept4(n.lsock, nullptr, nullptr, SOCK_CLOEXEC);
          if (n.sock < 0) continue;
          ++n.dev->stats.connections;
          n.dev->reset_link();
          n.dev->start_session(n.sock);
          n.dev->heartbeat();
          n.next_hb = mono_ns() + hb_ns;
          continue;
        }
        unsigned char rec[pihyst::can::kCanFdRecordSize + 8];
        const ssize_t got = ::recv(n.sock, rec, sizeof rec, MSG_DONTWAIT);
        bool gone = false;
        std::string why;
        if (got < 0) {
          if (errno == EAGAIN || errno == EINTR) continue;
          why = std::string("recv failed: ") + std::strerror(errno);
          gone = true;
        } else if (got == 0) {
          gone = true;  // SOCK_SEQPACKET: the host closed
          why = "the host closed the connection";
        } else if (!n.dev->on_record(rec, static_cast<std::size_t>(got))) {
          gone = true;
          why = n.dev->link_error();
        } else {
          // Checked once the queue is empty, so that set-points queued while this process
          // was not scheduled are applied first, and so that a stream of other frames does
          // not hide a host that sends no set-points.
          pollfd more{n.sock, POLLIN, 0};
          if (::poll(&more, 1, 0) == 0) n.dev->check_watchdog(mono_ns());
        }
        if (gone) {
          n.dev->end_session(n.lsock < 0 ? "link lost" : "host disconnected");
          if (n.lsock < 0) throw DriverError(n.label() + why);
          ::close(n.sock);
          n.sock = -1;
          n.served = true;
          std::cerr << "ffcan-sim: " << n.label() << "host disconnected (" << why << ")" << std::endl;
          if (!keep_listening) n.done = true;
        }
      }
    }
    for (Node& n : nodes) {
      if (n.sock >= 0) n.dev->end_session("stopping");
      const Stats& s = n.dev->stats;
      std::cerr << "ffcan-sim: " << n.label() << s.setpoints << " set-points (" << s.setpoint_gaps << " missing, "
                << s.setpoint_duplicates << " duplicate, " << s.setpoint_stale << " stale skipped), " << s.disable_frames
                << " disable frames, " << s.samples_sent << " samples sent, " << s.samples_dropped << " dropped, "
                << s.heartbeats << " heartbeats, " << s.faults << " faults, " << s.malformed << " malformed frames, "
                << s.frames_dropped << " frames dropped (send queue full)" << (g_stop ? ", stopped by signal" : "")
                << std::endl;
    }
  } catch (const std::exception& e) {
    std::cerr << "ffcan-sim: " << e.what() << std::endl;
    return 2;  // each node's destructor closes its sockets and unlinks its path
  }
  return 0;
}
