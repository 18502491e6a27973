// libFuzzer target: the CAN frame decoder (can_protocol.hpp) and the record conversion
// of the transports (can_socket.hpp). Input: byte 0 flags (bit0 fd, bit1 extended,
// bit2 rtr, bit3 error, bit4 FD accepted), bytes 1-2 identifier (LE), byte 3 length,
// then the payload; the whole input is also offered as a received socket record.
// Any frame either decodes to a message that re-encodes to the same bytes, or is
// refused with a status; nothing reads past the frame.
#include <cstddef>
#include <cstdint>
#include <cstring>

#include <pihyst/can/can_protocol.hpp>
#include <pihyst/can/can_socket.hpp>

namespace can = pihyst::can;

namespace {

void check(const can::Frame& f, bool fd_ok) {
  const can::IdMap ids(0x100);
  const can::Message m = can::decode(f, ids, fd_ok);
  if (m.status != can::DecodeStatus::ok) return;
  can::Frame g;
  bool enc = false;
  switch (m.kind) {
    case can::FrameKind::setpoint: enc = can::encode(ids, m.setpoint, g); break;
    case can::FrameKind::heartbeat: enc = can::encode(ids, m.heartbeat, g); break;
    case can::FrameKind::fault: enc = can::encode(ids, m.fault, g); break;
    case can::FrameKind::sample: {
      if (m.samples.count == 0 || m.samples.count > can::kMaxSamplesPerFrame) __builtin_trap();
      enc = can::encode(ids, m.samples.rec.data(), m.samples.count, f.fd, g);
      can::SequenceTracker t;
      for (std::size_t i = 0; i < m.samples.count; ++i) {
        const can::SeqCheck c = t.check(m.samples.rec[i].seq);
        if (i > 0 && c.status != can::SeqStatus::in_order) __builtin_trap();  // consecutive within a frame
        t.accept(m.samples.rec[i].seq);
      }
      break;
    }
  }
  if (!enc) __builtin_trap();  // everything accepted must be encodable
  if (g.id != f.id || g.len != f.len || g.fd != f.fd) __builtin_trap();
  if (std::memcmp(g.data.data(), f.data.data(), f.len) != 0) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size >= 4) {
    can::Frame f;
    f.fd = data[0] & 1;
    f.extended = data[0] & 2;
    f.rtr = data[0] & 4;
    f.error = data[0] & 8;
    f.id = static_cast<std::uint32_t>(data[1] | (data[2] << 8));
    f.len = data[3];
    const std::size_t n = size - 4 < can::kFdMaxLen ? size - 4 : can::kFdMaxLen;
    std::memcpy(f.data.data(), data + 4, n);
    check(f, (data[0] & 16) != 0);
  }
  can::Frame r;
  for (bool fd : {false, true})
    if (pihyst::can::frame_from_record(data, size, fd, r)) {
      check(r, fd);
      unsigned char back[pihyst::can::kCanFdRecordSize];
      (void)pihyst::can::record_from_frame(r, back);
    }
  return 0;
}
