#pragma once
// iio-sim's server: the text protocol of iiod (libiio 0.24's network backend) on TCP,
// for one context of two devices (plant_device.hpp), a channel per axis each:
//   iio:device0 "pihyst-dac"  output voltage0..voltage{A-1}, le:u16/16>>0, attributes raw, scale, offset
//   iio:device1 "pihyst-adc"  input voltage0..voltage{A-1},  le:u16/16>>0, attributes raw, scale, offset
// A buffer holds the channels its OPEN's mask enables, in index order.
// Commands, one per line (CR LF or LF), answered as iiod answers them (an integer line,
// negative errno on failure, then the payload): VERSION, PRINT (the context XML), ZPRINT
// (refused, -EINVAL, so the client falls back to PRINT), TIMEOUT, OPEN dev n mask
// [CYCLIC], CLOSE, READ / WRITE of device and channel attributes, READBUF (answered with
// a sample once one newer than the last sent exists), WRITEBUF (each sample written
// advances the plant), GETTRIG (-ENOENT: no trigger), SETTRIG, SET dev BUFFERS_COUNT, EXIT.
// One thread, poll() over the listener and the connections; a pending READBUF waits for
// the next D/A sample without blocking anything else.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "pihyst/driver/driver.hpp"
#include "plant_device.hpp"

namespace pihyst::iio_sim {

constexpr const char* kDacId = "iio:device0";
constexpr const char* kAdcId = "iio:device1";

class IiodServer {
 public:
  // stall_after: stop answering A/D reads after this many samples a session (0: never),
  // so that a host sees a read time-out mid-run.
  IiodServer(PlantDevices& dev, std::uint64_t stall_after) : dev_(dev), stall_after_(stall_after) {}
  ~IiodServer() {
    for (auto& c : conns_) ::close(c->fd);
    if (lsock_ >= 0) ::close(lsock_);
  }

  // Listens on 127.0.0.1:port (0: a free port); returns the port. Throws DriverError.
  int listen_on(int port) {
    lsock_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (lsock_ < 0) throw driver::DriverError(std::string("socket: ") + std::strerror(errno));
    const int one = 1;
    ::setsockopt(lsock_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::bind(lsock_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0)
      throw driver::DriverError("--port " + std::to_string(port) + ": cannot listen on 127.0.0.1:" + std::to_string(port) +
                                ": " + std::strerror(errno));
    if (::listen(lsock_, 16) != 0) throw driver::DriverError(std::string("listen: ") + std::strerror(errno));
    socklen_t n = sizeof a;
    ::getsockname(lsock_, reinterpret_cast<sockaddr*>(&a), &n);
    return ntohs(a.sin_port);
  }

  // One round of poll (at most timeout_ms) and the work it found.
  void step(int timeout_ms) {
    std::vector<pollfd> p;
    p.push_back({lsock_, POLLIN, 0});
    for (auto& c : conns_) p.push_back({c->fd, POLLIN, 0});
    const int r = ::poll(p.data(), p.size(), timeout_ms);
    if (r < 0) return;  // EINTR: the caller checks its stop flag
    if (p[0].revents & POLLIN) {
      const int fd = ::accept4(lsock_, nullptr, nullptr, SOCK_CLOEXEC);
      if (fd >= 0) {
        const int one = 1;
        ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
        conns_.push_back(std::make_unique<Conn>());
        conns_.back()->fd = fd;
        ++connections;
      }
    }
    for (std::size_t i = 1; i < p.size(); ++i) {
      if (!(p[i].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      Conn& c = *conns_[i - 1];
      char buf[4096];
      const ssize_t n = ::recv(c.fd, buf, sizeof buf, MSG_DONTWAIT);
      if (n <= 0) {
        if (n < 0 && (errno == EAGAIN || errno == EINTR)) continue;
        c.dead = true;
        continue;
      }
      c.in.append(buf, static_cast<std::size_t>(n));
      process(c);
    }
    for (auto& c : conns_) serve_pending_read(*c);
    for (auto it = conns_.begin(); it != conns_.end();) {
      if ((*it)->dead) {
        close_conn(**it);
        it = conns_.erase(it);
      } else {
        ++it;
      }
    }
  }

  void set_sampling_frequency(double hz) { sampling_hz_ = hz; }

  std::uint64_t connections = 0, commands = 0, refused = 0;

 private:
  struct Conn {
    int fd = -1;
    std::string in;
    bool dead = false;
    std::string opened;           // the device this connection's buffer is open on ("" none)
    std::vector<std::size_t> enabled;  // its channels (the OPEN's mask), in index order
    std::string mask;             // the mask as iiod prints it
    std::size_t payload = 0;      // bytes still to come for a WRITE or WRITEBUF
    enum class Payload : std::uint8_t { none, attr, buffer } kind = Payload::none;
    std::string attr_target;      // WRITE: "dev|OUTPUT|chan|attr"
    std::size_t payload_len = 0;
    std::string payload_data;
    std::size_t read_left = 0;    // READBUF bytes still to send
    bool read_mask_sent = false;
  };

  void send_all(Conn& c, const void* data, std::size_t n) {
    const char* p = static_cast<const char*>(data);
    while (n > 0 && !c.dead) {
      const ssize_t w = ::send(c.fd, p, n, MSG_NOSIGNAL);
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0) {
        c.dead = true;
        return;
      }
      p += w;
      n -= static_cast<std::size_t>(w);
    }
  }
  void say(Conn& c, const std::string& s) { send_all(c, s.data(), s.size()); }
  void value(Conn& c, long v) { say(c, std::to_string(v) + "\n"); }

  void close_conn(Conn& c) {
    if (c.opened == kAdcId) dev_.end_session();
    ::close(c.fd);
  }

  // Attribute values in full precision (the kernel prints 9 decimals; more here so that
  // a host's volts -> code conversion meets the simulated plant's at every code, ties too).
  static std::string number(double v) {
    char b[64];
    std::snprintf(b, sizeof b, "%.17g", v);
    return b;
  }

  std::string xml() const {
    std::string x =
        "<?xml version=\"1.0\" encoding=\"utf-8\"?><!DOCTYPE context [<!ELEMENT context (device | "
        "context-attribute)*><!ELEMENT context-attribute EMPTY><!ELEMENT device (channel | attribute | "
        "debug-attribute | buffer-attribute)*><!ELEMENT channel (scan-element?, attribute*)><!ELEMENT attribute "
        "EMPTY><!ELEMENT scan-element EMPTY><!ELEMENT debug-attribute EMPTY><!ELEMENT buffer-attribute EMPTY><!ATTLIST "
        "context name CDATA #REQUIRED version-major CDATA #REQUIRED version-minor CDATA #REQUIRED version-git CDATA "
        "#REQUIRED description CDATA #IMPLIED><!ATTLIST context-attribute name CDATA #REQUIRED value CDATA "
        "#REQUIRED><!ATTLIST device id CDATA #REQUIRED name CDATA #IMPLIED label CDATA #IMPLIED><!ATTLIST channel id "
        "CDATA #REQUIRED type (input|output) #REQUIRED name CDATA #IMPLIED><!ATTLIST scan-element index CDATA "
        "#REQUIRED format CDATA #REQUIRED scale CDATA #IMPLIED><!ATTLIST attribute name CDATA #REQUIRED filename CDATA "
        "#IMPLIED><!ATTLIST debug-attribute name CDATA #REQUIRED><!ATTLIST buffer-attribute name CDATA #REQUIRED>]>";
    x += "<context name=\"network\" version-major=\"0\" version-minor=\"24\" version-git=\"iio-sim\" "
         "description=\"pihyst iio-sim: a simulated piezo plant between a D/A and an A/D\">";
    x += "<context-attribute name=\"iio-sim,plant\" value=\"pihyst SimPlant\" />";
    auto device = [&](const char* id, const char* name, const char* dir, const char* prefix,
                      const std::vector<Channel16>& chans) {
      x += std::string("<device id=\"") + id + "\" name=\"" + name + "\">";
      for (std::size_t i = 0; i < chans.size(); ++i) {
        const std::string v = "voltage" + std::to_string(i);
        x += "<channel id=\"" + v + "\" type=\"" + dir + "\"><scan-element index=\"" + std::to_string(i) +
             "\" format=\"le:u16/16&gt;&gt;0\" scale=\"" + number(chans[i].scale_mv()) + "\" />";
        for (const char* a : {"raw", "scale", "offset"})
          x += std::string("<attribute name=\"") + a + "\" filename=\"" + prefix + "_" + v + "_" + a + "\" />";
        x += "</channel>";
      }
      x += "<attribute name=\"sampling_frequency\" /></device>";
    };
    device(kDacId, "pihyst-dac", "output", "out", dev_.dac);
    device(kAdcId, "pihyst-adc", "input", "in", dev_.adc);
    return x + "</context>";
  }

  static bool known_device(const std::string& id) {
    return id == kDacId || id == kAdcId || id == "pihyst-dac" || id == "pihyst-adc";
  }
  static std::string device_id(const std::string& id) {
    if (id == "pihyst-dac") return kDacId;
    if (id == "pihyst-adc") return kAdcId;
    return id;
  }

  // "voltage<i>": i; anything else: no channel (past every index).
  static std::size_t channel_index(const std::string& chan) {
    if (chan.rfind("voltage", 0) != 0 || chan.size() == 7 || chan.size() > 9) return static_cast<std::size_t>(-1);
    for (std::size_t i = 7; i < chan.size(); ++i)
      if (chan[i] < '0' || chan[i] > '9') return static_cast<std::size_t>(-1);
    return static_cast<std::size_t>(std::stoul(chan.substr(7)));
  }

  // An OPEN's channel mask (hex, as libiio sends it: 32-bit words, the first the most
  // significant) as the channels it enables; false when it names none or one past the device's.
  bool parse_mask(const std::string& m, std::vector<std::size_t>& enabled) const {
    enabled.clear();
    if (m.empty() || m.size() % 8 != 0) return false;
    const std::size_t words = m.size() / 8;
    for (std::size_t w = 0; w < words; ++w) {
      const std::string part = m.substr(m.size() - 8 * (w + 1), 8);
      char* end = nullptr;
      const unsigned long bits = std::strtoul(part.c_str(), &end, 16);
      if (!end || *end != '\0') return false;
      for (std::size_t b = 0; b < 32; ++b)
        if (bits & (1ul << b)) enabled.push_back(32 * w + b);
    }
    if (enabled.empty()) return false;
    for (std::size_t i : enabled)
      if (i >= dev_.axes()) return false;
    return true;
  }

  // The value of an attribute, or false when there is none.
  bool attr(const std::string& dev, const std::string& dir, const std::string& chan, const std::string& name,
            std::string& out) const {
    const bool dac = dev == kDacId;
    if (dir.empty()) {  // a device attribute
      if (name != "sampling_frequency") return false;
      out = number(sampling_hz_);
      return true;
    }
    const std::size_t a = channel_index(chan);
    if (a >= dev_.axes() || dir != (dac ? "OUTPUT" : "INPUT")) return false;
    const Channel16& ch = dac ? dev_.dac[a] : dev_.adc[a];
    if (name == "raw") out = std::to_string(dac ? dev_.dac_code(a) : dev_.adc_code(a));
    else if (name == "scale") out = number(ch.scale_mv());
    else if (name == "offset") out = number(ch.offset_codes());
    else return false;
    return true;
  }

  void process(Conn& c) {
    for (;;) {
      if (c.dead) return;
      if (c.kind != Conn::Payload::none) {
        const std::size_t take = std::min(c.payload, c.in.size());
        c.payload_data.append(c.in, 0, take);
        c.in.erase(0, take);
        c.payload -= take;
        if (c.payload > 0) return;
        finish_payload(c);
        continue;
      }
      const auto nl = c.in.find('\n');
      if (nl == std::string::npos) return;
      std::string line = c.in.substr(0, nl);
      c.in.erase(0, nl + 1);
      if (!line.empty() && line.back() == '\r') line.pop_back();
      command(c, line);
    }
  }

  void finish_payload(Conn& c) {
    const Conn::Payload kind = c.kind;
    c.kind = Conn::Payload::none;
    if (kind == Conn::Payload::buffer) {
      // samples of the enabled channels' 2-byte codes, each sample one period of every plant
      const std::size_t step = 2 * c.enabled.size();
      std::vector<std::uint16_t> codes(c.enabled.size());
      for (std::size_t i = 0; step > 0 && i + step <= c.payload_data.size(); i += step) {
        for (std::size_t k = 0; k < c.enabled.size(); ++k) {
          const auto lo = static_cast<unsigned char>(c.payload_data[i + 2 * k]);
          const auto hi = static_cast<unsigned char>(c.payload_data[i + 2 * k + 1]);
          codes[k] = static_cast<std::uint16_t>(lo | (hi << 8));
        }
        dev_.write_dac(c.enabled, codes.data());
      }
      value(c, static_cast<long>(c.payload_len));
    } else {
      // Attribute writes: sampling_frequency is kept; the scaling is the hardware's.
      if (c.attr_target == "sampling_frequency") {
        sampling_hz_ = std::strtod(c.payload_data.c_str(), nullptr);
        value(c, static_cast<long>(c.payload_len));
      } else {
        ++refused;
        value(c, -EACCES);
      }
    }
    c.payload_data.clear();
  }

  void command(Conn& c, const std::string& line) {
    std::vector<std::string> w;
    std::istringstream in(line);
    for (std::string t; in >> t;) w.push_back(t);
    if (w.empty()) return;
    ++commands;
    const std::string& cmd = w[0];
    if (cmd == "EXIT") {
      c.dead = true;
    } else if (cmd == "VERSION") {
      say(c, "0.24.iio-sim\n");
    } else if (cmd == "PRINT") {
      const std::string x = xml();
      say(c, std::to_string(x.size()) + "\n" + x + "\n");
    } else if (cmd == "ZPRINT") {
      value(c, -EINVAL);
    } else if (cmd == "TIMEOUT" && w.size() == 2) {
      value(c, 0);
    } else if (cmd == "OPEN" && (w.size() == 4 || w.size() == 5)) {
      const std::string id = device_id(w[1]);
      if (!known_device(id)) value(c, -ENODEV);
      else if (w.size() == 5 && w[4] == "CYCLIC") value(c, -ENOSYS);  // one sample a period, never a cyclic buffer
      else if (!c.opened.empty()) value(c, -EBUSY);
      else if (!parse_mask(w[3], c.enabled)) value(c, -EINVAL);
      else {
        c.opened = id;
        c.mask = w[3];
        if (id == kAdcId) {
          dev_.start_session();
          sent_seq_ = dev_.adc_seq() - 1;  // the session's first sample is due
          session_reads_ = 0;
        }
        value(c, 0);
      }
    } else if (cmd == "CLOSE" && w.size() == 2) {
      const std::string id = device_id(w[1]);
      if (c.opened != id) value(c, -EBADF);
      else {
        if (id == kAdcId) dev_.end_session();
        c.opened.clear();
        value(c, 0);
      }
    } else if (cmd == "READ" && w.size() >= 2) {
      const std::string id = device_id(w[1]);
      std::string dir, chan, name, out;
      if (w.size() == 3) name = w[2];
      else if (w.size() == 5 && (w[2] == "INPUT" || w[2] == "OUTPUT")) dir = w[2], chan = w[3], name = w[4];
      if (!known_device(id)) value(c, -ENODEV);
      else if (name.empty() || !attr(id, dir, chan, name, out)) value(c, -ENOENT);
      else say(c, std::to_string(out.size()) + "\n" + out + "\n");
    } else if (cmd == "WRITE" && (w.size() == 4 || w.size() == 6)) {
      const std::string id = device_id(w[1]);
      c.payload_len = static_cast<std::size_t>(std::strtoul(w.back().c_str(), nullptr, 10));
      c.payload = c.payload_len;
      c.attr_target = w.size() == 4 ? w[2] : id + "|" + w[2] + "|" + w[3] + "|" + w[4];
      c.kind = Conn::Payload::attr;
    } else if (cmd == "READBUF" && w.size() == 3) {
      const std::string id = device_id(w[1]);
      if (c.opened != id || id != kAdcId) value(c, -EBADF);
      else {
        c.read_left = static_cast<std::size_t>(std::strtoul(w[2].c_str(), nullptr, 10));
        c.read_mask_sent = false;
        serve_pending_read(c);
      }
    } else if (cmd == "WRITEBUF" && w.size() == 3) {
      const std::string id = device_id(w[1]);
      if (c.opened != id || id != kDacId) value(c, -EBADF);
      else {
        value(c, 0);
        c.payload_len = static_cast<std::size_t>(std::strtoul(w[2].c_str(), nullptr, 10));
        c.payload = c.payload_len;
        c.kind = Conn::Payload::buffer;
      }
    } else if (cmd == "GETTRIG" && w.size() == 2) {
      value(c, known_device(device_id(w[1])) ? -ENOENT : -ENODEV);
    } else if (cmd == "SETTRIG") {
      value(c, -ENOENT);
    } else if (cmd == "SET" && w.size() == 4 && w[2] == "BUFFERS_COUNT") {
      value(c, known_device(device_id(w[1])) ? 0 : -ENODEV);
    } else {
      ++refused;
      value(c, -EINVAL);
    }
  }

  // A READBUF in progress: one 2-byte sample per chunk, each a sample newer than the
  // last one sent (the first chunk carries the channel mask, as iiod sends it).
  void serve_pending_read(Conn& c) {
    const std::size_t size = 2 * c.enabled.size();  // one sample of the enabled channels
    while (size > 0 && c.read_left >= size && !c.dead && dev_.in_session() && dev_.adc_seq() > sent_seq_) {
      if (stall_after_ > 0 && session_reads_ >= stall_after_) return;  // a stalled converter
      say(c, std::to_string(size) + "\n");
      if (!c.read_mask_sent) {
        say(c, c.mask + "\n");
        c.read_mask_sent = true;
      }
      unsigned char b[2 * 32];
      for (std::size_t k = 0; k < c.enabled.size() && k < 32; ++k) {
        const std::uint16_t code = dev_.adc_code(c.enabled[k]);
        b[2 * k] = static_cast<unsigned char>(code & 0xFF);
        b[2 * k + 1] = static_cast<unsigned char>(code >> 8);
      }
      send_all(c, b, size);
      sent_seq_ = dev_.adc_seq();
      ++session_reads_;
      c.read_left -= size;
    }
  }

  PlantDevices& dev_;
  std::uint64_t stall_after_ = 0;
  int lsock_ = -1;
  std::vector<std::unique_ptr<Conn>> conns_;
  std::uint64_t sent_seq_ = 0, session_reads_ = 0;
  double sampling_hz_ = 1000.0;
};

}  // namespace pihyst::iio_sim
