#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <string>

#include <locale>
#include <sstream>
#include <vector>

#include <pihyst/io/csv.hpp>
#include <pihyst/io/model_file.hpp>
#include <pihyst/text/number_parse.hpp>
#include <pihyst/text/number_text.hpp>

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
  EXPECT_EQ(error_of("t,z\n"), "traj.csv: empty: no data rows after the header");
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

namespace {

// Bounded CSV input: what the CSV reader accepts and how its messages stay bounded.
TEST(Csv, ByteOrderMarkSubnormalsAndIgnoredTextColumns) {
  const auto t = pihyst::io::parse_csv("\xEF\xBB\xBFt,z,note\n0,5e-324,first row\n1e-310,2,\"x\"\n", "b.csv", {"t", "z"});
  ASSERT_EQ(t.rows(), 2u);
  EXPECT_EQ(t.column("z")[0], 4.9406564584124654e-324);  // the smallest subnormal (2^-1074)
  EXPECT_EQ(t.column("t")[1], 1e-310);
  EXPECT_EQ(t.header, (std::vector<std::string>{"t", "z", "note"}));
  EXPECT_THROW(t.column("note"), pihyst::io::InputError);  // text columns are not parsed, and not kept
  // a leading '+' reads; hex, commas and trailing text do not (from_chars, no locale)
  EXPECT_EQ(pihyst::io::parse_csv("t,z\n+1,2\n", "p.csv", {"t", "z"}).column("t")[0], 1.0);
  for (const char* bad : {"0x10", "1,5", "1.5abc", " 1e", "--1"}) {
    double v = 0;
    EXPECT_NE(pihyst::text::parse_number(bad, v), pihyst::text::NumberParse::ok) << bad;
  }
}

// The duplicate-header check is linear: a million distinct columns parse (the old pairwise
// check took hours), and a repeat at the very end is found. No time is asserted.
TEST(Csv, WideHeaderIsCheckedInLinearTime) {
  std::string header = "t,z";
  for (int i = 0; i < 1000000; ++i) header += ",c" + std::to_string(i);
  std::string row = "0,1";
  for (int i = 0; i < 1000000; ++i) row += ",x";
  const auto t = pihyst::io::parse_csv(header + "\n" + row + "\n", "w.csv", {"t", "z"});
  EXPECT_EQ(t.header.size(), 1000002u);
  try {
    pihyst::io::parse_csv(header + ",c999999\n", "w.csv", {"t", "z"});
    FAIL();
  } catch (const pihyst::io::InputError& e) {
    EXPECT_STREQ(e.what(), "w.csv line 1: header repeats column 'c999999'");
  }
}

// Numbers print the same whatever the process locale: a host that installs a global C++
// locale with a decimal comma and digit grouping changes no message (to_chars, and the
// TOML value echo imbues the classic locale).
struct CommaGrouping : std::numpunct<char> {
  char do_decimal_point() const override { return ','; }
  char do_thousands_sep() const override { return '.'; }
  std::string do_grouping() const override { return "\3"; }
};

TEST(Csv, NumbersDoNotDependOnTheLocale) {
  const std::locale saved = std::locale::global(std::locale(std::locale::classic(), new CommaGrouping));
  std::ostringstream probe;
  probe << 12345 << ' ' << 0.5;
  const std::string grouped = probe.str();
  EXPECT_EQ(pihyst::text::number_text(0.5), "0.5");
  EXPECT_EQ(pihyst::text::exact_number_text(0.1), "0.10000000000000001");
  double v = 0;
  EXPECT_EQ(pihyst::text::parse_number("2.5", v), pihyst::text::NumberParse::ok);
  EXPECT_EQ(v, 2.5);
  std::string msg;
  try {
    (void)pihyst::io::parse_model("name = 12345\n", "l.toml");
  } catch (const pihyst::io::InputError& e) {
    msg = e.what();
  }
  std::locale::global(saved);
  EXPECT_EQ(grouped, "12.345 0,5");  // the locale is in effect: the checks above could fail
  EXPECT_EQ(msg, "l.toml:1: name = 12345: expected a string, got a single number");
}

}  // namespace
