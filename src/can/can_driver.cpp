#include "pihyst/can/can_driver.hpp"

#include <poll.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

#include "pihyst/can/can_socket.hpp"
#include "pihyst/text/number_text.hpp"
#include "pihyst/driver/config_error.hpp"

namespace pihyst::can {
namespace {

[[noreturn]] void bad(const std::string& field, const std::string& value, const std::string& why) {
  throw driver::ConfigError("backend.can." + field, value, why);
}

std::int64_t clock_ns(clockid_t c) noexcept {
  timespec ts{};
  clock_gettime(c, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

}  // namespace

const char* can_fault_name(CanFault f) noexcept {
  switch (f) {
    case CanFault::none: return "none";
    case CanFault::peer_closed: return "peer_closed";
    case CanFault::socket_error: return "socket_error";
    case CanFault::device_fault: return "device_fault";
    case CanFault::bus_off: return "bus_off";
    case CanFault::controller: return "controller";
    case CanFault::tx_timeout: return "tx_timeout";
    case CanFault::heartbeat_timeout: return "heartbeat_timeout";
    case CanFault::output_disabled_unexpected: return "output_disabled_unexpected";
  }
  return "unknown";
}

std::vector<std::pair<std::string, std::uint64_t>> can_counter_list(const CanCounters& c) {
  return {{"frames_rx", c.frames_rx},
          {"samples_accepted", c.samples_accepted},
          {"samples_used", c.samples_used},
          {"superseded", c.superseded},
          {"bursts", c.bursts},
          {"seq_gaps", c.seq_gaps},
          {"samples_lost", c.samples_lost},
          {"duplicates", c.duplicates},
          {"stale", c.stale},
          {"malformed", c.malformed},
          {"heartbeats", c.heartbeats},
          {"fault_frames", c.fault_frames},
          {"error_frames", c.error_frames},
          {"no_data_reads", c.no_data_reads},
          {"readback_mismatches", c.readback_mismatches},
          {"lagging_samples", c.lagging_samples},
          {"setpoints_sent", c.setpoints_sent},
          {"tx_eagain", c.tx_eagain},
          {"disable_retries", c.disable_retries},
          {"nonfinite_commands", c.nonfinite_commands},
          {"tx_errors", c.tx_errors}};
}

void CanDriverConfig::validate() const {
  (void)parse_transport(transport);
  if (id_base > can::kMaxIdBase) {
    char b[16];
    std::snprintf(b, sizeof b, "0x%X", id_base);
    bad("id_base", b, "must be at most 0x7FC (2044): base + 3 must stay an 11-bit standard identifier (<= 0x7FF)");
  }
  if (!(std::isfinite(timeout_s) && timeout_s >= 0 && timeout_s <= 1.0))
    bad("timeout_s", text::number_text(timeout_s), "must be a number in [0, 1] s (and less than half the loop period)");
  if (!(std::isfinite(heartbeat_timeout_s) && heartbeat_timeout_s >= 0 && heartbeat_timeout_s <= 60.0))
    bad("heartbeat_timeout_s", text::number_text(heartbeat_timeout_s), "must be a number in [0, 60] s (0: not checked)");
  if (!(std::isfinite(connect_timeout_s) && connect_timeout_s >= 0 && connect_timeout_s <= 600.0))
    bad("connect_timeout_s", text::number_text(connect_timeout_s), "must be a number in [0, 600] s");
  if (!std::isfinite(dac_min_v)) bad("dac_min_v", text::number_text(dac_min_v), "must be finite");
  if (!(std::isfinite(dac_max_v) && dac_max_v > dac_min_v))
    bad("dac_max_v", text::number_text(dac_max_v), "must be finite and > backend.can.dac_min_v = " + text::number_text(dac_min_v));
}

CanDriver::CanDriver(CanDriverConfig cfg, const driver::StopToken* stop)
    : cfg_(std::move(cfg)), ids_(cfg_.id_base), stop_(stop) {
  cfg_.validate();
}

CanDriver::CanDriver(int fd, CanDriverConfig cfg) : cfg_(std::move(cfg)), ids_(cfg_.id_base), fd_(fd), own_transport_(false) {
  if (fd < 0) throw driver::DriverError("can driver: invalid file descriptor");
  cfg_.transport = "unix:<fd " + std::to_string(fd) + ">";
  try {
    cfg_.validate();
  } catch (...) {
    ::close(fd_);
    throw;
  }
}

CanDriver::~CanDriver() {
  if (fd_ >= 0) ::close(fd_);
}

void CanDriver::configure(double period_s) {
  if (!(std::isfinite(period_s) && period_s > 0)) throw driver::DriverError("can driver: period must be > 0, got " + text::number_text(period_s));
  if (!(cfg_.timeout_s < period_s / 2))
    throw driver::DriverError("backend.can.timeout_s = " + text::number_text(cfg_.timeout_s) + ": must be less than half the loop period (" +
                      text::number_text(period_s / 2) + " s)");
  timeout_ns_ = static_cast<std::int64_t>(std::llround(cfg_.timeout_s * 1e9));
  hb_timeout_ns_ = static_cast<std::int64_t>(std::llround(cfg_.heartbeat_timeout_s * 1e9));
  if (fd_ < 0 && own_transport_) {
    const TransportSpec t = parse_transport(cfg_.transport);
    if (t.kind == TransportKind::can) {
      const std::uint32_t ids[3] = {ids_.id(can::FrameKind::fault), ids_.id(can::FrameKind::sample),
                                    ids_.id(can::FrameKind::heartbeat)};
      try {
        fd_ = open_can_raw(t.name, cfg_.fd, ids, 3, true);
      } catch (const driver::DriverError& e) {
        throw driver::DriverError("backend.can.transport = \"" + cfg_.transport + "\": " + e.what());
      }
    } else {
      try {
        fd_ = connect_unix_seqpacket(t.name, cfg_.connect_timeout_s, stop_);
      } catch (const driver::DriverError& e) {
        throw driver::DriverError("backend.can.transport = \"" + cfg_.transport + "\": " + e.what());
      }
    }
  }
  configured_ = true;
}

void CanDriver::activate() {
  if (!configured_) throw driver::DriverError("can driver: activate() before configure()");
  if (fd_ < 0) throw driver::DriverError("can driver: no transport");
  fault_ = CanFault::none;
  device_fault_ = can::DeviceFault::none;
  rx_seq_.reset();
  sent_valid_.fill(false);
  have_pending_ = false;
  mismatch_pending_ = false;
  output_off_ = false;
  last_sent_enable_ = false;
  // disable_pending_ survives: a disable frame the device never got must still go out
  newest_raw_ns_ = std::numeric_limits<std::int64_t>::min();
  last_heartbeat_ns_ = clock_ns(CLOCK_MONOTONIC);  // a heartbeat period of grace
  c_ = CanCounters{};
  active_ = true;
}

void CanDriver::deactivate() {
  // The loop lets go of the device (after its ramp to the safe output): the device's
  // output is disabled, so neither its watchdog nor a later bus glitch finds it enabled.
  if (active_ && last_sent_enable_ && fault_ != CanFault::peer_closed) disable_pending_ = true;
  // Not real-time: a disable frame still waiting for queue space gets a last, bounded
  // chance (about 100 ms) before the loop lets go of the device.
  for (int k = 0; k < 10 && active_ && disable_pending_ && !flush_disable() && fault_ != CanFault::peer_closed; ++k) {
    pollfd p{fd_, POLLOUT, 0};
    (void)::poll(&p, 1, 10);
  }
  active_ = false;
}

void CanDriver::handle(const can::Frame& f, std::int64_t t_ns, std::int64_t raw_ns) noexcept {
  if (f.error) {
    ++c_.error_frames;
    switch (classify_error_frame(f)) {
      case CanErrorClass::fatal_bus_off: latch(CanFault::bus_off); break;
      case CanErrorClass::fatal_controller: latch(CanFault::controller); break;
      case CanErrorClass::fatal_tx_timeout: latch(CanFault::tx_timeout); break;
      case CanErrorClass::counted: break;
    }
    return;
  }
  const can::Message m = can::decode(f, ids_, cfg_.fd);
  if (m.status != can::DecodeStatus::ok) {
    ++c_.malformed;
    ++c_.by_status[static_cast<std::size_t>(m.status)];
    return;
  }
  switch (m.kind) {
    case can::FrameKind::fault:
      ++c_.fault_frames;
      if (device_fault_ == can::DeviceFault::none) device_fault_ = m.fault.code;
      latch(CanFault::device_fault);
      return;
    case can::FrameKind::heartbeat:
      ++c_.heartbeats;
      if (t_ns > last_heartbeat_ns_) last_heartbeat_ns_ = t_ns;
      if (m.heartbeat.state == can::DeviceState::faulted) {
        if (device_fault_ == can::DeviceFault::none) device_fault_ = static_cast<can::DeviceFault>(m.heartbeat.fault_code);
        latch(CanFault::device_fault);
      }
      if (m.heartbeat.state == can::DeviceState::output_disabled && last_sent_enable_)
        latch(CanFault::output_disabled_unexpected);
      return;
    case can::FrameKind::setpoint: ++c_.unexpected; return;
    case can::FrameKind::sample: break;
  }
  for (std::size_t i = 0; i < m.samples.count; ++i) {
    const can::SampleRecord& r = m.samples.rec[i];
    // The device's state bits count on every record, also one the counters refuse below:
    // a replayed or late record still says the device is faulted / not driving.
    if (r.status & can::sample_device_fault) {
      if (device_fault_ == can::DeviceFault::none) device_fault_ = can::DeviceFault::plant_error;
      latch(CanFault::device_fault);
    }
    if ((r.status & can::sample_output_disabled) && last_sent_enable_) latch(CanFault::output_disabled_unexpected);
    const can::SeqCheck sc = rx_seq_.check(r.seq);
    if (sc.status == can::SeqStatus::duplicate) {
      ++c_.duplicates;
      continue;
    }
    if (sc.status == can::SeqStatus::stale || raw_ns < newest_raw_ns_) {
      ++c_.stale;
      continue;
    }
    if (sc.status == can::SeqStatus::gap) {
      ++c_.seq_gaps;
      c_.samples_lost += sc.missing;
    }
    rx_seq_.accept(r.seq);
    ++c_.samples_accepted;
    if (have_pending_) ++c_.superseded;
    have_pending_ = true;
    pending_ = r;
    pending_t_ns_ = t_ns;
    newest_raw_ns_ = raw_ns;
    ++fresh_this_read_;
  }
}

void CanDriver::drain(std::int64_t rt_to_mono_ns) noexcept {
  alignas(8) unsigned char rec[kCanFdRecordSize + 8];
  alignas(cmsghdr) unsigned char ctrl[CMSG_SPACE(sizeof(timespec)) * 2];
  for (int k = 0; k < kMaxDrain; ++k) {
    iovec iov{rec, sizeof rec};
    msghdr msg{};
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = ctrl;
    msg.msg_controllen = sizeof ctrl;
    const ssize_t n = ::recvmsg(fd_, &msg, MSG_DONTWAIT);
    if (n < 0) {
      if (errno == EINTR) continue;
      if (errno == EAGAIN || errno == EWOULDBLOCK) return;
      latch(errno == ECONNRESET || errno == EPIPE || errno == ENOTCONN ? CanFault::peer_closed : CanFault::socket_error);
      return;
    }
    if (n == 0) {  // SOCK_SEQPACKET: the peer closed (a CAN raw socket never reads 0)
      latch(CanFault::peer_closed);
      return;
    }
    ++c_.frames_rx;
    std::int64_t t_ns = 0, raw_ns = 0;
    bool have_ts = false;
    for (cmsghdr* cm = CMSG_FIRSTHDR(&msg); cm; cm = CMSG_NXTHDR(&msg, cm)) {
      if (cm->cmsg_level == SOL_SOCKET && cm->cmsg_type == SCM_TIMESTAMPNS && cm->cmsg_len >= CMSG_LEN(sizeof(timespec))) {
        timespec ts;
        std::memcpy(&ts, CMSG_DATA(cm), sizeof ts);
        raw_ns = static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
        t_ns = raw_ns - rt_to_mono_ns;
        have_ts = true;
      }
    }
    if (!have_ts) {  // no kernel stamp: the time we read it (on both scales)
      t_ns = clock_ns(CLOCK_MONOTONIC);
      raw_ns = t_ns + rt_to_mono_ns;
    }
    can::Frame f;
    if ((msg.msg_flags & MSG_TRUNC) || !frame_from_record(rec, static_cast<std::size_t>(n), cfg_.fd, f)) {
      ++c_.malformed;
      ++c_.bad_record_size;
      continue;
    }
    handle(f, t_ns, raw_ns);
  }
  ++c_.drain_limited;
}

driver::IoStatus CanDriver::read(std::int64_t /*now_ns*/, driver::Reading& out) noexcept {
  if (!active_) return driver::IoStatus::not_active;
  if (disable_pending_) {  // the loop stops writing once it disabled: read() keeps trying
    ++c_.disable_retries;
    (void)flush_disable();
  }
  if (fault_ != CanFault::none) return driver::IoStatus::error;
  // The realtime -> monotonic offset for the kernel's receive stamps: a realtime reading
  // bracketed by two monotonic ones, the tightest of up to 3 tries (a preemption between
  // the calls would otherwise shift every t_ns of this read by its length).
  const std::int64_t mono0 = clock_ns(CLOCK_MONOTONIC);
  std::int64_t rt_now = 0, rt_to_mono = 0, best_gap = std::numeric_limits<std::int64_t>::max();
  for (int k = 0; k < 3 && best_gap > 20000; ++k) {
    const std::int64_t m0 = k == 0 ? mono0 : clock_ns(CLOCK_MONOTONIC);
    const std::int64_t rt = clock_ns(CLOCK_REALTIME);
    const std::int64_t m1 = clock_ns(CLOCK_MONOTONIC);
    if (m1 - m0 < best_gap) {
      best_gap = m1 - m0;
      rt_now = rt;
      rt_to_mono = rt - (m0 + (m1 - m0) / 2);
    }
  }
  // Ordering is judged on the kernel's (realtime) receive stamps, not on converted ones
  // (the conversion offset jitters); a realtime clock step backwards must not make every
  // later sample look stale.
  if (newest_raw_ns_ > rt_now) newest_raw_ns_ = rt_now;
  fresh_this_read_ = 0;
  drain(rt_to_mono);
  if (!have_pending_ && fault_ == CanFault::none && timeout_ns_ > 0) {
    const std::int64_t until = mono0 + timeout_ns_;
    for (;;) {
      const std::int64_t left = until - clock_ns(CLOCK_MONOTONIC);
      if (left <= 0) break;
      pollfd p{fd_, POLLIN, 0};
      const timespec ts{static_cast<time_t>(left / 1000000000LL), static_cast<long>(left % 1000000000LL)};
      const int r = ::ppoll(&p, 1, &ts, nullptr);
      if (r < 0 && errno != EINTR) {
        latch(CanFault::socket_error);
        break;
      }
      if (r > 0) {
        drain(rt_to_mono);  // POLLHUP: recv reads 0 and latches peer_closed
        if (have_pending_ || fault_ != CanFault::none) break;
      }
    }
  }
  if (fresh_this_read_ > 1) ++c_.bursts;
  if (fault_ == CanFault::none && hb_timeout_ns_ > 0 && clock_ns(CLOCK_MONOTONIC) - last_heartbeat_ns_ > hb_timeout_ns_)
    latch(CanFault::heartbeat_timeout);
  if (fault_ != CanFault::none) return driver::IoStatus::error;
  if (!have_pending_) {
    ++c_.no_data_reads;
    return driver::IoStatus::no_data;
  }
  have_pending_ = false;
  ++c_.samples_used;
  const can::SampleRecord& r = pending_;
  out.t_ns = pending_t_ns_;
  out.flags = (r.status & can::sample_saturated) ? driver::reading_saturated : driver::reading_ok;
  // The answer to the last set-point echoes its seq; an older echo is a late device (the
  // loop keeps the position out of its tracking statistics).
  if (last_sent_enable_ && c_.setpoints_sent > 0 &&
      (!(r.status & can::sample_setpoint_applied) || r.setpoint_seq != static_cast<std::uint8_t>(tx_seq_ - 1))) {
    out.flags |= driver::reading_before_last_command;
    ++c_.lagging_samples;
  }
  out.position_um = (r.status & can::sample_sensor_invalid) ? std::numeric_limits<double>::quiet_NaN()
                                                             : can::position_um(r.position_nm);
  if ((r.status & can::sample_setpoint_applied) && !(r.status & can::sample_output_disabled) &&
      sent_valid_[r.setpoint_seq] && sent_code_[r.setpoint_seq] != r.dac_code) {
    ++c_.readback_mismatches;
    mismatch_pending_ = true;
  }
  return driver::IoStatus::ok;
}

driver::IoStatus CanDriver::send(const can::Frame& f) noexcept {
  alignas(8) unsigned char rec[kCanFdRecordSize];
  const std::size_t n = record_from_frame(f, rec);
  for (int attempt = 0; attempt < 2; ++attempt) {
    const ssize_t w = ::send(fd_, rec, n, MSG_DONTWAIT | MSG_NOSIGNAL);
    if (w == static_cast<ssize_t>(n)) return driver::IoStatus::ok;
    if (w < 0 && errno == EINTR) continue;
    if (w < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == ENOBUFS)) {
      ++c_.tx_eagain;  // the queue is full: never wait for it
      return driver::IoStatus::error;
    }
    ++c_.tx_errors;
    latch(w < 0 && (errno == EPIPE || errno == ECONNRESET || errno == ENOTCONN) ? CanFault::peer_closed
                                                                                : CanFault::socket_error);
    return driver::IoStatus::error;
  }
  ++c_.tx_errors;
  return driver::IoStatus::error;
}

driver::IoStatus CanDriver::write(const driver::Command& cmd) noexcept {
  if (!active_) return driver::IoStatus::not_active;
  if (disable_pending_) {
    ++c_.disable_retries;
    (void)flush_disable();
  }
  if (output_off_) return driver::IoStatus::error;  // disabled: an enable set-point now would contradict it
  if (fault_ != CanFault::none) return driver::IoStatus::error;
  if (mismatch_pending_) {  // the D/A did not take an earlier code: report before sending more
    mismatch_pending_ = false;
    return driver::IoStatus::readback_mismatch;
  }
  if (!std::isfinite(cmd.volts)) {  // no code stands for NaN (dac_code_for would say 0)
    ++c_.nonfinite_commands;
    return driver::IoStatus::error;
  }
  const can::Setpoint sp{tx_seq_, true, can::dac_code_for(cmd.volts, cfg_.dac_min_v, cfg_.dac_max_v)};
  can::Frame f;
  (void)can::encode(ids_, sp, f);  // ids_ validated at construction
  const driver::IoStatus s = send(f);
  if (s != driver::IoStatus::ok) return s;
  sent_code_[tx_seq_] = sp.dac_code;
  sent_valid_[tx_seq_] = true;
  ++tx_seq_;
  ++c_.setpoints_sent;
  last_sent_enable_ = true;
  return driver::IoStatus::ok;
}

bool CanDriver::flush_disable() noexcept {
  if (!disable_pending_) return true;
  if (fault_ == CanFault::peer_closed) return false;  // nobody to tell
  const can::Setpoint sp{tx_seq_, false, can::dac_code_for(0.0, cfg_.dac_min_v, cfg_.dac_max_v)};
  can::Frame f;
  (void)can::encode(ids_, sp, f);
  if (send(f) != driver::IoStatus::ok) return false;  // EAGAIN/ENOBUFS: the next call tries again
  disable_pending_ = false;
  sent_valid_[tx_seq_] = false;
  ++tx_seq_;
  ++c_.setpoints_sent;
  last_sent_enable_ = false;
  return true;
}

driver::IoStatus CanDriver::disable_output() noexcept {
  if (!active_) return driver::IoStatus::not_active;
  // Latched first: a frame the full queue refuses now must not be lost (the loop writes
  // nothing after this call), read()/write() retry it.
  if (disable_pending_) ++c_.disable_retries;
  disable_pending_ = true;
  output_off_ = true;
  return flush_disable() ? driver::IoStatus::ok : driver::IoStatus::error;
}

}  // namespace pihyst::can
