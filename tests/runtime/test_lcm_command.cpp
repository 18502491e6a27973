// Decoding of command frames off the bus: malformed frames are refused with a reason,
// before LCM's generated decoder could allocate what the frame claims.
#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <vector>

#include <pihyst/lcm/lcm_publisher.hpp>
#include <pihyst_lcm/command_t.hpp>

namespace {

std::vector<std::uint8_t> encode(const pihyst_lcm::command_t& c) {
  std::vector<std::uint8_t> buf(static_cast<std::size_t>(c.getEncodedSize()));
  EXPECT_EQ(c.encode(buf.data(), 0, static_cast<int>(buf.size())), static_cast<int>(buf.size()));
  return buf;
}

pihyst_lcm::command_t sines(int n) {
  pihyst_lcm::command_t c{};
  c.action = "trajectory";
  c.kind = "sines";
  c.n_components = n;
  c.amplitudes_um.assign(static_cast<std::size_t>(n), 1.0);
  c.frequencies_hz.assign(static_cast<std::size_t>(n), 5.0);
  c.phases_rad.assign(static_cast<std::size_t>(n), 0.0);
  return c;
}

// Offset of n_components in the frame: fingerprint, two int64, two strings, 7 x 8 bytes.
std::size_t n_offset(const pihyst_lcm::command_t& c) {
  return 8 + 16 + (4 + c.action.size() + 1) + (4 + c.kind.size() + 1) + 56;
}

void put_i32(std::vector<std::uint8_t>& b, std::size_t at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b[at + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(v >> (24 - 8 * i));
}

std::string decode(const std::vector<std::uint8_t>& b) {
  pihyst_lcm::command_t out;
  return pihyst::lcm::decode_command(b.data(), b.size(), out);
}

TEST(LcmCommandDecode, ValidFramesDecode) {
  const auto c = sines(3);
  const auto b = encode(c);
  pihyst_lcm::command_t out;
  EXPECT_EQ(pihyst::lcm::decode_command(b.data(), b.size(), out), "");
  EXPECT_EQ(out.kind, "sines");
  EXPECT_EQ(out.frequencies_hz.size(), 3u);
  pihyst_lcm::command_t arm{};
  arm.action = "arm";
  EXPECT_EQ(decode(encode(arm)), "");
}

TEST(LcmCommandDecode, HugeOrNegativeArrayLengthIsRefusedBeforeDecoding) {
  const auto c = sines(2);
  auto b = encode(c);
  put_i32(b, n_offset(c), 0x7fffffffu);  // would be 3 x 16 GiB in the generated decoder
  // one range, the same as validate_command's
  EXPECT_EQ(decode(b), "command.n_components = 2147483647: must be in [1, 16] (the number of sines of kind \"sines\"; 0 for other commands)");
  put_i32(b, n_offset(c), 0xffffffffu);
  EXPECT_EQ(decode(b), "command.n_components = -1: must be in [1, 16] (the number of sines of kind \"sines\"; 0 for other commands)");
  put_i32(b, n_offset(c), 3u);  // claims more than the frame holds
  EXPECT_EQ(decode(b), "command frame of " + std::to_string(b.size()) +
                           " bytes: does not match command.n_components = 3");
}

TEST(LcmCommandDecode, TruncatedCorruptAndForeignFramesAreRefused) {
  const auto c = sines(1);
  auto b = encode(c);
  EXPECT_EQ(decode(std::vector<std::uint8_t>(b.begin(), b.begin() + 20)),
            "command frame truncated or corrupt at command.action");
  auto bad_len = b;
  put_i32(bad_len, 24, 100000u);  // action length beyond the frame
  EXPECT_EQ(decode(bad_len), "command frame truncated or corrupt at command.action");
  auto foreign = b;
  foreign[0] ^= 0xff;  // fingerprint of another type
  EXPECT_EQ(decode(foreign), "command frame: not a pihyst_lcm.command_t (wrong fingerprint; a sender built from an older "
                             "lcm/command_t.lcm, without turnaround, has another)");
  EXPECT_EQ(decode(std::vector<std::uint8_t>(b.begin(), b.begin() + 5)), decode(foreign));  // too short for one
  EXPECT_EQ(decode(std::vector<std::uint8_t>(5000, 0)), "command frame of 5000 bytes: larger than 4096");
}

}  // namespace
