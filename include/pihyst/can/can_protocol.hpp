#pragma once
// The pihyst CAN protocol (docs/can-protocol.md): frame IDs, the D/A set-point frame,
// the A/D sample frame (classic CAN: one sample; CAN FD: up to 8), heartbeat and fault
// frames. Pure encode/decode: no I/O, no allocation, noexcept, C++17 standard library
// only (no Linux headers), so it links into firmware and into the fuzzer.
//
// Every decode checks the identifier, the frame type (standard/extended, RTR, FD), the
// length (and the FD DLC), reserved bits and value ranges; a frame that fails any check
// is reported with a DecodeStatus and the offending value, never taken as data.
// Sequence counters are 8 bit and wrap; SequenceTracker classifies a received counter
// as in order, a gap of k, a duplicate or stale (behind the newest).
// All multi-byte fields are little-endian, whatever the host.
#include <array>
#include <cstddef>
#include <cstdint>

namespace pihyst::can {

// ---- identifiers ------------------------------------------------------------------
// 11-bit standard identifiers, base + offset. A lower identifier wins arbitration, so
// the device's fault report comes first.
enum class FrameKind : std::uint8_t {
  fault = 0,      // device -> host
  setpoint = 1,   // host -> device: D/A code (or disable)
  sample = 2,     // device -> host: A/D sample(s) + D/A echo
  heartbeat = 3,  // device -> host: state, uptime
};
constexpr std::uint32_t kIdCount = 4;          // offsets 0..3
constexpr std::uint32_t kMaxStandardId = 0x7FF;
constexpr std::uint32_t kMaxIdBase = kMaxStandardId - (kIdCount - 1);  // 0x7FC

constexpr const char* frame_kind_name(FrameKind k) noexcept {
  switch (k) {
    case FrameKind::fault: return "fault";
    case FrameKind::setpoint: return "setpoint";
    case FrameKind::sample: return "sample";
    case FrameKind::heartbeat: return "heartbeat";
  }
  return "unknown";
}

class IdMap {
 public:
  // A base the last offset would overflow (> kMaxIdBase) is refused: valid() is false.
  constexpr explicit IdMap(std::uint32_t base = 0x100) noexcept : base_(base) {}
  constexpr bool valid() const noexcept { return base_ <= kMaxIdBase; }
  constexpr std::uint32_t base() const noexcept { return base_; }
  constexpr std::uint32_t id(FrameKind k) const noexcept { return base_ + static_cast<std::uint32_t>(k); }
  // false: not one of ours.
  constexpr bool kind_of(std::uint32_t id, FrameKind& out) const noexcept {
    if (!valid() || id < base_ || id >= base_ + kIdCount) return false;
    out = static_cast<FrameKind>(id - base_);
    return true;
  }

 private:
  std::uint32_t base_;
};

// ---- the transport-neutral frame -----------------------------------------------------
constexpr std::size_t kClassicMaxLen = 8;
constexpr std::size_t kFdMaxLen = 64;

struct Frame {
  std::uint32_t id = 0;     // 11 or 29 bits, without flags
  bool extended = false;    // 29-bit identifier
  bool rtr = false;         // remote request
  bool error = false;       // a SocketCAN error frame (CAN_ERR_FLAG)
  bool fd = false;          // a CAN FD frame
  std::uint8_t len = 0;     // payload bytes
  std::array<std::uint8_t, kFdMaxLen> data{};
};

// The payload lengths a CAN FD DLC can express: 0..8, 12, 16, 20, 24, 32, 48, 64.
constexpr bool valid_fd_length(std::size_t n) noexcept {
  return n <= 8 || n == 12 || n == 16 || n == 20 || n == 24 || n == 32 || n == 48 || n == 64;
}

// ---- little-endian helpers -----------------------------------------------------------
constexpr std::uint16_t get_u16(const std::uint8_t* p) noexcept {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
constexpr std::uint32_t get_u32(const std::uint8_t* p) noexcept {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}
// Signed 24-bit two's complement.
constexpr std::int32_t get_i24(const std::uint8_t* p) noexcept {
  const std::uint32_t u = static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
                          (static_cast<std::uint32_t>(p[2]) << 16);
  return (u & 0x800000u) ? static_cast<std::int32_t>(u) - 0x1000000 : static_cast<std::int32_t>(u);
}
constexpr void put_u16(std::uint8_t* p, std::uint16_t v) noexcept {
  p[0] = static_cast<std::uint8_t>(v & 0xFF);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}
constexpr void put_u32(std::uint8_t* p, std::uint32_t v) noexcept {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>((v >> (8 * i)) & 0xFF);
}
constexpr void put_i24(std::uint8_t* p, std::int32_t v) noexcept {
  const auto u = static_cast<std::uint32_t>(v) & 0xFFFFFFu;
  for (int i = 0; i < 3; ++i) p[i] = static_cast<std::uint8_t>((u >> (8 * i)) & 0xFF);
}

// ---- messages ------------------------------------------------------------------------
// Set-point (host -> device), 8 bytes, classic frame:
//   0 seq u8 | 1 flags (bit0 output enable; 1..7 reserved 0) | 2-3 D/A code u16 | 4-7 reserved 0
// A set-point with the enable bit clear is the disable frame: the device disables the
// amplifier output (0 V) and keeps it disabled.
enum SetpointFlag : std::uint8_t { setpoint_enable = 1u << 0 };
constexpr std::uint8_t kSetpointReservedMask = 0xFE;
struct Setpoint {
  std::uint8_t seq = 0;
  bool enable = true;
  std::uint16_t dac_code = 0;  // 0..65535 over the device's D/A range
};

// Sample record, 8 bytes (one per classic frame; 1, 2, 3, 4, 6 or 8 per FD frame):
//   0 seq u8 | 1 set-point seq echo u8 | 2-3 D/A code echo u16 | 4-6 position i24 nm | 7 status
// Position 0x800000 (-2^23) is "no valid reading" and must come with sample_sensor_invalid.
enum SampleStatus : std::uint8_t {
  sample_saturated = 1u << 0,         // A/D at the end of its range
  sample_output_disabled = 1u << 1,   // amplifier disabled
  sample_device_fault = 1u << 2,      // the device is faulted
  sample_setpoint_applied = 1u << 3,  // a set-point has been applied (echo fields valid)
  sample_sensor_invalid = 1u << 4,    // no valid reading: position = kPositionInvalid
};
constexpr std::uint8_t kSampleReservedMask = 0xE0;
constexpr std::int32_t kPositionInvalid = -0x800000;
constexpr std::int32_t kPositionMaxNm = 0x7FFFFF;   // +8.388607 mm
constexpr std::int32_t kPositionMinNm = -0x7FFFFF;  // -8.388607 mm
constexpr std::size_t kSampleRecordLen = 8;
constexpr std::size_t kMaxSamplesPerFrame = kFdMaxLen / kSampleRecordLen;  // 8
struct SampleRecord {
  std::uint8_t seq = 0;
  std::uint8_t setpoint_seq = 0;
  std::uint16_t dac_code = 0;
  std::int32_t position_nm = 0;
  std::uint8_t status = 0;
};
struct SampleFrame {
  std::uint8_t count = 0;
  std::array<SampleRecord, kMaxSamplesPerFrame> rec{};
};

// Heartbeat (device -> host), 8 bytes:
//   0 state u8 | 1 fault code u8 (0 unless faulted) | 2-3 reserved 0 | 4-7 uptime ms u32
enum class DeviceState : std::uint8_t { booting = 0, idle = 1, running = 2, output_disabled = 3, faulted = 4 };
constexpr std::uint8_t kDeviceStateMax = 4;
constexpr const char* device_state_name(DeviceState s) noexcept {
  switch (s) {
    case DeviceState::booting: return "booting";
    case DeviceState::idle: return "idle";
    case DeviceState::running: return "running";
    case DeviceState::output_disabled: return "output_disabled";
    case DeviceState::faulted: return "faulted";
  }
  return "unknown";
}
struct Heartbeat {
  DeviceState state = DeviceState::idle;
  std::uint8_t fault_code = 0;
  std::uint32_t uptime_ms = 0;
};

// Fault report (device -> host), 8 bytes:
//   0 code u8 (1..kDeviceFaultMax) | 1 reserved 0 | 2-3 detail u16 | 4-7 uptime ms u32
enum class DeviceFault : std::uint8_t {
  none = 0,  // not valid on the wire
  plant_error = 1,
  amplifier = 2,
  sensor = 3,
  overtemperature = 4,
  watchdog = 5,  // no set-point in time
};
constexpr std::uint8_t kDeviceFaultMax = 5;
constexpr const char* device_fault_name(DeviceFault f) noexcept {
  switch (f) {
    case DeviceFault::none: return "none";
    case DeviceFault::plant_error: return "plant_error";
    case DeviceFault::amplifier: return "amplifier";
    case DeviceFault::sensor: return "sensor";
    case DeviceFault::overtemperature: return "overtemperature";
    case DeviceFault::watchdog: return "watchdog";
  }
  return "unknown";
}
struct FaultReport {
  DeviceFault code = DeviceFault::plant_error;
  std::uint16_t detail = 0;
  std::uint32_t uptime_ms = 0;
};

// ---- decode results ------------------------------------------------------------------
enum class DecodeStatus : std::uint8_t {
  ok,
  error_frame,         // a SocketCAN error frame (not a message; the driver reads it)
  extended_id,         // 29-bit identifier: the protocol uses standard identifiers only
  remote_frame,        // RTR
  unknown_id,          // not base + 0..3
  fd_not_allowed,      // an FD frame for a classic-only message
  wrong_length,        // payload length differs from the message's (detail: got, expected)
  bad_fd_length,       // a length no CAN FD DLC expresses
  reserved_bits,       // a reserved bit or byte is not zero (detail: byte index, value)
  value_out_of_range,  // a field outside its defined range (detail: byte index, value)
  seq_not_consecutive, // FD: the records' sequence counters do not follow each other
};
constexpr const char* decode_status_name(DecodeStatus s) noexcept {
  switch (s) {
    case DecodeStatus::ok: return "ok";
    case DecodeStatus::error_frame: return "error_frame";
    case DecodeStatus::extended_id: return "extended_id";
    case DecodeStatus::remote_frame: return "remote_frame";
    case DecodeStatus::unknown_id: return "unknown_id";
    case DecodeStatus::fd_not_allowed: return "fd_not_allowed";
    case DecodeStatus::wrong_length: return "wrong_length";
    case DecodeStatus::bad_fd_length: return "bad_fd_length";
    case DecodeStatus::reserved_bits: return "reserved_bits";
    case DecodeStatus::value_out_of_range: return "value_out_of_range";
    case DecodeStatus::seq_not_consecutive: return "seq_not_consecutive";
  }
  return "unknown";
}

struct Message {
  DecodeStatus status = DecodeStatus::ok;
  FrameKind kind = FrameKind::sample;  // valid unless status is error_frame/extended_id/remote_frame/unknown_id
  // The reason's numbers: wrong_length: got, expected; reserved_bits/value_out_of_range:
  // byte index, value; seq_not_consecutive: record index, its seq.
  std::uint32_t detail_a = 0, detail_b = 0;
  Setpoint setpoint{};
  SampleFrame samples{};
  Heartbeat heartbeat{};
  FaultReport fault{};
};

namespace detail {
constexpr Message fail(Message m, DecodeStatus s, std::uint32_t a = 0, std::uint32_t b = 0) noexcept {
  m.status = s;
  m.detail_a = a;
  m.detail_b = b;
  return m;
}
constexpr bool decode_record(const std::uint8_t* p, SampleRecord& r, std::size_t base, Message& m) noexcept {
  r.seq = p[0];
  r.setpoint_seq = p[1];
  r.dac_code = get_u16(p + 2);
  r.position_nm = get_i24(p + 4);
  r.status = p[7];
  if (r.status & kSampleReservedMask) {
    m = fail(m, DecodeStatus::reserved_bits, static_cast<std::uint32_t>(base + 7), r.status);
    return false;
  }
  const bool invalid_flag = (r.status & sample_sensor_invalid) != 0;
  if (invalid_flag != (r.position_nm == kPositionInvalid)) {
    m = fail(m, DecodeStatus::value_out_of_range, static_cast<std::uint32_t>(base + 4),
             static_cast<std::uint32_t>(r.position_nm));
    return false;
  }
  return true;
}
}  // namespace detail

// Decodes one frame. `fd_enabled`: whether FD sample frames are accepted (an FD frame
// on a classic-configured link is fd_not_allowed).
constexpr Message decode(const Frame& f, const IdMap& ids, bool fd_enabled) noexcept {
  Message m;
  if (f.error) return detail::fail(m, DecodeStatus::error_frame);
  if (f.extended) return detail::fail(m, DecodeStatus::extended_id, f.id);
  if (f.rtr) return detail::fail(m, DecodeStatus::remote_frame, f.id);
  if (!ids.kind_of(f.id, m.kind)) return detail::fail(m, DecodeStatus::unknown_id, f.id);
  if (f.len > (f.fd ? kFdMaxLen : kClassicMaxLen)) return detail::fail(m, DecodeStatus::wrong_length, f.len, f.fd ? kFdMaxLen : kClassicMaxLen);
  if (f.fd && !valid_fd_length(f.len)) return detail::fail(m, DecodeStatus::bad_fd_length, f.len);
  const std::uint8_t* d = f.data.data();
  if (m.kind == FrameKind::sample) {
    if (f.fd && !fd_enabled) return detail::fail(m, DecodeStatus::fd_not_allowed, f.len);
    if (f.len == 0 || f.len % kSampleRecordLen != 0 || (!f.fd && f.len != kSampleRecordLen))
      return detail::fail(m, DecodeStatus::wrong_length, f.len, kSampleRecordLen);
    const std::size_t n = f.len / kSampleRecordLen;
    for (std::size_t i = 0; i < n; ++i) {
      SampleRecord& r = m.samples.rec[i];
      if (!detail::decode_record(d + i * kSampleRecordLen, r, i * kSampleRecordLen, m)) return m;
      if (i > 0 && r.seq != static_cast<std::uint8_t>(m.samples.rec[i - 1].seq + 1))
        return detail::fail(m, DecodeStatus::seq_not_consecutive, static_cast<std::uint32_t>(i), r.seq);
    }
    m.samples.count = static_cast<std::uint8_t>(n);
    return m;
  }
  // set-point, heartbeat, fault: classic frames of exactly 8 bytes
  if (f.fd) return detail::fail(m, DecodeStatus::fd_not_allowed, f.len);
  if (f.len != 8) return detail::fail(m, DecodeStatus::wrong_length, f.len, 8);
  switch (m.kind) {
    case FrameKind::setpoint:
      if (d[1] & kSetpointReservedMask) return detail::fail(m, DecodeStatus::reserved_bits, 1, d[1]);
      for (std::uint32_t i = 4; i < 8; ++i)
        if (d[i]) return detail::fail(m, DecodeStatus::reserved_bits, i, d[i]);
      m.setpoint.seq = d[0];
      m.setpoint.enable = (d[1] & setpoint_enable) != 0;
      m.setpoint.dac_code = get_u16(d + 2);
      return m;
    case FrameKind::heartbeat:
      if (d[0] > kDeviceStateMax) return detail::fail(m, DecodeStatus::value_out_of_range, 0, d[0]);
      if (d[1] > kDeviceFaultMax) return detail::fail(m, DecodeStatus::value_out_of_range, 1, d[1]);
      if ((d[0] == static_cast<std::uint8_t>(DeviceState::faulted)) != (d[1] != 0))
        return detail::fail(m, DecodeStatus::value_out_of_range, 1, d[1]);
      if (d[2]) return detail::fail(m, DecodeStatus::reserved_bits, 2, d[2]);
      if (d[3]) return detail::fail(m, DecodeStatus::reserved_bits, 3, d[3]);
      m.heartbeat.state = static_cast<DeviceState>(d[0]);
      m.heartbeat.fault_code = d[1];
      m.heartbeat.uptime_ms = get_u32(d + 4);
      return m;
    case FrameKind::fault:
      if (d[0] == 0 || d[0] > kDeviceFaultMax) return detail::fail(m, DecodeStatus::value_out_of_range, 0, d[0]);
      if (d[1]) return detail::fail(m, DecodeStatus::reserved_bits, 1, d[1]);
      m.fault.code = static_cast<DeviceFault>(d[0]);
      m.fault.detail = get_u16(d + 2);
      m.fault.uptime_ms = get_u32(d + 4);
      return m;
    case FrameKind::sample: break;
  }
  return m;
}

// ---- encode ---------------------------------------------------------------------------
// Each returns false (and leaves `out` unspecified) for a value the protocol cannot carry.
constexpr Frame base_frame(const IdMap& ids, FrameKind k, std::uint8_t len) noexcept {
  Frame f;
  f.id = ids.id(k);
  f.len = len;
  return f;
}

constexpr bool encode(const IdMap& ids, const Setpoint& s, Frame& out) noexcept {
  if (!ids.valid()) return false;
  out = base_frame(ids, FrameKind::setpoint, 8);
  out.data[0] = s.seq;
  out.data[1] = s.enable ? setpoint_enable : 0;
  put_u16(&out.data[2], s.dac_code);
  return true;
}

constexpr bool encode_record(const SampleRecord& r, std::uint8_t* p) noexcept {
  if (r.status & kSampleReservedMask) return false;
  const bool invalid = (r.status & sample_sensor_invalid) != 0;
  if (invalid ? r.position_nm != kPositionInvalid : (r.position_nm < kPositionMinNm || r.position_nm > kPositionMaxNm))
    return false;
  p[0] = r.seq;
  p[1] = r.setpoint_seq;
  put_u16(p + 2, r.dac_code);
  put_i24(p + 4, r.position_nm);
  p[7] = r.status;
  return true;
}

// n records with consecutive sequence counters; classic: n == 1; FD: n in {1,2,3,4,6,8}
// (8 n must be a CAN FD length).
constexpr bool encode(const IdMap& ids, const SampleRecord* recs, std::size_t n, bool fd, Frame& out) noexcept {
  if (!ids.valid() || n == 0 || n > kMaxSamplesPerFrame || (!fd && n != 1) || !valid_fd_length(n * kSampleRecordLen))
    return false;
  out = base_frame(ids, FrameKind::sample, static_cast<std::uint8_t>(n * kSampleRecordLen));
  out.fd = fd;
  for (std::size_t i = 0; i < n; ++i) {
    if (i > 0 && recs[i].seq != static_cast<std::uint8_t>(recs[i - 1].seq + 1)) return false;
    if (!encode_record(recs[i], &out.data[i * kSampleRecordLen])) return false;
  }
  return true;
}

constexpr bool encode(const IdMap& ids, const Heartbeat& h, Frame& out) noexcept {
  if (!ids.valid() || static_cast<std::uint8_t>(h.state) > kDeviceStateMax || h.fault_code > kDeviceFaultMax ||
      ((h.state == DeviceState::faulted) != (h.fault_code != 0)))
    return false;
  out = base_frame(ids, FrameKind::heartbeat, 8);
  out.data[0] = static_cast<std::uint8_t>(h.state);
  out.data[1] = h.fault_code;
  put_u32(&out.data[4], h.uptime_ms);
  return true;
}

constexpr bool encode(const IdMap& ids, const FaultReport& r, Frame& out) noexcept {
  const auto c = static_cast<std::uint8_t>(r.code);
  if (!ids.valid() || c == 0 || c > kDeviceFaultMax) return false;
  out = base_frame(ids, FrameKind::fault, 8);
  out.data[0] = c;
  put_u16(&out.data[2], r.detail);
  put_u32(&out.data[4], r.uptime_ms);
  return true;
}

// ---- sequence counters -----------------------------------------------------------------
// d = (seq - (last + 1)) mod 256: 0 in order; 1..127 a gap of d lost; 255 the same as the
// last (duplicate); 128..254 behind the last (stale, e.g. a reordered or replayed frame).
enum class SeqStatus : std::uint8_t { first, in_order, gap, duplicate, stale };
constexpr const char* seq_status_name(SeqStatus s) noexcept {
  switch (s) {
    case SeqStatus::first: return "first";
    case SeqStatus::in_order: return "in_order";
    case SeqStatus::gap: return "gap";
    case SeqStatus::duplicate: return "duplicate";
    case SeqStatus::stale: return "stale";
  }
  return "unknown";
}
struct SeqCheck {
  SeqStatus status = SeqStatus::first;
  std::uint8_t missing = 0;  // gap: frames lost in between
};

class SequenceTracker {
 public:
  constexpr SeqCheck check(std::uint8_t seq) const noexcept {
    if (!have_) return {SeqStatus::first, 0};
    const auto d = static_cast<std::uint8_t>(seq - static_cast<std::uint8_t>(last_ + 1));
    if (d == 0) return {SeqStatus::in_order, 0};
    if (d < 128) return {SeqStatus::gap, d};
    if (d == 255) return {SeqStatus::duplicate, 0};
    return {SeqStatus::stale, 0};
  }
  // Takes seq as the newest (after check() said first, in_order or gap).
  constexpr void accept(std::uint8_t seq) noexcept {
    have_ = true;
    last_ = seq;
  }
  constexpr void reset() noexcept { have_ = false; }
  constexpr bool has_last() const noexcept { return have_; }
  constexpr std::uint8_t last() const noexcept { return last_; }

 private:
  bool have_ = false;
  std::uint8_t last_ = 0;
};

// ---- scales ----------------------------------------------------------------------------
// D/A: code 0..65535 spans [dac_min_v, dac_max_v] linearly; volts round to nearest and
// clamp. NaN gives 0 here, so a caller must refuse non-finite volts first (CanDriver::write
// returns error for them).
constexpr std::uint32_t kDacMaxCode = 65535;
inline std::uint16_t dac_code_for(double volts, double dac_min_v, double dac_max_v) noexcept {
  const double c = (volts - dac_min_v) / (dac_max_v - dac_min_v) * static_cast<double>(kDacMaxCode);
  if (!(c >= 0.0)) return 0;  // also NaN
  if (c >= static_cast<double>(kDacMaxCode)) return static_cast<std::uint16_t>(kDacMaxCode);
  return static_cast<std::uint16_t>(c + 0.5);
}
constexpr double dac_volts(std::uint16_t code, double dac_min_v, double dac_max_v) noexcept {
  return dac_min_v + static_cast<double>(code) * (dac_max_v - dac_min_v) / static_cast<double>(kDacMaxCode);
}
// Position: signed nanometres; micrometres round to nearest. false: out of range / NaN.
inline bool position_nm_for(double um, std::int32_t& out) noexcept {
  const double nm = um * 1000.0;
  if (!(nm > static_cast<double>(kPositionMinNm) - 0.5 && nm < static_cast<double>(kPositionMaxNm) + 0.5)) return false;
  const double r = nm < 0 ? -static_cast<double>(static_cast<std::int64_t>(-nm + 0.5))
                          : static_cast<double>(static_cast<std::int64_t>(nm + 0.5));
  out = static_cast<std::int32_t>(r);
  return true;
}
constexpr double position_um(std::int32_t nm) noexcept { return static_cast<double>(nm) * 1e-3; }

}  // namespace pihyst::can
