#include "pihyst/can/can_socket.hpp"

#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <vector>
#include <thread>

#include "pihyst/driver/config_error.hpp"

namespace pihyst::can {
namespace {

static_assert(sizeof(can_frame) == kCanRecordSize, "struct can_frame is 16 bytes");
static_assert(sizeof(canfd_frame) == kCanFdRecordSize, "struct canfd_frame is 72 bytes");

std::string errno_text(int e) { return std::strerror(e); }

void enable_timestamps(int fd) {
  const int on = 1;
  (void)setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on);  // best effort: read() falls back to the clock
}

sockaddr_un unix_address(const std::string& path) {
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  if (path.empty() || path.size() >= sizeof a.sun_path)
    throw driver::DriverError("unix:" + path + ": a socket path must have 1 to " + std::to_string(sizeof a.sun_path - 1) +
                      " characters");
  std::memcpy(a.sun_path, path.c_str(), path.size() + 1);
  return a;
}

}  // namespace

TransportSpec parse_transport(const std::string& text, const std::string& field) {
  TransportSpec s;
  auto bad = [&](const std::string& why) { throw driver::ConfigError(field, "\"" + text + "\"", why); };
  if (text.rfind("can:", 0) == 0) {
    s.kind = TransportKind::can;
    s.name = text.substr(4);
    if (s.name.empty() || s.name.size() >= IFNAMSIZ)
      bad("an interface name has 1 to " + std::to_string(IFNAMSIZ - 1) + " characters");
    for (char c : s.name)
      if (c == '/' || c == ':' || c <= ' ') bad("not an interface name");
  } else if (text.rfind("unix:", 0) == 0) {
    s.kind = TransportKind::unix_seqpacket;
    s.name = text.substr(5);
    if (s.name.empty() || s.name.size() >= sizeof(sockaddr_un{}.sun_path))
      bad("a socket path has 1 to " + std::to_string(sizeof(sockaddr_un{}.sun_path) - 1) + " characters");
  } else {
    bad("must be \"can:IFNAME\" (SocketCAN) or \"unix:PATH\" (AF_UNIX SOCK_SEQPACKET, e.g. ffcan-sim)");
  }
  return s;
}

bool socketcan_available(std::string& why) {
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) {
    why = "socket(AF_CAN, SOCK_RAW, CAN_RAW) failed: " + errno_text(errno) + " (this kernel has no SocketCAN)";
    return false;
  }
  ::close(fd);
  return true;
}

int open_can_raw(const std::string& ifname, bool fd, const std::uint32_t* ids, std::size_t n_ids, bool err_frames) {
  const std::string what = "can:" + ifname;
  const int s = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  if (s < 0)
    throw driver::DriverError(what + ": socket(AF_CAN, SOCK_RAW, CAN_RAW) failed: " + errno_text(errno) +
                      (errno == EAFNOSUPPORT || errno == EPROTONOSUPPORT
                           ? " (this kernel has no SocketCAN: load can/can-raw, or use unix:PATH with ffcan-sim)"
                           : ""));
  auto fail = [&](const std::string& step) {
    const int e = errno;
    ::close(s);
    throw driver::DriverError(what + ": " + step + " failed: " + errno_text(e));
  };
  const unsigned idx = if_nametoindex(ifname.c_str());
  if (idx == 0) fail("if_nametoindex (no such interface?)");
  std::vector<can_filter> filters;
  for (std::size_t i = 0; i < n_ids; ++i) filters.push_back(can_filter{ids[i], CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG});
  if (setsockopt(s, SOL_CAN_RAW, CAN_RAW_FILTER, filters.data(), static_cast<socklen_t>(filters.size() * sizeof(can_filter))))
    fail("setsockopt(CAN_RAW_FILTER)");
  if (err_frames) {
    const can_err_mask_t mask = CAN_ERR_TX_TIMEOUT | CAN_ERR_LOSTARB | CAN_ERR_CRTL | CAN_ERR_PROT | CAN_ERR_TRX |
                                CAN_ERR_ACK | CAN_ERR_BUSOFF | CAN_ERR_BUSERROR | CAN_ERR_RESTARTED;
    if (setsockopt(s, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &mask, sizeof mask)) fail("setsockopt(CAN_RAW_ERR_FILTER)");
  }
  if (fd) {
    const int on = 1;
    if (setsockopt(s, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on))
      fail("setsockopt(CAN_RAW_FD_FRAMES) (interface or kernel without CAN FD?)");
  }
  enable_timestamps(s);
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(idx);
  if (::bind(s, reinterpret_cast<sockaddr*>(&addr), sizeof addr)) fail("bind");
  return s;
}

int connect_unix_seqpacket(const std::string& path, double timeout_s, const driver::StopToken* stop) {
  const sockaddr_un a = unix_address(path);
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  for (;;) {
    if (stop) stop->check("unix:" + path + ": connecting");
    // non-blocking: a listener whose backlog is full answers EAGAIN instead of holding
    // connect() (and with it a stop request) until it accepts
    const int s = ::socket(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
    if (s < 0) throw driver::DriverError("unix:" + path + ": socket(AF_UNIX, SOCK_SEQPACKET) failed: " + errno_text(errno));
    if (::connect(s, reinterpret_cast<const sockaddr*>(&a), sizeof a) == 0) {
      const int fl = ::fcntl(s, F_GETFL);
      if (fl < 0 || ::fcntl(s, F_SETFL, fl & ~O_NONBLOCK) != 0) {
        const int e = errno;
        ::close(s);
        throw driver::DriverError("unix:" + path + ": fcntl(O_NONBLOCK) failed: " + errno_text(e));
      }
      enable_timestamps(s);
      return s;
    }
    const int e = errno;
    ::close(s);
    if ((e == ENOENT || e == ECONNREFUSED || e == EAGAIN || e == EINTR) && std::chrono::steady_clock::now() < until) {
      const double wait_s = 0.01;
      if (stop) (void)stop->sleep_for(wait_s);  // the check at the top ends the wait
      else std::this_thread::sleep_for(std::chrono::duration<double>(wait_s));
      continue;
    }
    throw driver::DriverError("unix:" + path + ": connect failed: " + errno_text(e) +
                      (e == ENOENT || e == ECONNREFUSED ? " (is ffcan-sim listening there?)" : ""));
  }
}

int listen_unix_seqpacket(const std::string& path) {
  const sockaddr_un a = unix_address(path);
  struct stat st {};
  if (::lstat(path.c_str(), &st) == 0) {
    if (!S_ISSOCK(st.st_mode)) throw driver::DriverError("unix:" + path + ": exists and is not a socket; not replacing it");
    ::unlink(path.c_str());
  }
  const int s = ::socket(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0);
  if (s < 0) throw driver::DriverError("unix:" + path + ": socket failed: " + errno_text(errno));
  if (::bind(s, reinterpret_cast<const sockaddr*>(&a), sizeof a) || ::listen(s, 1)) {
    const int e = errno;
    ::close(s);
    throw driver::DriverError("unix:" + path + ": bind/listen failed: " + errno_text(e));
  }
  return s;
}

bool frame_from_record(const void* rec, std::size_t n, bool fd, can::Frame& out) noexcept {
  canid_t id = 0;
  const std::uint8_t* data = nullptr;
  std::uint8_t len = 0;
  if (n == kCanRecordSize) {
    can_frame cf;
    std::memcpy(&cf, rec, sizeof cf);
    id = cf.can_id;
    len = cf.len;
    out.fd = false;
    data = static_cast<const std::uint8_t*>(rec) + offsetof(can_frame, data);
  } else if (n == kCanFdRecordSize && fd) {
    canfd_frame cf;
    std::memcpy(&cf, rec, sizeof cf);
    id = cf.can_id;
    len = cf.len;
    out.fd = true;
    data = static_cast<const std::uint8_t*>(rec) + offsetof(canfd_frame, data);
  } else {
    return false;
  }
  out.error = (id & CAN_ERR_FLAG) != 0;
  out.rtr = (id & CAN_RTR_FLAG) != 0;
  out.extended = (id & CAN_EFF_FLAG) != 0;
  out.id = out.error ? (id & CAN_ERR_MASK) : (id & CAN_EFF_MASK);  // a "standard" id > 0x7FF stays unknown
  out.len = len;
  const std::size_t cap = out.fd ? can::kFdMaxLen : can::kClassicMaxLen;
  out.data.fill(0);
  std::memcpy(out.data.data(), data, cap);  // all of the record's data bytes; len is checked by the codec
  return true;
}

std::size_t record_from_frame(const can::Frame& f, void* buf) noexcept {
  canid_t id = f.extended ? ((f.id & CAN_EFF_MASK) | CAN_EFF_FLAG) : (f.id & CAN_SFF_MASK);
  if (f.rtr) id |= CAN_RTR_FLAG;
  if (f.error) id = (f.id & CAN_ERR_MASK) | CAN_ERR_FLAG;
  if (f.fd) {
    canfd_frame cf{};
    cf.can_id = id;
    cf.len = f.len > CANFD_MAX_DLEN ? CANFD_MAX_DLEN : f.len;
    std::memcpy(cf.data, f.data.data(), CANFD_MAX_DLEN);
    std::memcpy(buf, &cf, sizeof cf);
    return sizeof cf;
  }
  can_frame cf{};
  cf.can_id = id;
  cf.len = f.len > CAN_MAX_DLEN ? CAN_MAX_DLEN : f.len;
  std::memcpy(cf.data, f.data.data(), CAN_MAX_DLEN);
  std::memcpy(buf, &cf, sizeof cf);
  return sizeof cf;
}

CanErrorClass classify_error_frame(const can::Frame& f) noexcept {
  if (f.id & CAN_ERR_BUSOFF) return CanErrorClass::fatal_bus_off;
  if (f.id & CAN_ERR_CRTL) return CanErrorClass::fatal_controller;
  if (f.id & CAN_ERR_TX_TIMEOUT) return CanErrorClass::fatal_tx_timeout;
  return CanErrorClass::counted;
}

}  // namespace pihyst::can
