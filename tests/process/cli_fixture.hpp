#pragma once
// Runs the pihyst command line as a user would: a scratch directory per test, real
// files, a real process, its exit code and output captured.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "process_support.hpp"

namespace pihyst::test {

struct CliResult {
  int code = -1;
  std::string out, err;
};

class CliFixture : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/pihyst-cli-XXXXXX";
    ASSERT_NE(::mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
  }
  void TearDown() override { std::system(("rm -rf '" + dir_ + "'").c_str()); }

  std::string path(const std::string& name) const { return dir_ + "/" + name; }
  std::string write(const std::string& name, const std::string& text) const {
    std::ofstream(path(name), std::ios::binary) << text;
    return path(name);
  }
  CliResult run(const std::string& args) const { return run_program(PIHYST_CLI, args); }
  // Any program; args is a sh command-line tail (quote paths with q()).
  CliResult run_program(const std::string& program, const std::string& args) const {
    const std::string cmd = q(program) + " " + args + " >" + q(path("stdout")) + " 2>" + q(path("stderr"));
    CliResult r;
    r.code = sh(cmd);
    r.out = slurp(path("stdout"));
    r.err = slurp(path("stderr"));
    return r;
  }

  // t,z from a t,x,z file written by `pihyst simulate` (the plant's output as a desired
  // trajectory), into `name` in the scratch directory.
  std::string trajectory_from(const std::string& sim_csv, const std::string& name) const {
    std::istringstream in(slurp(sim_csv));
    std::string line, traj = "t,z\n";
    std::getline(in, line);
    EXPECT_EQ(line, "t,x,z");
    while (std::getline(in, line)) {
      const auto c1 = line.find(','), c2 = line.rfind(',');
      traj += line.substr(0, c1) + "," + line.substr(c2 + 1) + "\n";
    }
    return write(name, traj);
  }

  std::string dir_;
};

}  // namespace pihyst::test
