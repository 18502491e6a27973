#pragma once
// Runs the pihyst command line as a user would: a scratch directory per test, real
// files, a real process, its exit code and output captured.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

namespace pihyst::test {

struct CliResult {
  int code = -1;
  std::string out, err;
};

inline std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline bool exists(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0;
}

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
  CliResult run(const std::string& args) const {
    const std::string cmd = std::string(PIHYST_CLI) + " " + args + " >'" + path("stdout") + "' 2>'" + path("stderr") + "'";
    const int status = std::system(cmd.c_str());
    CliResult r;
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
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
