#pragma once
// ffcan-sim's device: the simulated plant (SimPlant) behind the pihyst CAN protocol
// (docs/can-protocol.md) on one connected socket: set-points in, samples, heartbeats and
// fault frames out, the set-point watchdog, and the safe output (disabled) on a fault,
// the disable frame, a silent host or a host that disconnects.
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <iostream>
#include <string>

#include "pihyst/can/can_protocol.hpp"
#include "pihyst/can/can_socket.hpp"
#include "pihyst/runtime/sim_plant.hpp"

namespace pihyst::ffcan_sim {

namespace can = pihyst::can;
using pihyst::driver::Command;
using pihyst::driver::DriverError;
using pihyst::driver::IoStatus;
using pihyst::driver::Reading;

inline std::int64_t mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

struct Stats {
  std::uint64_t setpoints = 0, setpoint_gaps = 0, setpoint_duplicates = 0, setpoint_stale = 0, disable_frames = 0,
                malformed = 0, samples_sent = 0, samples_dropped = 0, frames_sent = 0, frames_dropped = 0,
                heartbeats = 0, faults = 0, connections = 0;
};

class Device {
 public:
  // watchdog_ns: no set-point for this long while running disables the output (0: off).
  Device(pihyst::runtime::SimPlantConfig plant_cfg, can::IdMap ids, bool fd, int oversample, double period_s,
         double dac_min_v, double dac_max_v, std::int64_t watchdog_ns)
      : plant_(std::move(plant_cfg)),
        ids_(ids),
        fd_(fd),
        oversample_(oversample),
        dac_min_(dac_min_v),
        dac_max_(dac_max_v),
        watchdog_ns_(watchdog_ns) {
    plant_.configure(period_s / oversample);
    t0_ = mono_ns();
  }

  void start_session(int sock) {
    sock_ = sock;
    plant_.activate();
    state_ = can::DeviceState::idle;
    fault_sent_ = false;
    disabled_ = false;
    link_error_.clear();
    sp_seq_.reset();
    produce(0, false);  // the plant's first period, before any set-point
  }

  // false: the peer is gone
  bool on_record(const unsigned char* rec, std::size_t n) {
    can::Frame f;
    if (!pihyst::can::frame_from_record(rec, n, true, f)) {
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
    const bool fresh = sc.status != can::SeqStatus::duplicate && sc.status != can::SeqStatus::stale;
    // A repeated or reordered set-point is an old command: applying it would step the
    // output back. The disable frame is taken whatever its counter (the safe direction).
    if (!fresh && m.setpoint.enable) {
      ++(sc.status == can::SeqStatus::duplicate ? stats.setpoint_duplicates : stats.setpoint_stale);
      return ok_;
    }
    if (sc.status == can::SeqStatus::gap) stats.setpoint_gaps += sc.missing;
    if (fresh) sp_seq_.accept(m.setpoint.seq);
    if (!m.setpoint.enable) {  // honoured in every state, faulted too
      ++stats.disable_frames;
      disable("disable frame");
      if (state_ != can::DeviceState::faulted) state_ = can::DeviceState::output_disabled;
    }
    if (state_ == can::DeviceState::faulted) return ok_;  // applies nothing more until restarted
    if (m.setpoint.enable) {
      last_setpoint_ns_ = mono_ns();
      const IoStatus ws =
          plant_.write(Command{mono_ns(), can::dac_volts(m.setpoint.dac_code, dac_min_, dac_max_)});
      if (ws == IoStatus::error) return fault(can::DeviceFault::plant_error, 1);
      if (!disabled_) state_ = can::DeviceState::running;
    }
    produce(m.setpoint.seq, true);
    return ok_;
  }

  // The set-point watchdog: only while running (output enabled, set-points applied);
  // a disabled or faulted output is already safe. The fault's detail is the silence in ms.
  void check_watchdog(std::int64_t now) {
    if (watchdog_ns_ <= 0 || state_ != can::DeviceState::running || now - last_setpoint_ns_ <= watchdog_ns_) return;
    const std::int64_t ms = (now - last_setpoint_ns_) / 1000000;
    std::cerr << "ffcan-sim: watchdog: no set-point for " << ms << " ms (limit " << static_cast<double>(watchdog_ns_) * 1e-6
              << " ms)" << std::endl;
    (void)fault(can::DeviceFault::watchdog, static_cast<std::uint16_t>(std::min<std::int64_t>(ms, 0xFFFF)));
  }
  // When the watchdog would fire (mono ns), or -1 when it is not armed.
  std::int64_t watchdog_deadline() const {
    return watchdog_ns_ > 0 && state_ == can::DeviceState::running ? last_setpoint_ns_ + watchdog_ns_ : -1;
  }

  // The host is gone: nobody commands the output any more.
  void end_session(const char* why) { disable(why); }

  // Why the link failed (a send error), or empty.
  const std::string& link_error() const { return link_error_; }
  void reset_link() { ok_ = true; }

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

  // Disables the plant's output (the amplifier, 0 V); logs the first time.
  void disable(const char* why) {
    const bool was_enabled = plant_.amplifier_enabled();
    (void)plant_.disable_output();
    disabled_ = true;
    if (was_enabled) std::cerr << "ffcan-sim: " << why << ": output disabled" << std::endl;
  }

  // A faulted device must not keep driving the actuator: the output goes off first.
  bool fault(can::DeviceFault code, std::uint16_t detail) {
    disable("fault");
    if (!fault_sent_) {
      std::cerr << "ffcan-sim: fault " << can::device_fault_name(code) << " (detail " << detail << ")" << std::endl;
      can::Frame f;
      if (can::encode(ids_, can::FaultReport{code, detail, uptime_ms()}, f)) send(f);
      fault_sent_ = true;
      ++stats.faults;
      state_ = can::DeviceState::faulted;
      fault_code_ = static_cast<std::uint8_t>(code);
    }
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
      if (r.flags & pihyst::driver::reading_saturated) rec.status |= can::sample_saturated;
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
    unsigned char rec[pihyst::can::kCanFdRecordSize];
    const std::size_t n = pihyst::can::record_from_frame(f, rec);
    for (;;) {
      // Never block: a host that does not read must not stall the watchdog and heartbeat.
      const ssize_t w = ::send(sock_, rec, n, MSG_NOSIGNAL | MSG_DONTWAIT);
      if (w == static_cast<ssize_t>(n)) {
        ++stats.frames_sent;
        return;
      }
      if (w < 0 && errno == EINTR) continue;  // non-blocking: retried at most a few times
      if (w < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == ENOBUFS)) {
        ++stats.frames_dropped;  // a full TX queue (CAN: ENOBUFS) loses this frame, not the host
        return;
      }
      link_error_ = std::string("send failed: ") + (w < 0 ? std::strerror(errno) : "short write");
      ok_ = false;  // EPIPE / ECONNRESET: the host is gone
      return;
    }
  }

  pihyst::runtime::SimPlant plant_;
  can::IdMap ids_;
  bool fd_;
  int oversample_;
  double dac_min_, dac_max_;
  std::int64_t watchdog_ns_ = 0;
  std::int64_t last_setpoint_ns_ = 0;  // arrival of the last enable set-point applied
  std::string link_error_;
  std::int64_t t0_ = 0;
  int sock_ = -1;
  can::DeviceState state_ = can::DeviceState::booting;
  std::uint8_t fault_code_ = 0;
  bool fault_sent_ = false, disabled_ = false;
  bool ok_ = true;  // false once a send failed for good (the host is gone)
  std::uint8_t sample_seq_ = 0;
  can::SequenceTracker sp_seq_;
};

}  // namespace pihyst::ffcan_sim
