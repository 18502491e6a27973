#pragma once
// The SocketCAN backend (docs/can-protocol.md): an IoDriver that drives a DAQ/amplifier
// and interferometer front-end over CAN (can:IFNAME) or over a unix:PATH stand-in
// (AF_UNIX SOCK_SEQPACKET carrying struct can_frame / canfd_frame records, e.g. served
// by ffcan-sim), or over any file descriptor that carries such records (tests).
//
// configure() opens the transport (not real-time; throws DriverError, also where the
// kernel has no AF_CAN). read(), write() and disable_output() are real-time: noexcept,
// no allocation, no lock, no logging, non-blocking (MSG_DONTWAIT; read() waits at most
// timeout_s in ppoll for a fresh sample).
//
// read() drains every pending frame (at most kMaxDrain), keeps the newest valid sample
// and counts the rest: sequence gaps, duplicates, stale samples, malformed frames.
// Faults latch until activate(): a device fault frame or faulted state, a sample with
// the device-fault bit, bus-off / controller-problem / TX-timeout error frames, the
// peer closing (recv 0, EPIPE, ECONNRESET), a socket error, and a heartbeat time-out
// make read() and write() return IoStatus::error. No sample this period is no_data
// (the loop's sensor time-out decides when that becomes a fault). A D/A echo that
// differs from the code of the set-point it names is reported by the next write() as
// readback_mismatch (a stuck D/A). write() sends one set-point per call; EAGAIN on send
// is counted and returned as error, never waited for; a non-finite command is an error
// (nothing sent). A sample with output_disabled or a heartbeat in state output_disabled
// while the last set-point sent was an enable one latches output_disabled_unexpected;
// the device-fault bit counts on every record, also a duplicate or stale one.
// disable_output() latches the disable: a frame the full queue refuses is retried (one
// non-blocking send) by every later read(), write() and disable_output() until it goes
// out, also while a fault is latched and across activate(); after it write() sends no
// enable set-point until activate() (the device keeps its output disabled anyway).
#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "pihyst/can/can_protocol.hpp"
#include "pihyst/driver/config_error.hpp"
#include "pihyst/driver/driver.hpp"
#include "pihyst/driver/stop_token.hpp"

namespace pihyst::can {

struct CanDriverConfig {
  std::string transport = "unix:/tmp/pihyst-can.sock";  // "can:IFNAME" or "unix:PATH"
  bool fd = false;                    // accept CAN FD sample frames (several samples a frame)
  std::uint32_t id_base = 0x100;      // 11-bit, <= 0x7FC
  double timeout_s = 0.0;             // read(): wait up to this long for a fresh sample (< period / 2)
  double heartbeat_timeout_s = 0.5;   // no heartbeat for this long: fault; 0: not checked
  double connect_timeout_s = 2.0;     // unix:PATH: keep retrying connect() this long
  double dac_min_v = 0.0;             // the device's D/A range: code 0 ... 65535
  double dac_max_v = 10.0;
  // Throws ConfigError (config_error.hpp) naming the field ("backend.can.*") and the value.
  void validate() const;
};

enum class CanFault : std::uint8_t {
  none,
  peer_closed,        // recv 0 / EPIPE / ECONNRESET
  socket_error,       // any other socket error
  device_fault,       // fault frame, faulted heartbeat, or a sample with the fault bit
  bus_off,            // error frame CAN_ERR_BUSOFF
  controller,         // error frame CAN_ERR_CRTL
  tx_timeout,         // error frame CAN_ERR_TX_TIMEOUT
  heartbeat_timeout,  // no heartbeat within heartbeat_timeout_s
  output_disabled_unexpected,  // the device disabled its output while the host commands it enabled
};
const char* can_fault_name(CanFault f) noexcept;

// Written by the real-time thread only; read them after the loop stopped.
struct CanCounters {
  std::uint64_t frames_rx = 0;            // records received
  std::uint64_t samples_accepted = 0;     // sample records taken (in order or after a gap)
  std::uint64_t samples_used = 0;         // returned by read() (the newest of each read)
  std::uint64_t superseded = 0;           // accepted but replaced by a newer one in the same read
  std::uint64_t bursts = 0;               // reads that found more than one new sample
  std::uint64_t seq_gaps = 0;             // gap events
  std::uint64_t samples_lost = 0;         // samples missing in those gaps
  std::uint64_t duplicates = 0;           // refused: same seq as the newest
  std::uint64_t stale = 0;                // refused: seq behind the newest, or an older timestamp
  std::uint64_t malformed = 0;            // refused by the codec (see by_status) or bad record size
  std::uint64_t bad_record_size = 0;
  std::array<std::uint64_t, 11> by_status{};  // indexed by can::DecodeStatus
  std::uint64_t unexpected = 0;           // valid frames the host does not expect (a set-point)
  std::uint64_t heartbeats = 0;
  std::uint64_t fault_frames = 0;
  std::uint64_t error_frames = 0;         // SocketCAN error frames (all classes)
  std::uint64_t no_data_reads = 0;
  std::uint64_t readback_mismatches = 0;
  std::uint64_t lagging_samples = 0;      // used, but answering a set-point before the last one sent
  std::uint64_t setpoints_sent = 0;
  std::uint64_t tx_eagain = 0;            // send would block: counted, reported as error
  std::uint64_t disable_retries = 0;      // later tries of a disable frame the full queue refused
  std::uint64_t nonfinite_commands = 0;   // write() refused a NaN / infinite command
  std::uint64_t tx_errors = 0;
  std::uint64_t drain_limited = 0;        // reads that stopped at kMaxDrain frames
};

// The counters a run reports (ffctl's summary "driver"), by name.
std::vector<std::pair<std::string, std::uint64_t>> can_counter_list(const CanCounters& c);

class CanDriver final : public driver::IoDriver {
 public:
  static constexpr int kMaxDrain = 256;

  // Opens cfg.transport in configure(). Throws DriverError on an invalid cfg.
  // `stop` (optional, outliving the driver) ends configure()'s connect retries with
  // driver::StopRequested once requested.
  explicit CanDriver(CanDriverConfig cfg, const driver::StopToken* stop = nullptr);
  // Uses an open descriptor that carries can_frame / canfd_frame records (takes
  // ownership; cfg.transport is not used).
  CanDriver(int fd, CanDriverConfig cfg);
  ~CanDriver() override;
  CanDriver(const CanDriver&) = delete;
  CanDriver& operator=(const CanDriver&) = delete;

  void configure(double period_s) override;
  void activate() override;
  void deactivate() override;

  [[nodiscard]] driver::IoStatus read(std::int64_t now_ns, driver::Reading& out) noexcept override;
  [[nodiscard]] driver::IoStatus write(const driver::Command& cmd) noexcept override;
  [[nodiscard]] driver::IoStatus disable_output() noexcept override;  // sends the disable frame
  driver::OutputRange output_range() const noexcept override { return {cfg_.dac_min_v, cfg_.dac_max_v}; }
  const char* name() const noexcept override { return "can"; }

  const CanDriverConfig& config() const noexcept { return cfg_; }
  const CanCounters& counters() const noexcept { return c_; }
  CanFault fault() const noexcept { return fault_; }
  can::DeviceFault device_fault() const noexcept { return device_fault_; }
  int fd() const noexcept { return fd_; }
  std::uint8_t next_setpoint_seq() const noexcept { return tx_seq_; }

 private:
  void latch(CanFault f) noexcept {
    if (fault_ == CanFault::none) fault_ = f;
  }
  void drain(std::int64_t rt_to_mono_ns) noexcept;
  void handle(const can::Frame& f, std::int64_t t_ns, std::int64_t raw_ns) noexcept;
  driver::IoStatus send(const can::Frame& f) noexcept;
  bool flush_disable() noexcept;  // true: no disable frame is waiting

  CanDriverConfig cfg_;
  can::IdMap ids_;
  int fd_ = -1;
  bool own_transport_ = true;  // open it in configure()
  const driver::StopToken* stop_ = nullptr;
  bool configured_ = false;
  bool active_ = false;
  std::int64_t timeout_ns_ = 0;
  std::int64_t hb_timeout_ns_ = 0;
  CanFault fault_ = CanFault::none;
  can::DeviceFault device_fault_ = can::DeviceFault::none;
  can::SequenceTracker rx_seq_;
  std::uint8_t tx_seq_ = 0;
  std::array<std::uint16_t, 256> sent_code_{};
  std::array<bool, 256> sent_valid_{};
  bool have_pending_ = false;
  can::SampleRecord pending_{};
  std::int64_t pending_t_ns_ = 0;
  std::int64_t newest_raw_ns_ = 0;  // kernel receive stamp (CLOCK_REALTIME) of the newest sample
  int fresh_this_read_ = 0;
  bool mismatch_pending_ = false;
  bool disable_pending_ = false;    // a disable frame was requested and has not gone out yet
  bool output_off_ = false;         // disable_output() since activate(): no enable set-points
  bool last_sent_enable_ = false;   // the last set-point sent had the enable bit
  std::int64_t last_heartbeat_ns_ = 0;
  CanCounters c_;
};

}  // namespace pihyst::can
