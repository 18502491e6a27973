#pragma once
// SocketCAN transports for the CAN protocol (docs/can-protocol.md "Transports"):
//   can:IFNAME  a raw AF_CAN socket bound to the interface
//   unix:PATH   an AF_UNIX SOCK_SEQPACKET socket, one struct can_frame (16 B) or
//               struct canfd_frame (72 B) per record, standing in for an interface
// and the conversion between those records and can::Frame. Opening, binding and
// listening are not real-time and throw DriverError; the record conversions are
// noexcept and allocate nothing.
#include <cstddef>
#include <cstdint>
#include <string>

#include "pihyst/can/can_protocol.hpp"
#include "pihyst/driver/driver.hpp"
#include "pihyst/driver/stop_token.hpp"

namespace pihyst::can {

enum class TransportKind : std::uint8_t { can, unix_seqpacket };

struct TransportSpec {
  TransportKind kind = TransportKind::unix_seqpacket;
  std::string name;  // interface name or socket path
};

// "can:IFNAME" or "unix:PATH"; throws ConfigError naming `field` and the value.
TransportSpec parse_transport(const std::string& text, const std::string& field = "backend.can.transport");

// true if this kernel can open an AF_CAN raw socket; else false and `why` says why.
bool socketcan_available(std::string& why);

// Raw SocketCAN socket on an interface: CAN_RAW_FILTER on the given identifiers,
// CAN_RAW_FD_FRAMES if fd, error frames (CAN_RAW_ERR_FILTER) if err_frames,
// SO_TIMESTAMPNS. Throws DriverError (also where the kernel has no AF_CAN).
int open_can_raw(const std::string& ifname, bool fd, const std::uint32_t* ids, std::size_t n_ids, bool err_frames);

// Connects to a unix:PATH listener, retrying for up to timeout_s while it is not there
// yet (ENOENT, ECONNREFUSED) or its backlog is full (EAGAIN: the connect never blocks).
// Enables SO_TIMESTAMPNS; the descriptor returned is blocking. Throws DriverError, or
// driver::StopRequested within one StopToken slice of `stop` being requested.
int connect_unix_seqpacket(const std::string& path, double timeout_s, const driver::StopToken* stop = nullptr);

// Listens on a unix:PATH (a stale socket file at PATH is replaced). Throws DriverError.
int listen_unix_seqpacket(const std::string& path);

// Record sizes on the wire (Linux struct can_frame / struct canfd_frame).
constexpr std::size_t kCanRecordSize = 16;
constexpr std::size_t kCanFdRecordSize = 72;

// A received record -> Frame. false: the record's size is neither 16 nor (if fd) 72.
bool frame_from_record(const void* rec, std::size_t n, bool fd, can::Frame& out) noexcept;
// Frame -> record in buf (>= 72 bytes); returns its size (16 classic, 72 FD).
std::size_t record_from_frame(const can::Frame& f, void* buf) noexcept;

// The raw identifier word of an error frame (can_id & CAN_ERR_MASK) is Frame::id; these
// classify it (linux/can/error.h) together with the frame's data.
enum class CanErrorClass : std::uint8_t { fatal_bus_off, fatal_controller, fatal_tx_timeout, counted };
CanErrorClass classify_error_frame(const can::Frame& f) noexcept;

}  // namespace pihyst::can
