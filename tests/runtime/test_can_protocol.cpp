// The CAN protocol codec (docs/can-protocol.md): byte layouts from the document's
// tables, round trips classic and FD, every malformed kind, sequence-counter wrap.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <initializer_list>

#include <pihyst/can/can_protocol.hpp>

using namespace pihyst::can;

namespace {

Frame raw(std::uint32_t id, std::initializer_list<int> bytes, bool fd = false) {
  Frame f;
  f.id = id;
  f.fd = fd;
  f.len = static_cast<std::uint8_t>(bytes.size());
  std::size_t i = 0;
  for (int b : bytes) f.data[i++] = static_cast<std::uint8_t>(b);
  return f;
}

Frame fd_frame(std::uint32_t id, std::size_t len) {
  Frame f;
  f.id = id;
  f.fd = true;
  f.len = static_cast<std::uint8_t>(len);
  return f;
}

constexpr IdMap kIds{0x100};

}  // namespace

TEST(CanProtocol, IdentifiersAreBasePlusOffset) {
  EXPECT_EQ(kIds.id(FrameKind::fault), 0x100u);
  EXPECT_EQ(kIds.id(FrameKind::setpoint), 0x101u);
  EXPECT_EQ(kIds.id(FrameKind::sample), 0x102u);
  EXPECT_EQ(kIds.id(FrameKind::heartbeat), 0x103u);
  EXPECT_TRUE(IdMap{0x7FC}.valid());
  EXPECT_FALSE(IdMap{0x7FD}.valid());  // base + 3 would be 0x800: not an 11-bit identifier
  FrameKind k{};
  EXPECT_FALSE(kIds.kind_of(0x0FF, k));
  EXPECT_FALSE(kIds.kind_of(0x104, k));
  EXPECT_TRUE(IdMap{0x7FC}.kind_of(0x7FF, k));
  EXPECT_EQ(k, FrameKind::heartbeat);
}

TEST(CanProtocol, SetpointBytesFollowTheTable) {
  Frame f;
  ASSERT_TRUE(encode(kIds, Setpoint{7, true, 0x1234}, f));
  EXPECT_EQ(f.id, 0x101u);
  EXPECT_FALSE(f.fd);
  ASSERT_EQ(f.len, 8);
  const std::uint8_t want[8] = {0x07, 0x01, 0x34, 0x12, 0, 0, 0, 0};
  for (int i = 0; i < 8; ++i) EXPECT_EQ(f.data[static_cast<std::size_t>(i)], want[i]) << "byte " << i;
  const Message m = decode(f, kIds, false);
  ASSERT_EQ(m.status, DecodeStatus::ok);
  EXPECT_EQ(m.kind, FrameKind::setpoint);
  EXPECT_EQ(m.setpoint.seq, 7);
  EXPECT_TRUE(m.setpoint.enable);
  EXPECT_EQ(m.setpoint.dac_code, 0x1234);
  // the disable frame
  ASSERT_TRUE(encode(kIds, Setpoint{8, false, 0}, f));
  EXPECT_EQ(f.data[1], 0);
  EXPECT_FALSE(decode(f, kIds, false).setpoint.enable);
}

TEST(CanProtocol, ClassicSampleBytesFollowTheTable) {
  // seq 200, answers set-point 199, echo 0xBEEF, position -1.5 um = -1500 nm = 0xFFFA24
  const SampleRecord r{200, 199, 0xBEEF, -1500, sample_setpoint_applied | sample_saturated};
  Frame f;
  ASSERT_TRUE(encode(kIds, &r, 1, false, f));
  EXPECT_EQ(f.id, 0x102u);
  ASSERT_EQ(f.len, 8);
  const std::uint8_t want[8] = {200, 199, 0xEF, 0xBE, 0x24, 0xFA, 0xFF, 0x09};
  for (int i = 0; i < 8; ++i) EXPECT_EQ(f.data[static_cast<std::size_t>(i)], want[i]) << "byte " << i;
  const Message m = decode(f, kIds, false);
  ASSERT_EQ(m.status, DecodeStatus::ok);
  ASSERT_EQ(m.samples.count, 1);
  EXPECT_EQ(m.samples.rec[0].seq, 200);
  EXPECT_EQ(m.samples.rec[0].setpoint_seq, 199);
  EXPECT_EQ(m.samples.rec[0].dac_code, 0xBEEF);
  EXPECT_EQ(m.samples.rec[0].position_nm, -1500);
  EXPECT_EQ(m.samples.rec[0].status, sample_setpoint_applied | sample_saturated);
}

TEST(CanProtocol, PositionRangeEndsRoundTrip) {
  for (std::int32_t nm : {0, 1, -1, 8388607, -8388607, 15290, 594}) {
    const SampleRecord r{1, 0, 0, nm, 0};
    Frame f;
    ASSERT_TRUE(encode(kIds, &r, 1, false, f)) << nm;
    const Message m = decode(f, kIds, false);
    ASSERT_EQ(m.status, DecodeStatus::ok) << nm;
    EXPECT_EQ(m.samples.rec[0].position_nm, nm);
  }
  const SampleRecord big{1, 0, 0, 8388608, 0};
  Frame f;
  EXPECT_FALSE(encode(kIds, &big, 1, false, f));
  // the invalid marker goes with its status bit only
  const SampleRecord inv{1, 0, 0, kPositionInvalid, sample_sensor_invalid};
  ASSERT_TRUE(encode(kIds, &inv, 1, false, f));
  EXPECT_EQ(f.data[4], 0x00);
  EXPECT_EQ(f.data[5], 0x00);
  EXPECT_EQ(f.data[6], 0x80);
  EXPECT_EQ(decode(f, kIds, false).status, DecodeStatus::ok);
  const SampleRecord inv_no_bit{1, 0, 0, kPositionInvalid, 0};
  EXPECT_FALSE(encode(kIds, &inv_no_bit, 1, false, f));
}

TEST(CanProtocol, ScalesFollowTheDocument) {
  // 0-10 V over 65535 codes
  EXPECT_EQ(dac_code_for(0.0, 0.0, 10.0), 0);
  EXPECT_EQ(dac_code_for(10.0, 0.0, 10.0), 65535);
  EXPECT_EQ(dac_code_for(5.0, 0.0, 10.0), 32768);  // 32767.5 rounds up
  EXPECT_EQ(dac_code_for(-1.0, 0.0, 10.0), 0);
  EXPECT_EQ(dac_code_for(11.0, 0.0, 10.0), 65535);
  EXPECT_EQ(dac_code_for(std::nan(""), 0.0, 10.0), 0);
  EXPECT_NEAR(dac_volts(1, 0.0, 10.0), 10.0 / 65535.0, 1e-15);
  std::int32_t nm = 0;
  ASSERT_TRUE(position_nm_for(15.29, nm));
  EXPECT_EQ(nm, 15290);
  ASSERT_TRUE(position_nm_for(-0.0004, nm));
  EXPECT_EQ(nm, 0);
  ASSERT_TRUE(position_nm_for(-0.0006, nm));
  EXPECT_EQ(nm, -1);
  EXPECT_FALSE(position_nm_for(8388.608, nm));
  EXPECT_FALSE(position_nm_for(-8388.608, nm));
  EXPECT_FALSE(position_nm_for(std::nan(""), nm));
  EXPECT_DOUBLE_EQ(position_um(1500), 1.5);
}

TEST(CanProtocol, FdSampleFramesCarrySeveralRecords) {
  for (std::size_t n : {1u, 2u, 3u, 4u, 6u, 8u}) {
    SampleRecord recs[8];
    for (std::size_t i = 0; i < n; ++i)
      recs[i] = SampleRecord{static_cast<std::uint8_t>(254 + i), 9, static_cast<std::uint16_t>(1000 + i),
                             static_cast<std::int32_t>(100 * i) - 300, sample_setpoint_applied};
    Frame f;
    ASSERT_TRUE(encode(kIds, recs, n, true, f)) << n;
    EXPECT_TRUE(f.fd);
    EXPECT_EQ(f.len, 8 * n);
    const Message m = decode(f, kIds, true);
    ASSERT_EQ(m.status, DecodeStatus::ok) << n;
    ASSERT_EQ(m.samples.count, n);
    for (std::size_t i = 0; i < n; ++i) {
      EXPECT_EQ(m.samples.rec[i].seq, static_cast<std::uint8_t>(254 + i));  // wraps 255 -> 0
      EXPECT_EQ(m.samples.rec[i].dac_code, 1000 + i);
      EXPECT_EQ(m.samples.rec[i].position_nm, static_cast<std::int32_t>(100 * i) - 300);
    }
  }
  SampleRecord recs[8]{};
  for (std::size_t i = 0; i < 8; ++i) recs[i].seq = static_cast<std::uint8_t>(i);
  Frame f;
  EXPECT_FALSE(encode(kIds, recs, 5, true, f));   // 40 bytes: no FD length
  EXPECT_FALSE(encode(kIds, recs, 7, true, f));   // 56 bytes: no FD length
  EXPECT_FALSE(encode(kIds, recs, 2, false, f));  // classic: one record
  recs[1].seq = 5;
  EXPECT_FALSE(encode(kIds, recs, 2, true, f));   // not consecutive
}

TEST(CanProtocol, HeartbeatAndFaultRoundTrip) {
  Frame f;
  ASSERT_TRUE(encode(kIds, Heartbeat{DeviceState::running, 0, 0x01020304}, f));
  EXPECT_EQ(f.id, 0x103u);
  const std::uint8_t hb[8] = {2, 0, 0, 0, 0x04, 0x03, 0x02, 0x01};
  for (int i = 0; i < 8; ++i) EXPECT_EQ(f.data[static_cast<std::size_t>(i)], hb[i]);
  Message m = decode(f, kIds, false);
  ASSERT_EQ(m.status, DecodeStatus::ok);
  EXPECT_EQ(m.heartbeat.state, DeviceState::running);
  EXPECT_EQ(m.heartbeat.uptime_ms, 0x01020304u);
  ASSERT_TRUE(encode(kIds, Heartbeat{DeviceState::faulted, 3, 5}, f));
  EXPECT_EQ(decode(f, kIds, false).heartbeat.fault_code, 3);
  EXPECT_FALSE(encode(kIds, Heartbeat{DeviceState::faulted, 0, 5}, f));
  EXPECT_FALSE(encode(kIds, Heartbeat{DeviceState::running, 2, 5}, f));

  ASSERT_TRUE(encode(kIds, FaultReport{DeviceFault::watchdog, 0xABCD, 77}, f));
  EXPECT_EQ(f.id, 0x100u);
  const std::uint8_t fr[8] = {5, 0, 0xCD, 0xAB, 77, 0, 0, 0};
  for (int i = 0; i < 8; ++i) EXPECT_EQ(f.data[static_cast<std::size_t>(i)], fr[i]);
  m = decode(f, kIds, false);
  ASSERT_EQ(m.status, DecodeStatus::ok);
  EXPECT_EQ(m.kind, FrameKind::fault);
  EXPECT_EQ(m.fault.code, DeviceFault::watchdog);
  EXPECT_EQ(m.fault.detail, 0xABCD);
  EXPECT_FALSE(encode(kIds, FaultReport{DeviceFault::none, 0, 0}, f));
}

TEST(CanProtocol, RefusesFramesThatAreNotMessages) {
  Frame f = raw(0x102, {1, 0, 0, 0, 0, 0, 0, 0});
  f.error = true;
  EXPECT_EQ(decode(f, kIds, false).status, DecodeStatus::error_frame);
  f = raw(0x102, {1, 0, 0, 0, 0, 0, 0, 0});
  f.extended = true;
  EXPECT_EQ(decode(f, kIds, false).status, DecodeStatus::extended_id);
  f = raw(0x102, {});
  f.rtr = true;
  EXPECT_EQ(decode(f, kIds, false).status, DecodeStatus::remote_frame);
  const Message m = decode(raw(0x104, {1, 0, 0, 0, 0, 0, 0, 0}), kIds, false);
  EXPECT_EQ(m.status, DecodeStatus::unknown_id);
  EXPECT_EQ(m.detail_a, 0x104u);
  EXPECT_EQ(decode(raw(0x0FF, {0, 0, 0, 0, 0, 0, 0, 0}), kIds, false).status, DecodeStatus::unknown_id);
}

TEST(CanProtocol, RefusesWrongLengths) {
  for (std::uint32_t id : {0x100u, 0x101u, 0x102u, 0x103u}) {
    for (int len : {0, 1, 7}) {
      Frame f = raw(id, {});
      f.len = static_cast<std::uint8_t>(len);
      const Message m = decode(f, kIds, false);
      EXPECT_EQ(m.status, DecodeStatus::wrong_length) << id << " len " << len;
      EXPECT_EQ(m.detail_a, static_cast<std::uint32_t>(len));
      EXPECT_EQ(m.detail_b, 8u);
    }
    Frame f = raw(id, {});
    f.len = 9;  // classic payloads end at 8
    EXPECT_EQ(decode(f, kIds, false).status, DecodeStatus::wrong_length);
    f.len = 200;
    f.fd = true;
    EXPECT_EQ(decode(f, kIds, true).status, DecodeStatus::wrong_length);
  }
}

TEST(CanProtocol, RefusesBadFdFrames) {
  EXPECT_EQ(decode(fd_frame(0x102, 40), kIds, true).status, DecodeStatus::bad_fd_length);
  EXPECT_EQ(decode(fd_frame(0x102, 56), kIds, true).status, DecodeStatus::bad_fd_length);
  EXPECT_EQ(decode(fd_frame(0x102, 9), kIds, true).status, DecodeStatus::bad_fd_length);
  EXPECT_EQ(decode(fd_frame(0x102, 12), kIds, true).status, DecodeStatus::wrong_length);  // an FD length, no whole record
  EXPECT_EQ(decode(fd_frame(0x102, 20), kIds, true).status, DecodeStatus::wrong_length);
  EXPECT_EQ(decode(fd_frame(0x102, 0), kIds, true).status, DecodeStatus::wrong_length);
  EXPECT_EQ(decode(fd_frame(0x102, 16), kIds, false).status, DecodeStatus::fd_not_allowed);
  for (std::uint32_t id : {0x100u, 0x101u, 0x103u})
    EXPECT_EQ(decode(fd_frame(id, 8), kIds, true).status, DecodeStatus::fd_not_allowed) << id;
  Frame f = fd_frame(0x102, 16);
  f.data[0] = 10;
  f.data[8] = 12;  // 10 then 12
  const Message m = decode(f, kIds, true);
  EXPECT_EQ(m.status, DecodeStatus::seq_not_consecutive);
  EXPECT_EQ(m.detail_a, 1u);
  EXPECT_EQ(m.detail_b, 12u);
}

TEST(CanProtocol, RefusesReservedBits) {
  struct Case {
    std::uint32_t id;
    std::size_t byte;
    std::uint8_t value;
  };
  for (const Case& c : {Case{0x101, 1, 0x02}, Case{0x101, 1, 0x80}, Case{0x101, 4, 1}, Case{0x101, 7, 0xFF},
                        Case{0x102, 7, 0x20}, Case{0x102, 7, 0x80}, Case{0x103, 2, 1}, Case{0x103, 3, 1},
                        Case{0x100, 1, 1}}) {
    Frame f = raw(c.id, {0, 0, 0, 0, 0, 0, 0, 0});
    if (c.id == 0x100) f.data[0] = 1;  // a valid fault code
    if (c.id == 0x103) f.data[0] = 1;  // idle
    f.data[c.byte] = c.value;
    const Message m = decode(f, kIds, false);
    EXPECT_EQ(m.status, DecodeStatus::reserved_bits) << std::hex << c.id << " byte " << c.byte;
    EXPECT_EQ(m.detail_a, c.byte);
    EXPECT_EQ(m.detail_b, c.value);
  }
  // FD: a reserved bit in the third record names its byte
  Frame f = fd_frame(0x102, 24);
  for (std::size_t i = 0; i < 3; ++i) f.data[8 * i] = static_cast<std::uint8_t>(i);
  f.data[23] = 0x40;
  const Message m = decode(f, kIds, true);
  EXPECT_EQ(m.status, DecodeStatus::reserved_bits);
  EXPECT_EQ(m.detail_a, 23u);
}

TEST(CanProtocol, RefusesValuesOutOfRange) {
  EXPECT_EQ(decode(raw(0x103, {5, 0, 0, 0, 0, 0, 0, 0}), kIds, false).status, DecodeStatus::value_out_of_range);
  EXPECT_EQ(decode(raw(0x103, {4, 0, 0, 0, 0, 0, 0, 0}), kIds, false).status, DecodeStatus::value_out_of_range);  // faulted, no code
  EXPECT_EQ(decode(raw(0x103, {2, 1, 0, 0, 0, 0, 0, 0}), kIds, false).status, DecodeStatus::value_out_of_range);  // code, not faulted
  EXPECT_EQ(decode(raw(0x103, {4, 6, 0, 0, 0, 0, 0, 0}), kIds, false).status, DecodeStatus::value_out_of_range);
  EXPECT_EQ(decode(raw(0x100, {0, 0, 0, 0, 0, 0, 0, 0}), kIds, false).status, DecodeStatus::value_out_of_range);
  EXPECT_EQ(decode(raw(0x100, {6, 0, 0, 0, 0, 0, 0, 0}), kIds, false).status, DecodeStatus::value_out_of_range);
  // the invalid-position marker without its status bit, and the bit without the marker
  EXPECT_EQ(decode(raw(0x102, {0, 0, 0, 0, 0x00, 0x00, 0x80, 0}), kIds, false).status, DecodeStatus::value_out_of_range);
  EXPECT_EQ(decode(raw(0x102, {0, 0, 0, 0, 0x01, 0x00, 0x80, 0x10}), kIds, false).status,
            DecodeStatus::value_out_of_range);
  EXPECT_EQ(decode(raw(0x102, {0, 0, 0, 0, 0x00, 0x00, 0x80, 0x10}), kIds, false).status, DecodeStatus::ok);
}

TEST(CanProtocol, SequenceTrackerClassifiesAndWraps) {
  SequenceTracker t;
  EXPECT_EQ(t.check(250).status, SeqStatus::first);
  t.accept(250);
  EXPECT_EQ(t.check(251).status, SeqStatus::in_order);
  EXPECT_EQ(t.check(250).status, SeqStatus::duplicate);
  EXPECT_EQ(t.check(249).status, SeqStatus::stale);
  EXPECT_EQ(t.check(123).status, SeqStatus::stale);  // 127 behind
  const SeqCheck g = t.check(253);
  EXPECT_EQ(g.status, SeqStatus::gap);
  EXPECT_EQ(g.missing, 2);  // 251, 252 lost
  t.accept(255);
  EXPECT_EQ(t.check(0).status, SeqStatus::in_order);  // wrap
  EXPECT_EQ(t.check(255).status, SeqStatus::duplicate);
  const SeqCheck g2 = t.check(3);
  EXPECT_EQ(g2.status, SeqStatus::gap);
  EXPECT_EQ(g2.missing, 3);  // 0, 1, 2 lost across the wrap
  EXPECT_EQ(t.check(127).missing, 127);
  EXPECT_EQ(t.check(127).status, SeqStatus::gap);
  EXPECT_EQ(t.check(128).status, SeqStatus::stale);  // d = 128: more than half the counter behind
  t.reset();
  EXPECT_EQ(t.check(9).status, SeqStatus::first);
}

TEST(CanProtocol, DecodeIsConstexpr) {
  constexpr Message m = decode(Frame{0x101, false, false, false, false, 8, {3, 1, 0x10, 0x00}}, IdMap{0x100}, false);
  static_assert(m.status == DecodeStatus::ok && m.setpoint.dac_code == 0x10, "decode at compile time");
  SUCCEED();
}
