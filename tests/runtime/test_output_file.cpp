// The one output rule (docs/cli.md "Outputs") (io::OutputFile, io::write_file_atomically). A regular
// file is replaced atomically (and never lost on a failure), a symlink's target is what is
// replaced, a character device or FIFO is written in place (every write and the close
// checked), and the rest is refused. Device nodes are copies made in a private mkdtemp
// directory (special_files.hpp); the system's /dev entries are never written.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <fstream>
#include <sstream>
#include <string>

#include <pihyst/io/atomic_file.hpp>
#include <pihyst/io/input_error.hpp>

#include "special_files.hpp"

namespace {

using pihyst::io::InputError;
using pihyst::io::OutputFile;
using pihyst::io::write_file_atomically;
using pihyst::test::PrivateDir;

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
void put(const std::string& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }

// The message of the InputError `f` throws ("" if none).
template <class F>
std::string error_of(F f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

mode_t mode_of(const std::string& p) {
  struct stat st {};
  ::stat(p.c_str(), &st);
  return st.st_mode & 07777;
}

#define NEED_MKNOD(dir, path, like) /* skips the test where mknod is refused */                                                              \
  if (!pihyst::test::make_char_device_like(path, like))                                         \
  GTEST_SKIP() << "mknod of a character device is not permitted here (" << std::strerror(errno) \
               << "); these cases need root"

TEST(OutputFile, RegularFileIsReplacedAtomicallyWithItsModeAndNoTemporaryLeft) {
  PrivateDir d;
  ASSERT_TRUE(d.ok());
  put(d / "out.csv", "old\n");
  ::chmod((d / "out.csv").c_str(), 0640);
  write_file_atomically(d / "out.csv", "new\n", "--out");
  EXPECT_EQ(slurp(d / "out.csv"), "new\n");
  EXPECT_EQ(mode_of(d / "out.csv"), 0640u);
  EXPECT_EQ(d.names(), std::vector<std::string>{"out.csv"});
  write_file_atomically(d / "fresh.csv", "x", "--out");  // a new name
  EXPECT_EQ(slurp(d / "fresh.csv"), "x");
}

TEST(OutputFile, AnAbandonedOrFailedWriteLeavesTheOldFileIntact) {
  PrivateDir d;
  ASSERT_TRUE(d.ok());
  put(d / "keep.toml", "precious\n");
  {
    OutputFile f(d / "keep.toml", "--out");
    f.write(std::string(100000, 'x'));
  }  // destroyed without commit: an error path
  EXPECT_EQ(slurp(d / "keep.toml"), "precious\n");
  EXPECT_EQ(d.names(), std::vector<std::string>{"keep.toml"});

  // A write that really fails on a regular file: a file-size limit (EFBIG) in a child.
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::signal(SIGXFSZ, SIG_IGN);
    rlimit lim{4096, 4096};
    ::setrlimit(RLIMIT_FSIZE, &lim);
    const std::string msg = error_of([&] { write_file_atomically(d / "keep.toml", std::string(1 << 20, 'y'), "--out"); });
    const bool named = msg.find("--out " + (d / "keep.toml") + ": write failed (File too large)") != std::string::npos &&
                       msg.find("an existing file is left as it was") != std::string::npos;
    ::_exit(named ? 0 : 1);
  }
  int st = 0;
  ASSERT_EQ(::waitpid(pid, &st, 0), pid);
  ASSERT_TRUE(WIFEXITED(st));
  EXPECT_EQ(WEXITSTATUS(st), 0) << "the EFBIG failure did not raise an error naming --out and the path";
  EXPECT_EQ(slurp(d / "keep.toml"), "precious\n");
  EXPECT_EQ(d.names(), std::vector<std::string>{"keep.toml"});
}

TEST(OutputFile, CharacterDevicesAreWrittenInPlaceAndEnospcIsAnError) {
  PrivateDir d;
  ASSERT_TRUE(d.ok());
  NEED_MKNOD(d, d / "null", "/dev/null");
  ASSERT_TRUE(pihyst::test::make_char_device_like(d / "full", "/dev/full"));
  write_file_atomically(d / "null", "t,x,z\n0,1,2\n", "--out");
  EXPECT_TRUE(pihyst::test::is_char_device(d / "null", "/dev/null")) << "the device node was replaced";
  const std::string msg = error_of([&] { write_file_atomically(d / "full", "t,x,z\n0,1,2\n", "--out"); });
  EXPECT_EQ(msg, "--out " + (d / "full") + ": write failed (No space left on device)");
  EXPECT_TRUE(pihyst::test::is_char_device(d / "full", "/dev/full"));
  // the streaming writer as well (ffctl's log): the first failing write throws
  OutputFile f(d / "full", "lcm.log_file");
  EXPECT_TRUE(f.in_place());
  EXPECT_NE(error_of([&] { f.write("abc", 3); }).find("lcm.log_file " + (d / "full") + ": write failed (No space left"),
            std::string::npos);
  auto names = d.names();
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"full", "null"}));  // no temporary, nothing replaced
}

TEST(OutputFile, FifoWithAReaderGetsEveryByteAndStaysAFifo) {
  PrivateDir d;
  ASSERT_TRUE(d.ok());
  ASSERT_EQ(::mkfifo((d / "pipe").c_str(), 0600), 0);
  std::string text;
  for (int i = 0; i < 50000; ++i) text += std::to_string(i) + ",1.5\n";  // several pipe buffers
  pihyst::test::FifoReader reader(d / "pipe");
  ASSERT_TRUE(reader.ok());
  write_file_atomically(d / "pipe", text, "--out");
  EXPECT_EQ(reader.text(), text);
  EXPECT_TRUE(pihyst::test::is_fifo(d / "pipe"));
  EXPECT_EQ(d.names(), std::vector<std::string>{"pipe"});
}

TEST(OutputFile, FifoWithoutAReaderOrWhoseReaderLeavesIsAnErrorNotASignal) {
  PrivateDir d;
  ASSERT_TRUE(d.ok());
  ASSERT_EQ(::mkfifo((d / "pipe").c_str(), 0600), 0);
  EXPECT_EQ(error_of([&] { write_file_atomically(d / "pipe", "x", "--report"); }),
            "--report " + (d / "pipe") + ": is a FIFO with no reader (start the reader first)");
  // a reader that leaves before the end: EPIPE, and SIGPIPE does not end the process
  const int rfd = ::open((d / "pipe").c_str(), O_RDONLY | O_NONBLOCK);
  ASSERT_GE(rfd, 0);
  OutputFile f(d / "pipe", "--out");
  ::close(rfd);
  EXPECT_EQ(error_of([&] { f.write(std::string(200000, 'z')); }),
            "--out " + (d / "pipe") + ": the reader closed it before the end (Broken pipe)");
  sigset_t pending;
  sigemptyset(&pending);
  ::sigpending(&pending);
  EXPECT_FALSE(sigismember(&pending, SIGPIPE)) << "a SIGPIPE was left pending";
  EXPECT_TRUE(pihyst::test::is_fifo(d / "pipe"));
}

TEST(OutputFile, APipeBehindAProcFdLinkIsWrittenInPlace) {
  // `--out /dev/stdout` or `--out >(gzip > x.gz)`: a magic link to a pipe
  int p[2];
  ASSERT_EQ(::pipe(p), 0);
  const std::string path = "/proc/self/fd/" + std::to_string(p[1]);
  write_file_atomically(path, "through the pipe\n", "--out");
  ::close(p[1]);
  char buf[64] = {};
  const ssize_t n = ::read(p[0], buf, sizeof buf);
  ::close(p[0]);
  EXPECT_EQ(std::string(buf, n > 0 ? static_cast<std::size_t>(n) : 0), "through the pipe\n");
}

TEST(OutputFile, SymlinksAreFollowedAndTheirTargetReplaced) {
  PrivateDir d;
  ASSERT_TRUE(d.ok());
  std::filesystem::create_directory(d / "data");
  put(d / "data/model.toml", "old");
  ::chmod((d / "data/model.toml").c_str(), 0600);
  ASSERT_EQ(::symlink("data/model.toml", (d / "link").c_str()), 0);  // relative
  ASSERT_EQ(::symlink((d / "link").c_str(), (d / "link2").c_str()), 0);  // a chain, absolute
  write_file_atomically(d / "link", "new via link", "--out");
  EXPECT_TRUE(pihyst::test::is_symlink(d / "link")) << "the link was replaced by a file";
  EXPECT_EQ(slurp(d / "data/model.toml"), "new via link");
  EXPECT_EQ(mode_of(d / "data/model.toml"), 0600u);
  write_file_atomically(d / "link2", "new via two links", "--out");
  EXPECT_TRUE(pihyst::test::is_symlink(d / "link2") && pihyst::test::is_symlink(d / "link"));
  EXPECT_EQ(slurp(d / "data/model.toml"), "new via two links");
  // no temporary in either directory
  auto names = d.names();
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"data", "link", "link2"}));
  // a dangling link into an existing directory: the target is created, the link kept
  ASSERT_EQ(::symlink("data/new.csv", (d / "dangling").c_str()), 0);
  write_file_atomically(d / "dangling", "created", "--out");
  EXPECT_TRUE(pihyst::test::is_symlink(d / "dangling"));
  EXPECT_EQ(slurp(d / "data/new.csv"), "created");
}

TEST(OutputFile, ALinkToADeviceWritesTheDeviceInPlace) {
  PrivateDir d;
  ASSERT_TRUE(d.ok());
  NEED_MKNOD(d, d / "null", "/dev/null");
  ASSERT_EQ(::symlink("null", (d / "to-null").c_str()), 0);
  write_file_atomically(d / "to-null", "discarded", "--out");
  EXPECT_TRUE(pihyst::test::is_char_device(d / "null", "/dev/null"));
  EXPECT_TRUE(pihyst::test::is_symlink(d / "to-null"));
}

TEST(OutputFile, WhatCannotBeWrittenIsRefusedBeforeAnythingIsWritten) {
  PrivateDir d;
  ASSERT_TRUE(d.ok());
  const auto refusal = [&](const std::string& p) {
    return error_of([&] { write_file_atomically(p, "x", "--out"); });
  };
  std::filesystem::create_directory(d / "dir");
  EXPECT_EQ(refusal(d / "dir"), "--out " + (d / "dir") + ": is a directory; it must name a file");
  ASSERT_EQ(::symlink("dir", (d / "to-dir").c_str()), 0);
  EXPECT_EQ(refusal(d / "to-dir"), "--out " + (d / "to-dir") + ": is a directory; it must name a file");
  pihyst::test::SocketFile sock(d / "sock");
  ASSERT_TRUE(sock.ok());
  EXPECT_EQ(refusal(d / "sock"), "--out " + (d / "sock") + ": is a socket; an output must be a file, a FIFO or a character device");
  ASSERT_EQ(::symlink("missing/x.csv", (d / "into-missing").c_str()), 0);
  EXPECT_EQ(refusal(d / "into-missing"), "--out " + (d / "into-missing") + ": is a symbolic link to " + (d / "missing/x.csv") +
                                             ", whose directory " + (d / "missing") + " does not exist");
  ASSERT_EQ(::symlink("loop-b", (d / "loop-a").c_str()), 0);
  ASSERT_EQ(::symlink("loop-a", (d / "loop-b").c_str()), 0);
  EXPECT_EQ(refusal(d / "loop-a"), "--out " + (d / "loop-a") + ": too many levels of symbolic links");
  EXPECT_EQ(refusal(d / "nodir/x.csv"), "--out " + (d / "nodir/x.csv") + ": the directory " + (d / "nodir") + " does not exist");
  put(d / "plain", "p");
  EXPECT_EQ(refusal(d / "plain/x.csv"), "--out " + (d / "plain/x.csv") + ": the directory " + (d / "plain") + " is not a directory");
  const bool blk = ::mknod((d / "blk").c_str(), S_IFBLK | 0600, makedev(7, 0)) == 0;  // a node only: nothing opens it
  if (blk) {
    EXPECT_EQ(refusal(d / "blk"), "--out " + (d / "blk") +
                                      ": is a block device; not writing over it (an output must be a file, a FIFO or a character device)");
  }
  // check_output_path gives the same refusals, without writing
  EXPECT_THROW(pihyst::io::check_output_path(d / "sock", "--out"), InputError);
  EXPECT_THROW(pihyst::io::check_output_path(d / "into-missing", "--out"), InputError);
  EXPECT_NO_THROW(pihyst::io::check_output_path(d / "dangling-ok", "--out"));
  // nothing was created or replaced by any refusal
  auto names = d.names();
  std::sort(names.begin(), names.end());
  std::vector<std::string> expect{"dir", "into-missing", "loop-a", "loop-b", "plain", "sock", "to-dir"};
  if (blk) expect.insert(expect.begin(), "blk");
  EXPECT_EQ(names, expect);
}

}  // namespace
