#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <string>

#include <pihyst/io/csv.hpp>

namespace {

using pihyst::io::InputError;
using pihyst::io::parse_csv;

std::string error_of(const std::string& text, bool check_time = false) {
  try {
    const auto t = parse_csv(text, "traj.csv", {"t", "z"});
    if (check_time) pihyst::io::require_increasing_time(t, "traj.csv");
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Csv, ParsesColumnsByName) {
  const auto t = parse_csv("t, z ,extra\r\n0,1.5,9\n\n0.1,-2e-3,8\n", "traj.csv", {"z", "t"});
  ASSERT_EQ(t.rows(), 2u);
  EXPECT_EQ(t.column("z")[1], -2e-3);
  EXPECT_EQ(t.column("t")[1], 0.1);
  EXPECT_EQ(t.lines[1], 4u);  // blank line skipped, numbering kept
}

TEST(Csv, BadInputNamesLineColumnAndValue) {
  EXPECT_EQ(error_of(""), "traj.csv: empty file (expected a header line and data rows)");
  EXPECT_EQ(error_of("t,z\n"), "traj.csv: no data rows after the header");
  EXPECT_EQ(error_of("time,z\n0,1\n"), "traj.csv line 1: header must have the columns t,z (found: time,z)");
  EXPECT_EQ(error_of("t,z\n0,1\n1,2,3\n"), "traj.csv line 3: 3 fields, expected 2 (as in the header)");
  EXPECT_EQ(error_of("t,z\n0,abc\n"), "traj.csv line 2, column z: 'abc' is not a number");
  EXPECT_EQ(error_of("t,z\n0,\n"), "traj.csv line 2, column z: '' is not a number");
  EXPECT_EQ(error_of("t,z\n0,nan\n"), "traj.csv line 2, column z: nan is not a finite number");
  EXPECT_EQ(error_of("t,z\n0,1e999\n"), "traj.csv line 2, column z: 1e999 is not a finite number (beyond the range of a double)");
  EXPECT_EQ(error_of("t,z\n0,1\n0,2\n", true),
            "traj.csv line 3, column t: 0 is not after the previous t = 0 (time must increase)");
  EXPECT_EQ(error_of("t,t\n0,1\n"), "traj.csv line 1: header repeats column 't'");
}

TEST(Csv, WriteIsAtomicAndReadsBack) {
  const std::string path = ::testing::TempDir() + "/pihyst_csv_test_" + std::to_string(::getpid()) + ".csv";
  const std::vector<double> a{0.1, 1.0 / 3.0}, b{-5, 1e-300};
  pihyst::io::write_csv(path, {"a", "b"}, {&a, &b});
  const auto t = pihyst::io::read_csv(path, {"a", "b"});
  EXPECT_EQ(t.column("a")[1], 1.0 / 3.0);  // 17 significant digits: lossless
  EXPECT_EQ(t.column("b")[1], 1e-300);
  std::ifstream tmp(path + ".tmp");
  EXPECT_FALSE(tmp.good());
  std::remove(path.c_str());
  EXPECT_THROW(pihyst::io::write_csv("/nonexistent-dir/x.csv", {"a"}, {&a}), InputError);
}

}  // namespace
