// The SocketCAN driver over socketpair(AF_UNIX, SOCK_SEQPACKET) carrying struct
// can_frame / canfd_frame records (this kernel has no AF_CAN): time-outs, peer loss,
// bursts, sequence gaps, duplicates, malformed and error frames, read-back, EAGAIN,
// no allocation on the real-time path, and the loop's sensor time-out. The peer's
// frames are built byte by byte from docs/can-protocol.md, not with the codec.
#include <gtest/gtest.h>

#include <linux/can.h>
#include <linux/can/error.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <initializer_list>
#include <thread>
#include <vector>

#include <pihyst/can/can_driver.hpp>
#include <pihyst/can/can_socket.hpp>
#include <pihyst/ffctl/ffctl_config.hpp>
#include <pihyst/runtime/loop.hpp>

#include "allocation_counter.hpp"

using namespace pihyst::runtime;
using namespace pihyst::driver;
using namespace pihyst::can;
using namespace pihyst::ffctl;
using pihyst::test::g_allocations;

namespace {

constexpr double kPeriod = 0.01;

std::int64_t mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

// One sample record, per the document's table.
std::vector<std::uint8_t> record(int seq, int sp_seq, int dac, int nm, int status) {
  const auto u = static_cast<std::uint32_t>(nm) & 0xFFFFFFu;
  return {static_cast<std::uint8_t>(seq),        static_cast<std::uint8_t>(sp_seq),
          static_cast<std::uint8_t>(dac & 0xFF), static_cast<std::uint8_t>((dac >> 8) & 0xFF),
          static_cast<std::uint8_t>(u & 0xFF),   static_cast<std::uint8_t>((u >> 8) & 0xFF),
          static_cast<std::uint8_t>(u >> 16),    static_cast<std::uint8_t>(status)};
}

struct Pair {
  int peer = -1;
  std::unique_ptr<CanDriver> drv;
  explicit Pair(CanDriverConfig cfg = {}, bool activate = true, double period = kPeriod) {
    int sv[2];
    if (socketpair(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0, sv) != 0) throw std::runtime_error("socketpair");
    const int on = 1;
    setsockopt(sv[0], SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on);
    peer = sv[1];
    drv = std::make_unique<CanDriver>(sv[0], cfg);
    drv->configure(period);
    if (activate) drv->activate();
  }
  ~Pair() {
    if (peer >= 0) ::close(peer);
  }
  void send_classic(canid_t id, const std::vector<std::uint8_t>& data, int len = -1) const {
    can_frame f{};
    f.can_id = id;
    f.len = static_cast<std::uint8_t>(len < 0 ? static_cast<int>(data.size()) : len);
    std::memcpy(f.data, data.data(), std::min<std::size_t>(data.size(), 8));
    ASSERT_EQ(::send(peer, &f, sizeof f, 0), static_cast<ssize_t>(sizeof f));
  }
  void send_fd(canid_t id, const std::vector<std::uint8_t>& data) const {
    canfd_frame f{};
    f.can_id = id;
    f.len = static_cast<std::uint8_t>(data.size());
    std::memcpy(f.data, data.data(), data.size());
    ASSERT_EQ(::send(peer, &f, sizeof f, 0), static_cast<ssize_t>(sizeof f));
  }
  void send_sample(int seq, int nm, int sp_seq = 0, int dac = 0, int status = 0) const {
    send_classic(0x102, record(seq, sp_seq, dac, nm, status));
  }
  // The next set-point the driver sent, or false.
  bool recv_setpoint(can_frame& f) const {
    const ssize_t n = ::recv(peer, &f, sizeof f, MSG_DONTWAIT);
    return n == static_cast<ssize_t>(sizeof f);
  }
};

CanDriverConfig quiet_cfg() {
  CanDriverConfig c;
  c.heartbeat_timeout_s = 0.0;  // these tests send no heartbeats
  return c;
}

}  // namespace

TEST(CanDriver, ConfigValidationNamesTheField) {
  CanDriverConfig c;
  c.id_base = 0x7FD;
  try {
    c.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "backend.can.id_base");
    EXPECT_EQ(e.value(), "0x7FD");
    EXPECT_STREQ(e.what(),
                 "backend.can.id_base = 0x7FD: must be at most 0x7FC (2044): base + 3 must stay an 11-bit standard "
                 "identifier (<= 0x7FF)");
  }
  c = {};
  c.transport = "tcp:1234";
  EXPECT_THROW(c.validate(), ConfigError);
  c.transport = "can:";
  EXPECT_THROW(c.validate(), ConfigError);
  c.transport = "can:averyveryverylongname";  // > 15 characters
  EXPECT_THROW(c.validate(), ConfigError);
  c = {};
  c.dac_min_v = 2.0;
  c.dac_max_v = 1.5;
  try {
    c.validate();
    FAIL();
  } catch (const ConfigError& e) {  // both values: the one refused and the one it is compared with
    const std::string w = e.what();
    EXPECT_NE(w.find("backend.can.dac_max_v = 1.5"), std::string::npos) << w;
    EXPECT_NE(w.find("backend.can.dac_min_v = 2"), std::string::npos) << w;
  }
  c = quiet_cfg();
  c.timeout_s = 0.006;  // more than half of kPeriod
  int sv[2];
  ASSERT_EQ(socketpair(AF_UNIX, SOCK_SEQPACKET, 0, sv), 0);
  CanDriver d(sv[0], c);
  try {
    d.configure(kPeriod);
    FAIL();
  } catch (const DriverError& e) {
    EXPECT_NE(std::string(e.what()).find("backend.can.timeout_s"), std::string::npos) << e.what();
  }
  ::close(sv[1]);
}

TEST(CanDriver, ReadWaitsAtMostTheTimeoutThenNoData) {
  CanDriverConfig c = quiet_cfg();
  c.timeout_s = 0.002;
  Pair p(c);
  Reading r;
  const std::int64_t t0 = mono_ns();
  EXPECT_EQ(p.drv->read(t0, r), IoStatus::no_data);
  const std::int64_t dt = mono_ns() - t0;
  EXPECT_GE(dt, 2000000);     // it waited the whole time-out ...
  EXPECT_LT(dt, 2000000000);  // ... and then returned (generous: this VM has ms latency spikes)
  EXPECT_EQ(p.drv->counters().no_data_reads, 1u);
  // a sample that arrives during the wait is taken at once (a long period and wait,
  // so that a loaded machine cannot make the sender miss it)
  c.timeout_s = 0.4;
  Pair q(c, true, 1.0);
  std::thread late([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    q.send_sample(0, 1000);
  });
  const std::int64_t t1 = mono_ns();
  EXPECT_EQ(q.drv->read(t1, r), IoStatus::ok);
  EXPECT_LT(mono_ns() - t1, 300000000);  // returned when the sample came, not at the end of the wait
  late.join();
  EXPECT_DOUBLE_EQ(r.position_um, 1.0);
}

TEST(CanDriver, SampleIsDecodedWithItsKernelTimestamp) {
  Pair p(quiet_cfg());
  const std::int64_t before = mono_ns();
  p.send_sample(42, -1500, 0, 0, 0x01);  // -1.5 um, saturated
  const std::int64_t after = mono_ns();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  Reading r;
  const std::int64_t read_at = mono_ns();
  ASSERT_EQ(p.drv->read(mono_ns(), r), IoStatus::ok);
  EXPECT_DOUBLE_EQ(r.position_um, -1.5);
  EXPECT_EQ(r.flags, reading_saturated);
  // the receive time, on CLOCK_MONOTONIC, not the read time (>= 300 ms later); the
  // tolerance is for the realtime -> monotonic offset read() samples (preemption)
  EXPECT_GE(r.t_ns, before - 50000000);
  EXPECT_LE(r.t_ns, after + 50000000);
  EXPECT_LT(r.t_ns, read_at - 200000000);
  EXPECT_EQ(p.drv->read(mono_ns(), r), IoStatus::no_data);  // nothing new
}

TEST(CanDriver, SensorInvalidBitGivesNaN) {
  Pair p(quiet_cfg());
  p.send_sample(1, -0x800000, 0, 0, 0x10);
  Reading r;
  ASSERT_EQ(p.drv->read(mono_ns(), r), IoStatus::ok);
  EXPECT_TRUE(std::isnan(r.position_um));
}

TEST(CanDriver, WriteSendsSetpointsWithIncrementingSeqAndDisableFrame) {
  Pair p(quiet_cfg());
  for (int i = 0; i < 300; ++i) {  // past the 8-bit wrap
    ASSERT_EQ(p.drv->write(Command{0, 5.0}), IoStatus::ok) << i;
    can_frame f{};
    ASSERT_TRUE(p.recv_setpoint(f)) << i;
    EXPECT_EQ(f.can_id, 0x101u);
    EXPECT_EQ(f.len, 8);
    EXPECT_EQ(f.data[0], i % 256);  // wraps
    EXPECT_EQ(f.data[1], 0x01);     // enable
    EXPECT_EQ(f.data[2], 0x00);     // 5 V of 0-10 V: 32767.5 -> 32768 = 0x8000
    EXPECT_EQ(f.data[3], 0x80);
    for (int b = 4; b < 8; ++b) EXPECT_EQ(f.data[b], 0);
  }
  ASSERT_EQ(p.drv->write(Command{0, 12.0}), IoStatus::ok);  // clamps to full scale
  can_frame f{};
  ASSERT_TRUE(p.recv_setpoint(f));
  EXPECT_EQ(f.data[2], 0xFF);
  EXPECT_EQ(f.data[3], 0xFF);
  ASSERT_EQ(p.drv->disable_output(), IoStatus::ok);
  ASSERT_TRUE(p.recv_setpoint(f));
  EXPECT_EQ(f.data[0], 301 % 256);
  EXPECT_EQ(f.data[1], 0x00);  // the disable frame
  EXPECT_EQ(p.drv->counters().setpoints_sent, 302u);
}

TEST(CanDriver, BurstKeepsTheNewestAndCountsTheRest) {
  Pair p(quiet_cfg());
  for (int s = 0; s < 5; ++s) p.send_sample(s, 100 * (s + 1));
  Reading r;
  ASSERT_EQ(p.drv->read(mono_ns(), r), IoStatus::ok);
  EXPECT_DOUBLE_EQ(r.position_um, 0.5);
  const CanCounters& c = p.drv->counters();
  EXPECT_EQ(c.samples_accepted, 5u);
  EXPECT_EQ(c.superseded, 4u);
  EXPECT_EQ(c.bursts, 1u);
  EXPECT_EQ(c.samples_used, 1u);
  EXPECT_EQ(c.seq_gaps, 0u);
}

TEST(CanDriver, SequenceGapsAreCountedAndTheSampleTaken) {
  Pair p(quiet_cfg());
  Reading r;
  p.send_sample(254, 10);
  ASSERT_EQ(p.drv->read(mono_ns(), r), IoStatus::ok);
  p.send_sample(2, 20);  // 255, 0, 1 lost across the wrap
  ASSERT_EQ(p.drv->read(mono_ns(), r), IoStatus::ok);
  EXPECT_DOUBLE_EQ(r.position_um, 0.02);
  EXPECT_EQ(p.drv->counters().seq_gaps, 1u);
  EXPECT_EQ(p.drv->counters().samples_lost, 3u);
}

TEST(CanDriver, DuplicateAndStaleSamplesAreRefused) {
  Pair p(quiet_cfg());
  Reading r;
  p.send_sample(7, 700);
  ASSERT_EQ(p.drv->read(mono_ns(), r), IoStatus::ok);
  p.send_sample(7, 999);  // duplicate
  p.send_sample(6, 999);  // behind
  EXPECT_EQ(p.drv->read(mono_ns(), r), IoStatus::no_data);
  EXPECT_EQ(p.drv->counters().duplicates, 1u);
  EXPECT_EQ(p.drv->counters().stale, 1u);
  p.send_sample(8, 800);
  ASSERT_EQ(p.drv->read(mono_ns(), r), IoStatus::ok);
  EXPECT_DOUBLE_EQ(r.position_um, 0.8);
}

TEST(CanDriver, MalformedFramesAreCountedNeverData) {
  Pair p(quiet_cfg());
  p.send_classic(0x102, record(0, 0, 0, 5, 0), 7);                    // wrong length
  p.send_classic(0x104, record(0, 0, 0, 5, 0));                       // unknown id
  p.send_classic(0x102, record(0, 0, 0, 5, 0x80));                    // reserved status bit
  p.send_classic(0x102 | CAN_EFF_FLAG, record(0, 0, 0, 5, 0));        // extended id
  p.send_classic(0x102, record(0, 0, 0, -0x800000, 0));               // invalid marker without its bit
  p.send_fd(0x102, record(0, 0, 0, 5, 0));                            // FD record on a classic link
  const std::uint8_t junk[20] = {};
  ASSERT_EQ(::send(p.peer, junk, sizeof junk, 0), 20);                 // no record size
  Reading r;
  EXPECT_EQ(p.drv->read(mono_ns(), r), IoStatus::no_data);
  const CanCounters& c = p.drv->counters();
  EXPECT_EQ(c.frames_rx, 7u);
  EXPECT_EQ(c.malformed, 7u);
  EXPECT_EQ(c.bad_record_size, 2u);
  using S = pihyst::can::DecodeStatus;
  EXPECT_EQ(c.by_status[static_cast<std::size_t>(S::wrong_length)], 1u);
  EXPECT_EQ(c.by_status[static_cast<std::size_t>(S::unknown_id)], 1u);
  EXPECT_EQ(c.by_status[static_cast<std::size_t>(S::reserved_bits)], 1u);
  EXPECT_EQ(c.by_status[static_cast<std::size_t>(S::extended_id)], 1u);
  EXPECT_EQ(c.by_status[static_cast<std::size_t>(S::value_out_of_range)], 1u);
  EXPECT_EQ(c.samples_accepted, 0u);
}

TEST(CanDriver, FdFramesCarrySeveralSamples) {
  CanDriverConfig cfg = quiet_cfg();
  cfg.fd = true;
  Pair p(cfg);
  std::vector<std::uint8_t> d;
  for (int i = 0; i < 4; ++i) {
    const auto rec = record(10 + i, 0, 0, 1000 * (i + 1), 0);
    d.insert(d.end(), rec.begin(), rec.end());
  }
  p.send_fd(0x102, d);  // 32 bytes: 4 records
  Reading r;
  ASSERT_EQ(p.drv->read(mono_ns(), r), IoStatus::ok);
  EXPECT_DOUBLE_EQ(r.position_um, 4.0);
  EXPECT_EQ(p.drv->counters().samples_accepted, 4u);
  d.resize(40);  // 40 bytes: no FD length
  p.send_fd(0x102, d);
  p.send_sample(14, 5000);  // classic frames stay valid on an FD link
  ASSERT_EQ(p.drv->read(mono_ns(), r), IoStatus::ok);
  EXPECT_DOUBLE_EQ(r.position_um, 5.0);
  EXPECT_EQ(p.drv->counters().by_status[static_cast<std::size_t>(pihyst::can::DecodeStatus::bad_fd_length)], 1u);
}

TEST(CanDriver, PeerCloseIsAnErrorLatchedUntilActivate) {
  Pair p(quiet_cfg());
  ::close(p.peer);
  p.peer = -1;
  Reading r;
  EXPECT_EQ(p.drv->read(mono_ns(), r), IoStatus::error);
  EXPECT_EQ(p.drv->fault(), CanFault::peer_closed);
  EXPECT_EQ(p.drv->write(Command{0, 1.0}), IoStatus::error);
  EXPECT_EQ(p.drv->read(mono_ns(), r), IoStatus::error);
}

TEST(CanDriver, PeerCloseSeenOnSendToo) {
  Pair p(quiet_cfg());
  ::close(p.peer);
  p.peer = -1;
  EXPECT_EQ(p.drv->write(Command{0, 1.0}), IoStatus::error);
  EXPECT_EQ(p.drv->fault(), CanFault::peer_closed);
}

TEST(CanDriver, BusOffAndControllerErrorFramesFault) {
  for (canid_t cls : {static_cast<canid_t>(CAN_ERR_BUSOFF), static_cast<canid_t>(CAN_ERR_CRTL),
                      static_cast<canid_t>(CAN_ERR_TX_TIMEOUT)}) {
    Pair p(quiet_cfg());
    std::vector<std::uint8_t> d(8, 0);
    if (cls == CAN_ERR_CRTL) d[1] = CAN_ERR_CRTL_RX_OVERFLOW;
    p.send_classic(CAN_ERR_FLAG | cls, d);
    Reading r;
    EXPECT_EQ(p.drv->read(mono_ns(), r), IoStatus::error) << cls;
    EXPECT_EQ(p.drv->fault(), cls == CAN_ERR_BUSOFF ? CanFault::bus_off
                              : cls == CAN_ERR_CRTL ? CanFault::controller
                                                    : CanFault::tx_timeout);
    EXPECT_EQ(p.drv->counters().error_frames, 1u);
    p.drv->activate();  // clears the latch
    p.send_sample(0, 1);
    EXPECT_EQ(p.drv->read(mono_ns(), r), IoStatus::ok);
  }
  Pair p(quiet_cfg());
  p.send_classic(CAN_ERR_FLAG | CAN_ERR_LOSTARB, std::vector<std::uint8_t>(8, 0));  // counted only
  Reading r;
  EXPECT_EQ(p.drv->read(mono_ns(), r), IoStatus::no_data);
  EXPECT_EQ(p.drv->counters().error_frames, 1u);
  EXPECT_EQ(p.drv->fault(), CanFault::none);
}

TEST(CanDriver, DeviceFaultFrameAndFaultedStateAreErrors) {
  {
    Pair p(quiet_cfg());
    p.send_classic(0x100, {3, 0, 0x34, 0x12, 0, 0, 0, 0});  // sensor fault
    Reading r;
    EXPECT_EQ(p.drv->read(mono_ns(), r), IoStatus::error);
    EXPECT_EQ(p.drv->fault(), CanFault::device_fault);
    EXPECT_EQ(p.drv->device_fault(), pihyst::can::DeviceFault::sensor);
  }
  {
    Pair p(quiet_cfg());
    p.send_classic(0x103, {4, 5, 0, 0, 0, 0, 0, 0});  // heartbeat: faulted, watchdog
    Reading r;
    EXPECT_EQ(p.drv->read(mono_ns(), r), IoStatus::error);
    EXPECT_EQ(p.drv->device_fault(), pihyst::can::DeviceFault::watchdog);
  }
  {
    Pair p(quiet_cfg());
    p.send_sample(0, 10, 0, 0, 0x04);  // device-fault status bit
    Reading r;
    EXPECT_EQ(p.drv->read(mono_ns(), r), IoStatus::error);
    EXPECT_EQ(p.drv->fault(), CanFault::device_fault);
  }
}

TEST(CanDriver, HeartbeatTimeoutFaults) {
  CanDriverConfig cfg;
  cfg.heartbeat_timeout_s = 0.03;
  Pair p(cfg);
  Reading r;
  p.send_classic(0x103, {2, 0, 0, 0, 100, 0, 0, 0});  // running, 100 ms
  EXPECT_EQ(p.drv->read(mono_ns(), r), IoStatus::no_data);
  EXPECT_EQ(p.drv->counters().heartbeats, 1u);
  std::this_thread::sleep_for(std::chrono::milliseconds(15));
  p.send_classic(0x103, {2, 0, 0, 0, 115, 0, 0, 0});
  EXPECT_EQ(p.drv->read(mono_ns(), r), IoStatus::no_data);
  std::this_thread::sleep_for(std::chrono::milliseconds(45));
  EXPECT_EQ(p.drv->read(mono_ns(), r), IoStatus::error);
  EXPECT_EQ(p.drv->fault(), CanFault::heartbeat_timeout);
}

TEST(CanDriver, StuckDacIsAReadbackMismatch) {
  Pair p(quiet_cfg());
  ASSERT_EQ(p.drv->write(Command{0, 5.0}), IoStatus::ok);  // seq 0, code 0x8000
  can_frame f{};
  ASSERT_TRUE(p.recv_setpoint(f));
  Reading r;
  p.send_sample(0, 10, 0, 0x8000, 0x08);  // echo matches
  ASSERT_EQ(p.drv->read(mono_ns(), r), IoStatus::ok);
  ASSERT_EQ(p.drv->write(Command{0, 2.5}), IoStatus::ok);  // seq 1, code 16384 = 0x4000
  p.send_sample(1, 10, 1, 0x8000, 0x08);                   // the D/A kept 0x8000
  ASSERT_EQ(p.drv->read(mono_ns(), r), IoStatus::ok);
  EXPECT_EQ(p.drv->write(Command{0, 2.5}), IoStatus::readback_mismatch);
  EXPECT_EQ(p.drv->counters().readback_mismatches, 1u);
  EXPECT_EQ(p.drv->write(Command{0, 0.0}), IoStatus::ok);  // the safe output goes out
  // with the output disabled (after the disable frame) the echo is not checked
  ASSERT_EQ(p.drv->disable_output(), IoStatus::ok);
  p.send_sample(2, 10, 2, 0x1234, 0x08 | 0x02);
  ASSERT_EQ(p.drv->read(mono_ns(), r), IoStatus::ok);
  EXPECT_EQ(p.drv->counters().readback_mismatches, 1u);
  EXPECT_EQ(p.drv->fault(), CanFault::none);
}

TEST(CanDriver, FullSendQueueIsCountedNeverBlocks) {
  Pair p(quiet_cfg());
  IoStatus s = IoStatus::ok;
  int n = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (; n < 1000000 && s == IoStatus::ok; ++n) s = p.drv->write(Command{0, 1.0});
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(5));
  EXPECT_EQ(s, IoStatus::error);
  EXPECT_EQ(p.drv->counters().tx_eagain, 1u);
  EXPECT_EQ(p.drv->fault(), CanFault::none);  // not latched: the loop faults, later writes may go
  can_frame f{};
  ASSERT_TRUE(p.recv_setpoint(f));
  EXPECT_EQ(p.drv->write(Command{0, 0.0}), IoStatus::ok);
}

TEST(CanDriver, NotActiveBeforeActivate) {
  Pair p(quiet_cfg(), false);
  Reading r;
  EXPECT_EQ(p.drv->read(0, r), IoStatus::not_active);
  EXPECT_EQ(p.drv->write(Command{}), IoStatus::not_active);
  EXPECT_EQ(p.drv->disable_output(), IoStatus::not_active);
}

TEST(CanDriver, ReadAndWriteAllocateNothing) {
  Pair p(quiet_cfg());
  Reading r;
  std::vector<std::uint8_t> buf(16);
  // warm up (first calls may touch lazily initialised state in libc)
  (void)p.drv->write(Command{0, 1.0});
  (void)p.drv->read(mono_ns(), r);
  can_frame f{};
  while (p.recv_setpoint(f)) {
  }
  const long before = g_allocations.load();
  int ok = 0;
  for (int i = 0; i < 2000; ++i) {
    const IoStatus w = p.drv->write(Command{0, 0.001 * (i % 1000)});
    can_frame sp{};
    const bool got = p.recv_setpoint(sp);
    can_frame s{};  // the device's answer, built in place
    s.can_id = 0x102;
    s.len = 8;
    s.data[0] = static_cast<std::uint8_t>(i);
    s.data[1] = sp.data[0];
    s.data[2] = sp.data[2];
    s.data[3] = sp.data[3];
    s.data[4] = static_cast<std::uint8_t>(i);
    s.data[7] = 0x08;
    (void)::send(p.peer, &s, sizeof s, 0);
    if (i % 100 == 7) (void)::send(p.peer, buf.data(), 3, 0);  // malformed now and then
    const IoStatus rs = p.drv->read(mono_ns(), r);
    const bool good = w == IoStatus::ok && got && rs == IoStatus::ok;
    if (!good && ok == i) ADD_FAILURE() << "iteration " << i << ": write " << io_status_name(w) << ", set-point seen " << got
                         << ", read " << io_status_name(rs) << ", stale " << p.drv->counters().stale;
    ok += good;
  }
  (void)p.drv->disable_output();
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_EQ(ok, 2000);
  EXPECT_EQ(p.drv->counters().readback_mismatches, 0u);
  EXPECT_EQ(p.drv->counters().bad_record_size, 20u);
}

// The loop over the driver with a device that never answers: no_data each period,
// then the loop's sensor time-out faults it to the safe output.
TEST(CanDriver, SilentDeviceFaultsTheLoopBySensorTimeout) {
  int sv[2];
  ASSERT_EQ(socketpair(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0, sv), 0);
  CanDriver drv(sv[0], quiet_cfg());
  std::atomic<bool> stop{false};
  std::atomic<long> setpoints{0};
  std::thread device([&] {  // swallows set-points, answers nothing
    can_frame f{};
    while (!stop.load()) {
      if (::recv(sv[1], &f, sizeof f, MSG_DONTWAIT) == static_cast<ssize_t>(sizeof f)) setpoints.fetch_add(1);
      else std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  });
  FfctlConfig cfg = embedded_default_config();
  cfg.loop.rate_hz = 1000.0;
  cfg.loop.safety.sensor_timeout_s = 0.005;
  cfg.loop.max_samples = 60;
  auto comp = make_compensator(cfg.model, cfg.method, false, cfg.model_path);
  ControlLoop loop(cfg.loop, drv, *comp, Trajectory(cfg.trajectory));
  loop.start();
  loop.wait();
  stop.store(true);
  device.join();
  ::close(sv[1]);
  const LoopStats st = loop.stats();
  ASSERT_GE(st.faults, 1u);
  EXPECT_EQ(st.fault_events[0].code, FaultCode::sensor_timeout);
  // about 5 periods of no data before the fault (scheduling may add a few)
  EXPECT_GE(st.fault_events[0].sample, 4);
  EXPECT_LE(st.fault_events[0].sample, 30);
  EXPECT_GT(drv.counters().no_data_reads, 4u);
  EXPECT_GT(setpoints.load(), 0);
}

// A real SocketCAN interface: runs where AF_CAN and vcan0 exist, skips with the reason
// where they do not (this machine has no AF_CAN).
TEST(CanDriver, RealVcan0RoundTrip) {
  std::string why;
  if (!socketcan_available(why)) GTEST_SKIP() << why;
  CanDriverConfig cfg = quiet_cfg();
  cfg.transport = "can:vcan0";
  cfg.timeout_s = 0.4;  // read() waits for the sample (a long period: no timing assumed)
  CanDriver drv(cfg);
  try {
    drv.configure(1.0);
  } catch (const DriverError& e) {
    GTEST_SKIP() << "vcan0 not usable (ip link add dev vcan0 type vcan && ip link set vcan0 up): " << e.what();
  }
  drv.activate();
  // a second raw socket on vcan0 plays the device
  const std::uint32_t ids[1] = {0x101};
  const int dev = open_can_raw("vcan0", false, ids, 1, false);
  const timeval rcv_timeout{2, 0};  // a lost frame fails the test instead of hanging it
  ASSERT_EQ(setsockopt(dev, SOL_SOCKET, SO_RCVTIMEO, &rcv_timeout, sizeof rcv_timeout), 0);
  ASSERT_EQ(drv.write(Command{0, 5.0}), IoStatus::ok);
  can_frame f{};
  ASSERT_EQ(::recv(dev, &f, sizeof f, 0), static_cast<ssize_t>(sizeof f));
  EXPECT_EQ(f.can_id, 0x101u);
  can_frame s{};
  s.can_id = 0x102;
  s.len = 8;
  const auto rec = record(0, 0, 0x8000, 2500, 0x08);
  std::memcpy(s.data, rec.data(), 8);
  ASSERT_EQ(::send(dev, &s, sizeof s, 0), static_cast<ssize_t>(sizeof s));
  Reading r;
  ASSERT_EQ(drv.read(mono_ns(), r), IoStatus::ok);
  EXPECT_DOUBLE_EQ(r.position_um, 2.5);
  ::close(dev);
}

TEST(CanDriver, MissingAfCanIsAClearConfigureError) {
  std::string why;
  if (socketcan_available(why)) GTEST_SKIP() << "this kernel has AF_CAN; the error path is not reachable";
  CanDriverConfig cfg = quiet_cfg();
  cfg.transport = "can:vcan0";
  CanDriver drv(cfg);
  try {
    drv.configure(kPeriod);
    FAIL() << "configure() succeeded without AF_CAN";
  } catch (const DriverError& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("backend.can.transport = \"can:vcan0\""), std::string::npos) << w;
    EXPECT_NE(w.find("no SocketCAN"), std::string::npos) << w;
  }
}

TEST(CanDriver, UnixTransportConnectFailsWithTheReason) {
  CanDriverConfig cfg = quiet_cfg();
  cfg.transport = "unix:/nonexistent-dir/x.sock";
  cfg.connect_timeout_s = 0.05;
  CanDriver drv(cfg);
  try {
    drv.configure(kPeriod);
    FAIL();
  } catch (const DriverError& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("unix:/nonexistent-dir/x.sock"), std::string::npos) << w;
    EXPECT_NE(w.find("connect failed"), std::string::npos) << w;
  }
}

// A sample whose kernel receive stamp is older than the newest accepted one is stale,
// even with the next sequence counter. Sample 1 is queued without a stamp (the socket's
// SO_TIMESTAMPNS is off when it is sent: the driver takes its read time), sample 2 with
// one (sent earlier than that read).
TEST(CanDriver, OlderTimestampIsStale) {
  Pair p(quiet_cfg());
  const int off = 0, on = 1;
  ASSERT_EQ(setsockopt(p.drv->fd(), SOL_SOCKET, SO_TIMESTAMPNS, &off, sizeof off), 0);
  p.send_sample(1, 100);
  ASSERT_EQ(setsockopt(p.drv->fd(), SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on), 0);
  p.send_sample(2, 200);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  Reading r;
  ASSERT_EQ(p.drv->read(mono_ns(), r), IoStatus::ok);
  EXPECT_DOUBLE_EQ(r.position_um, 0.1);
  EXPECT_EQ(p.drv->counters().stale, 1u);
  EXPECT_EQ(p.drv->counters().samples_accepted, 1u);
}

// The peer closing while read() waits in ppoll for a sample: error (peer_closed), not
// no_data at the end of the wait.
TEST(CanDriver, PeerCloseDuringTheWaitIsAnError) {
  CanDriverConfig c = quiet_cfg();
  c.timeout_s = 0.4;
  Pair p(c, true, 1.0);
  const int peer = p.peer;
  p.peer = -1;
  std::thread closer([peer] {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    ::close(peer);
  });
  Reading r;
  EXPECT_EQ(p.drv->read(mono_ns(), r), IoStatus::error);
  closer.join();
  EXPECT_EQ(p.drv->fault(), CanFault::peer_closed);
}

// A non-finite command is refused (an error, nothing sent), never a code 0 set-point.
TEST(CanDriver, NonFiniteCommandIsAnError) {
  Pair p(quiet_cfg());
  can_frame f{};
  for (double v : {std::nan(""), HUGE_VAL, -HUGE_VAL}) {
    EXPECT_EQ(p.drv->write(Command{0, v}), IoStatus::error) << v;
    EXPECT_FALSE(p.recv_setpoint(f)) << v;
  }
  EXPECT_EQ(p.drv->counters().setpoints_sent, 0u);
  EXPECT_EQ(p.drv->write(Command{0, 1.0}), IoStatus::ok);  // not latched
  EXPECT_TRUE(p.recv_setpoint(f));
}

// A full send queue must not lose the disable frame: it is latched and retried by every
// later read(), write() and disable_output() until it goes out; enable set-points are
// refused meanwhile (and after it: the device keeps its output disabled).
TEST(CanDriver, DisableFrameIsRetriedUntilItGoesOut) {
  Pair p(quiet_cfg());
  const int small = 1;  // the kernel's minimum send buffer: a few records
  ASSERT_EQ(setsockopt(p.drv->fd(), SOL_SOCKET, SO_SNDBUF, &small, sizeof small), 0);
  int sent = 0;
  while (sent < 100000 && p.drv->write(Command{0, 1.0}) == IoStatus::ok) ++sent;
  ASSERT_GT(sent, 0);
  ASSERT_LT(sent, 100000);
  EXPECT_EQ(p.drv->disable_output(), IoStatus::error);  // the queue is full
  EXPECT_EQ(p.drv->disable_output(), IoStatus::error);  // the loop's retry: still full
  EXPECT_EQ(p.drv->write(Command{0, 1.0}), IoStatus::error);  // no enable set-point meanwhile
  // the device reports a fault meanwhile (the loop's fault path): read() still retries
  p.send_classic(0x100, {2, 0, 0, 0, 0, 0, 0, 0});
  can_frame f{};
  int got = 0;
  while (p.recv_setpoint(f)) {  // the device drains: only the enable set-points so far
    EXPECT_EQ(f.data[1], 0x01) << got;
    ++got;
  }
  EXPECT_EQ(got, sent);
  Reading r;
  EXPECT_EQ(p.drv->read(mono_ns(), r), IoStatus::error);  // the device fault
  ASSERT_TRUE(p.recv_setpoint(f)) << "the disable frame did not go out";
  EXPECT_EQ(f.data[1], 0x00);
  EXPECT_EQ(f.data[0], sent % 256);  // the next counter
  EXPECT_FALSE(p.recv_setpoint(f));  // once
  EXPECT_GE(p.drv->counters().disable_retries, 1u);
  EXPECT_EQ(p.drv->write(Command{0, 1.0}), IoStatus::error);
  EXPECT_FALSE(p.recv_setpoint(f));
}

// The loop stops (deactivate) with the disable frame still refused: deactivate() gives
// it a last bounded try once the queue has room.
TEST(CanDriver, DeactivateFlushesAPendingDisableFrame) {
  Pair p(quiet_cfg());
  const int small = 1;
  ASSERT_EQ(setsockopt(p.drv->fd(), SOL_SOCKET, SO_SNDBUF, &small, sizeof small), 0);
  int sent = 0;
  while (sent < 100000 && p.drv->write(Command{0, 1.0}) == IoStatus::ok) ++sent;
  ASSERT_EQ(p.drv->disable_output(), IoStatus::error);
  can_frame f{};
  for (int i = 0; i < sent; ++i) ASSERT_TRUE(p.recv_setpoint(f));
  p.drv->deactivate();
  ASSERT_TRUE(p.recv_setpoint(f)) << "the disable frame did not go out";
  EXPECT_EQ(f.data[1], 0x00);
}

// The device disabled its output while the host sends enable set-points: a fault
// (sample bit or heartbeat state), not data; after the host's own disable frame it is
// expected.
TEST(CanDriver, OutputDisabledByTheDeviceIsAFault) {
  {
    Pair p(quiet_cfg());
    ASSERT_EQ(p.drv->write(Command{0, 5.0}), IoStatus::ok);
    p.send_sample(0, 10, 0, 0x8000, 0x08 | 0x02);
    Reading r;
    EXPECT_EQ(p.drv->read(mono_ns(), r), IoStatus::error);
    EXPECT_EQ(p.drv->fault(), CanFault::output_disabled_unexpected);
    EXPECT_STREQ(can_fault_name(p.drv->fault()), "output_disabled_unexpected");
  }
  {
    Pair p(quiet_cfg());
    ASSERT_EQ(p.drv->write(Command{0, 5.0}), IoStatus::ok);
    p.send_classic(0x103, {3, 0, 0, 0, 0, 0, 0, 0});  // heartbeat: output_disabled
    Reading r;
    EXPECT_EQ(p.drv->read(mono_ns(), r), IoStatus::error);
    EXPECT_EQ(p.drv->fault(), CanFault::output_disabled_unexpected);
  }
  {
    Pair p(quiet_cfg());
    ASSERT_EQ(p.drv->write(Command{0, 5.0}), IoStatus::ok);
    ASSERT_EQ(p.drv->disable_output(), IoStatus::ok);
    p.send_sample(0, 10, 1, 0, 0x08 | 0x02);
    p.send_classic(0x103, {3, 0, 0, 0, 0, 0, 0, 0});
    Reading r;
    EXPECT_EQ(p.drv->read(mono_ns(), r), IoStatus::ok);
    EXPECT_EQ(p.drv->fault(), CanFault::none);
  }
  {
    Pair p(quiet_cfg());  // before any set-point: nothing is commanded yet
    p.send_classic(0x103, {3, 0, 0, 0, 0, 0, 0, 0});
    Reading r;
    EXPECT_EQ(p.drv->read(mono_ns(), r), IoStatus::no_data);
    EXPECT_EQ(p.drv->fault(), CanFault::none);
  }
}

// The device-fault bit counts on any record, also one refused as duplicate or stale.
TEST(CanDriver, DeviceFaultBitOnADuplicateIsSeen) {
  for (int seq : {7, 6}) {  // duplicate, stale
    Pair p(quiet_cfg());
    Reading r;
    p.send_sample(7, 700);
    ASSERT_EQ(p.drv->read(mono_ns(), r), IoStatus::ok);
    p.send_sample(seq, 700, 0, 0, 0x04);
    EXPECT_EQ(p.drv->read(mono_ns(), r), IoStatus::error) << seq;
    EXPECT_EQ(p.drv->fault(), CanFault::device_fault) << seq;
  }
}

// The loop's fault path against a device that stops reading: the send queue fills, the
// safe output and the disable frame cannot go out, the loop disables and writes no more.
// The latched disable frame still reaches the device once it reads again (read() retries
// it every period); no timing is asserted, only what the device finally received.
TEST(CanDriver, LoopFaultPathDisableFrameSurvivesAFullQueue) {
  int sv[2];
  ASSERT_EQ(socketpair(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0, sv), 0);
  const int small = 1;
  ASSERT_EQ(setsockopt(sv[0], SOL_SOCKET, SO_SNDBUF, &small, sizeof small), 0);
  CanDriver drv(sv[0], quiet_cfg());
  std::atomic<bool> stop{false};
  std::atomic<int> last_flags{-1};
  std::atomic<long> disable_frames{0};
  std::atomic<bool> resumed{false};
  std::thread device([&] {
    can_frame f{};
    std::uint8_t seq = 0;
    // a good device at first (until 50 answers, or 200 ms without a frame: a loop that
    // faulted early on a loaded machine sends nothing more)
    auto last_frame = std::chrono::steady_clock::now();
    for (int answered = 0; answered < 50 && !stop.load();) {
      if (::recv(sv[1], &f, sizeof f, MSG_DONTWAIT) != static_cast<ssize_t>(sizeof f)) {
        if (std::chrono::steady_clock::now() - last_frame > std::chrono::milliseconds(200)) break;
        std::this_thread::sleep_for(std::chrono::microseconds(100));
        continue;
      }
      last_frame = std::chrono::steady_clock::now();
      // (on a loaded machine the loop may fault already here, its device thread starved
      // past the reading timeout: the disable frame then arrives in this phase)
      last_flags.store(f.data[1]);
      if (f.data[1] == 0) disable_frames.fetch_add(1);
      can_frame s{};
      s.can_id = 0x102;
      s.len = 8;
      s.data[0] = seq++;
      s.data[1] = f.data[0];
      s.data[2] = f.data[2];
      s.data[3] = f.data[3];
      s.data[7] = 0x08;
      (void)::send(sv[1], &s, sizeof s, MSG_DONTWAIT);
      ++answered;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(300));  // hangs: reads nothing
    resumed.store(true);
    while (!stop.load()) {  // reads again, answers nothing
      if (::recv(sv[1], &f, sizeof f, MSG_DONTWAIT) == static_cast<ssize_t>(sizeof f)) {
        last_flags.store(f.data[1]);
        if (f.data[1] == 0) disable_frames.fetch_add(1);
      } else {
        std::this_thread::sleep_for(std::chrono::microseconds(200));
      }
    }
  });
  FfctlConfig cfg = embedded_default_config();
  cfg.loop.rate_hz = 1000.0;
  // a generous reading timeout: the fault comes from the full queue (or the 300 ms hang),
  // not from a device thread the scheduler delayed by a millisecond
  cfg.loop.safety.sensor_timeout_s = 0.25;
  auto comp = make_compensator(cfg.model, cfg.method, false, cfg.model_path);
  ControlLoop loop(cfg.loop, drv, *comp, Trajectory(cfg.trajectory));
  loop.start();
  // The loop runs until the device reads again (or a generous 30 s), then stops; the
  // disable frame reaches the device by the loop's retry or by deactivate(), whichever
  // comes first (both are the contract; a fixed sample count raced a loaded machine).
  auto wait_until = [](const auto& done, int seconds) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(seconds);
    while (!done() && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  };
  wait_until([&] { return resumed.load() && loop.samples() >= 1000; }, 30);
  loop.request_stop();
  loop.wait();
  wait_until([&] { return disable_frames.load() >= 1; }, 10);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));  // and whatever follows it
  stop.store(true);
  device.join();
  ::close(sv[1]);
  ASSERT_GE(loop.stats().faults, 1u);
  EXPECT_GE(drv.counters().tx_eagain, 1u) << "the queue never filled: the test did not test";
  EXPECT_EQ(last_flags.load(), 0) << "the last frame the device got was not the disable frame";
  EXPECT_EQ(disable_frames.load(), 1);
}

// A sample echoes the seq of the set-point the device had applied: one older than the
// last set-point sent answers an older command (a late device), and read() says so.
TEST(CanDriver, SampleEchoingAnOlderSetpointIsFlaggedLagging) {
  Pair p(quiet_cfg());
  Reading r;
  p.send_sample(0, 10, 0, 0, 0x00);  // before any set-point: nothing to lag behind
  ASSERT_EQ(p.drv->read(mono_ns(), r), IoStatus::ok);
  EXPECT_FALSE(r.flags & reading_before_last_command);
  ASSERT_EQ(p.drv->write(Command{0, 5.0}), IoStatus::ok);  // seq 0, code 0x8000
  p.send_sample(1, 10, 0, 0x8000, 0x08);                   // answers seq 0
  ASSERT_EQ(p.drv->read(mono_ns(), r), IoStatus::ok);
  EXPECT_FALSE(r.flags & reading_before_last_command);
  ASSERT_EQ(p.drv->write(Command{0, 5.0}), IoStatus::ok);  // seq 1
  p.send_sample(2, 10, 0, 0x8000, 0x08);                   // still seq 0: late
  ASSERT_EQ(p.drv->read(mono_ns(), r), IoStatus::ok);
  EXPECT_TRUE(r.flags & reading_before_last_command);
  p.send_sample(3, 10, 1, 0x8000, 0x08);  // caught up
  ASSERT_EQ(p.drv->read(mono_ns(), r), IoStatus::ok);
  EXPECT_FALSE(r.flags & reading_before_last_command);
  ASSERT_EQ(p.drv->write(Command{0, 5.0}), IoStatus::ok);  // seq 2
  p.send_sample(4, 10, 0, 0, 0x00);                        // no set-point applied at all
  ASSERT_EQ(p.drv->read(mono_ns(), r), IoStatus::ok);
  EXPECT_TRUE(r.flags & reading_before_last_command);
  EXPECT_EQ(p.drv->counters().lagging_samples, 2u);
  EXPECT_EQ(p.drv->fault(), CanFault::none);
}

// A clean stop: deactivate() disables the device's output (a disable frame), so the
// device's watchdog does not find it enabled; nothing is sent after a disable already.
TEST(CanDriver, DeactivateDisablesTheOutput) {
  Pair p(quiet_cfg());
  ASSERT_EQ(p.drv->write(Command{0, 0.0}), IoStatus::ok);
  can_frame f{};
  ASSERT_TRUE(p.recv_setpoint(f));
  p.drv->deactivate();
  ASSERT_TRUE(p.recv_setpoint(f));
  EXPECT_EQ(f.data[0], 1);     // the next seq
  EXPECT_EQ(f.data[1], 0x00);  // enable bit clear
  EXPECT_FALSE(p.recv_setpoint(f));
  Pair q(quiet_cfg());
  ASSERT_EQ(q.drv->write(Command{0, 0.0}), IoStatus::ok);
  ASSERT_EQ(q.drv->disable_output(), IoStatus::ok);
  ASSERT_TRUE(q.recv_setpoint(f));
  ASSERT_TRUE(q.recv_setpoint(f));
  q.drv->deactivate();
  EXPECT_FALSE(q.recv_setpoint(f));  // already disabled: no second frame
}
