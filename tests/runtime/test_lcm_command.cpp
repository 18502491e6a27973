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
                           " bytes: does not match command.n_components = 3 and a command.axis string at its end");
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
                             "lcm/command_t.lcm, without turnaround or axis, has another)");
  EXPECT_EQ(decode(std::vector<std::uint8_t>(b.begin(), b.begin() + 5)), decode(foreign));  // too short for one
  EXPECT_EQ(decode(std::vector<std::uint8_t>(5000, 0)), "command frame of 5000 bytes: larger than 4096");
}

// The axis string is the frame's last field: its length must end the frame exactly.
TEST(LcmCommandDecode, TheAxisStringMustEndTheFrame) {
  auto c = sines(1);
  c.axis = "y";
  auto b = encode(c);
  pihyst_lcm::command_t out;
  ASSERT_EQ(pihyst::lcm::decode_command(b.data(), b.size(), out), "");
  EXPECT_EQ(out.axis, "y");
  const std::size_t at = b.size() - 4 - 2;  // int32 length ("y" and its NUL), then the bytes
  put_i32(b, at, 3u);
  EXPECT_EQ(decode(b), "command frame of " + std::to_string(b.size()) +
                           " bytes: does not match command.n_components = 1 and a command.axis string at its end");
  put_i32(b, at, 0u);
  EXPECT_NE(decode(b), "");
  auto extra = encode(c);
  extra.push_back(0);  // a byte beyond the axis string
  EXPECT_NE(decode(extra), "");
}

// A trajectory command addresses one axis by its [[axis]] name; arm and disarm every axis.
TEST(LcmCommandValidate, AxisAddressing) {
  pihyst_lcm::command_t tri{};
  tri.action = "trajectory";
  tri.kind = "triangle";
  tri.frequency_hz = 2.0;
  tri.z_min_um = 1.0;
  tri.z_max_um = 5.0;
  const std::vector<std::string> xy = {"x", "y"};
  std::size_t axis = 99;
  pihyst::runtime::TrajectorySpec spec;
  EXPECT_EQ(pihyst::lcm::validate_command(tri, &spec, xy, &axis), "");
  EXPECT_EQ(axis, 0u);  // "" is the first axis
  tri.axis = "y";
  EXPECT_EQ(pihyst::lcm::validate_command(tri, &spec, xy, &axis), "");
  EXPECT_EQ(axis, 1u);
  tri.axis = "z";
  EXPECT_EQ(pihyst::lcm::validate_command(tri, &spec, xy, &axis),
            "command.axis = \"z\": no such axis (the loop's axes: \"x\", \"y\"; \"\" is the first)");
  EXPECT_EQ(pihyst::lcm::validate_command(tri, &spec, {}, &axis), "command.axis = \"z\": the loop has one axis; leave axis \"\"");
  pihyst_lcm::command_t arm{};
  arm.action = "disarm";
  EXPECT_EQ(pihyst::lcm::validate_command(arm, nullptr, xy), "");
  arm.axis = "x";
  EXPECT_EQ(pihyst::lcm::validate_command(arm, nullptr, xy),
            "command.axis = \"x\": disarm acts on every axis (the loop arms and disarms as one); leave axis \"\"");
}

}  // namespace
