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
// It exits cleanly on SIGINT/SIGTERM, or when the host closes the connection (unless
// --keep-listening).
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "pihyst/runtime/can_protocol.hpp"
#include "pihyst/runtime/can_socket.hpp"
#include "pihyst/runtime/ffctl_config.hpp"
#include "pihyst/runtime/sim_plant.hpp"

namespace can = pihyst::runtime::can;
using pihyst::runtime::Command;
using pihyst::runtime::DriverError;
using pihyst::runtime::IoStatus;
using pihyst::runtime::Reading;

namespace {

volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

std::int64_t mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

struct Stats {
  std::uint64_t setpoints = 0, setpoint_gaps = 0, malformed = 0, samples_sent = 0, samples_dropped = 0,
                frames_sent = 0, heartbeats = 0, faults = 0, connections = 0;
};

class Device {
 public:
  Device(pihyst::runtime::SimPlantConfig plant_cfg, can::IdMap ids, bool fd, int oversample, double period_s,
         double dac_min_v, double dac_max_v)
      : plant_(std::move(plant_cfg)), ids_(ids), fd_(fd), oversample_(oversample), dac_min_(dac_min_v), dac_max_(dac_max_v) {
    plant_.configure(period_s / oversample);
    t0_ = mono_ns();
  }

  void start_session(int sock) {
    sock_ = sock;
    plant_.activate();
    state_ = can::DeviceState::idle;
    fault_sent_ = false;
    applied_ = false;
    disabled_ = false;
    sp_seq_.reset();
    produce(0, false);  // the plant's first period, before any set-point
  }

  // false: the peer is gone
  bool on_record(const unsigned char* rec, std::size_t n) {
    can::Frame f;
    if (!pihyst::runtime::frame_from_record(rec, n, true, f)) {
      ++stats.malformed;
      return true;
    }
    const can::Message m = can::decode(f, ids_, fd_);
    if (m.status != can::DecodeStatus::ok || m.kind != can::FrameKind::setpoint) {
      ++stats.malformed;
      return true;
    }
    ++stats.setpoints;
    const can::SeqCheck sc = sp_seq_.check(m.setpoint.seq);
    if (sc.status == can::SeqStatus::gap) stats.setpoint_gaps += sc.missing;
    sp_seq_.accept(m.setpoint.seq);
    if (state_ == can::DeviceState::faulted) return ok_;
    if (!m.setpoint.enable) {
      (void)plant_.disable_output();
      disabled_ = true;
      state_ = can::DeviceState::output_disabled;
    } else {
      const IoStatus ws =
          plant_.write(Command{mono_ns(), can::dac_volts(m.setpoint.dac_code, dac_min_, dac_max_)});
      if (ws == IoStatus::error) return fault(can::DeviceFault::plant_error, 1);
      if (!disabled_) state_ = can::DeviceState::running;
    }
    applied_ = true;
    last_sp_seq_ = m.setpoint.seq;
    produce(m.setpoint.seq, true);
    return ok_;
  }

  bool heartbeat() {
    can::Frame f;
    const can::Heartbeat hb{state_, state_ == can::DeviceState::faulted ? fault_code_ : std::uint8_t{0}, uptime_ms()};
    if (can::encode(ids_, hb, f)) send(f);
    ++stats.heartbeats;
    return ok_;
  }

  Stats stats;

 private:
  std::uint32_t uptime_ms() const { return static_cast<std::uint32_t>((mono_ns() - t0_) / 1000000); }

  bool fault(can::DeviceFault code, std::uint16_t detail) {
    if (!fault_sent_) {
      can::Frame f;
      if (can::encode(ids_, can::FaultReport{code, detail, uptime_ms()}, f)) send(f);
      fault_sent_ = true;
      ++stats.faults;
    }
    state_ = can::DeviceState::faulted;
    fault_code_ = static_cast<std::uint8_t>(code);
    return ok_;
  }

  // Advances the plant oversample_ periods and sends what the sensor saw.
  void produce(std::uint8_t sp_seq, bool applied) {
    can::SampleRecord recs[can::kMaxSamplesPerFrame];
    int n = 0;
    for (int k = 0; k < oversample_; ++k) {
      Reading r;
      const IoStatus rs = plant_.read(mono_ns(), r);
      if (rs == IoStatus::error) {
        (void)fault(can::DeviceFault::plant_error, 2);
        return;
      }
      const std::uint8_t seq = sample_seq_++;
      if (rs == IoStatus::no_data) {  // sensor dropout: this sample is lost (the host sees a gap)
        ++stats.samples_dropped;
        if (n > 0) flush(recs, n);
        n = 0;
        continue;
      }
      can::SampleRecord& rec = recs[n++];
      rec.seq = seq;
      rec.setpoint_seq = applied ? sp_seq : 0;
      rec.dac_code = can::dac_code_for(plant_.dac_voltage(), dac_min_, dac_max_);
      rec.status = applied ? can::sample_setpoint_applied : 0;
      if (!plant_.amplifier_enabled()) rec.status |= can::sample_output_disabled;
      if (r.flags & pihyst::runtime::reading_saturated) rec.status |= can::sample_saturated;
      if (!std::isfinite(r.position_um)) {
        rec.status |= can::sample_sensor_invalid;
        rec.position_nm = can::kPositionInvalid;
      } else if (!can::position_nm_for(r.position_um, rec.position_nm)) {
        rec.status |= can::sample_saturated;
        rec.position_nm = r.position_um > 0 ? can::kPositionMaxNm : can::kPositionMinNm;
      }
    }
    if (n > 0) flush(recs, n);
  }

  void flush(const can::SampleRecord* recs, int n) {
    // FD: as many records a frame as the FD lengths allow; classic: one a frame
    int i = 0;
    while (i < n) {
      int take = fd_ ? n - i : 1;
      while (take > 1 && !can::valid_fd_length(static_cast<std::size_t>(take) * can::kSampleRecordLen)) --take;
      can::Frame f;
      if (can::encode(ids_, recs + i, static_cast<std::size_t>(take), fd_, f)) {
        send(f);
        stats.samples_sent += static_cast<std::uint64_t>(take);
      }
      i += take;
    }
  }

  void send(const can::Frame& f) {
    if (!ok_) return;
    unsigned char rec[pihyst::runtime::kCanFdRecordSize];
    const std::size_t n = pihyst::runtime::record_from_frame(f, rec);
    for (;;) {
      const ssize_t w = ::send(sock_, rec, n, MSG_NOSIGNAL);
      if (w == static_cast<ssize_t>(n)) {
        ++stats.frames_sent;
        return;
      }
      if (w < 0 && errno == EINTR && !g_stop) continue;
      ok_ = false;  // EPIPE / ECONNRESET: the host is gone
      return;
    }
  }

 public:
  bool ok_ = true;
  void reset_link() { ok_ = true; }

 private:
  pihyst::runtime::SimPlant plant_;
  can::IdMap ids_;
  bool fd_;
  int oversample_;
  double dac_min_, dac_max_;
  std::int64_t t0_ = 0;
  int sock_ = -1;
  can::DeviceState state_ = can::DeviceState::booting;
  std::uint8_t fault_code_ = 0;
  bool fault_sent_ = false, applied_ = false, disabled_ = false;
  std::uint8_t sample_seq_ = 0, last_sp_seq_ = 0;
  can::SequenceTracker sp_seq_;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ffcan-sim: the simulated piezo plant behind the pihyst CAN protocol (docs/can-protocol.md)"};
  std::string config_path, listen, fault_kind;
  bool fd_flag = false, keep_listening = false;
  long long id_base = -1, seed = -1;
  double rate_hz = 0, heartbeat_ms = 100, fault_start = -1, fault_duration = -1;
  int oversample = 1;
  app.add_option("--config", config_path,
                 "an ffctl configuration: [backend.sim] is the plant, [backend.can] the transport/id_base/fd, "
                 "loop.rate_hz the period (default: the embedded configs/sim.toml plant at 1 kHz on "
                 "unix:/tmp/pihyst-can.sock)");
  app.add_option("--listen", listen, "unix:PATH (AF_UNIX SOCK_SEQPACKET) or can:IFNAME (SocketCAN)");
  app.add_flag("--fd", fd_flag, "send CAN FD sample frames");
  app.add_option("--id-base", id_base, "identifier base (0..0x7FC)")->check(CLI::Range(0LL, 0x7FCLL));
  app.add_option("--rate-hz", rate_hz, "set-point rate the plant period is matched to")->check(CLI::Range(1.0, 100000.0));
  app.add_option("--seed", seed, "plant noise seed")->check(CLI::Range(0LL, 1LL << 62));
  app.add_option("--heartbeat-ms", heartbeat_ms, "heartbeat period, ms")->check(CLI::Range(1.0, 10000.0));
  app.add_option("--oversample", oversample, "FD: samples a set-point (plant periods of 1/(rate*N)): 1, 2, 3, 4, 6 or 8")
      ->check(CLI::IsMember({1, 2, 3, 4, 6, 8}));
  app.add_option("--fault", fault_kind, "inject a plant fault: sensor_dropout, nan_reading, stuck_dac, late_samples, "
                                        "driver_error");
  app.add_option("--fault-start", fault_start, "fault start, s of plant time")->check(CLI::Range(0.0, 1e7));
  app.add_option("--fault-duration", fault_duration, "fault duration, s (0: until the end)")->check(CLI::Range(0.0, 1e7));
  app.add_flag("--keep-listening", keep_listening, "unix: accept the next host after one disconnects");
  CLI11_PARSE(app, argc, argv);

  int lsock = -1, sock = -1;
  std::string unix_path;
  try {
    pihyst::runtime::FfctlConfig cfg = config_path.empty() ? pihyst::runtime::embedded_default_config()
                                                           : pihyst::runtime::load_ffctl_config(config_path);
    if (config_path.empty()) cfg.loop.rate_hz = 1000.0;
    if (listen.empty()) listen = cfg.can.transport;
    if (fd_flag) cfg.can.fd = true;
    if (id_base >= 0) cfg.can.id_base = static_cast<std::uint32_t>(id_base);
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
      if (!found) throw DriverError("--fault " + fault_kind + ": unknown fault kind");
    }
    if (fault_start >= 0) cfg.sim.fault.start_s = fault_start;
    if (fault_duration >= 0) cfg.sim.fault.duration_s = fault_duration;
    const pihyst::runtime::TransportSpec t = pihyst::runtime::parse_transport(listen, "--listen");
    const can::IdMap ids(cfg.can.id_base);
    if (!ids.valid()) throw DriverError("id_base must be at most 0x7FC");

    struct sigaction sa {};
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0;  // no SA_RESTART: poll() returns EINTR
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
    signal(SIGPIPE, SIG_IGN);

    Device dev(cfg.sim, ids, cfg.can.fd, oversample, 1.0 / cfg.loop.rate_hz, cfg.can.dac_min_v, cfg.can.dac_max_v);
    if (t.kind == pihyst::runtime::TransportKind::can) {
      const std::uint32_t sp_id[1] = {ids.id(can::FrameKind::setpoint)};
      sock = pihyst::runtime::open_can_raw(t.name, cfg.can.fd, sp_id, 1, false);
    } else {
      unix_path = t.name;
      lsock = pihyst::runtime::listen_unix_seqpacket(unix_path);
    }
    std::cerr << "ffcan-sim: serving the simulated plant on " << listen << " (id base 0x" << std::hex
              << cfg.can.id_base << std::dec << (cfg.can.fd ? ", CAN FD" : ", classic CAN") << ", " << cfg.loop.rate_hz
              << " Hz, seed " << cfg.sim.seed << ", fault " << pihyst::runtime::fault_kind_name(cfg.sim.fault.kind)
              << ")" << std::endl;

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
      const int wait_ms = sock >= 0 ? static_cast<int>(std::max<std::int64_t>(0, (next_hb - now) / 1000000)) : 100;
      const int r = ::poll(&p, 1, wait_ms);
      if (r < 0) {
        if (errno == EINTR) continue;
        throw DriverError(std::string("poll failed: ") + std::strerror(errno));
      }
      if (r == 0) continue;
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
      unsigned char rec[pihyst::runtime::kCanFdRecordSize + 8];
      const ssize_t n = ::recv(sock, rec, sizeof rec, MSG_DONTWAIT);
      bool gone = false;
      if (n < 0) {
        if (errno == EAGAIN || errno == EINTR) continue;
        gone = true;
      } else if (n == 0) {
        gone = true;  // SOCK_SEQPACKET: the host closed
      } else if (!dev.on_record(rec, static_cast<std::size_t>(n))) {
        gone = true;
      }
      if (gone) {
        if (lsock < 0) throw DriverError(std::string("recv failed: ") + std::strerror(errno));
        ::close(sock);
        sock = -1;
        served = true;
        std::cerr << "ffcan-sim: host disconnected" << std::endl;
        if (!keep_listening) break;
      }
    }
    const Stats& s = dev.stats;
    std::cerr << "ffcan-sim: " << s.setpoints << " set-points (" << s.setpoint_gaps << " missing), " << s.samples_sent
              << " samples sent, " << s.samples_dropped << " dropped, " << s.heartbeats << " heartbeats, " << s.faults
              << " faults, " << s.malformed << " malformed frames" << (g_stop ? ", stopped by signal" : "") << std::endl;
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
