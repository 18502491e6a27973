#pragma once
// Special files for the output-rule tests (io::OutputFile, every --out / --report /
// --lcm-log / Python writer): a private temporary directory (mkdtemp) holding copies of
// /dev/null's and /dev/full's character devices (mknod with their major/minor; needs
// CAP_MKNOD, i.e. root, else the test skips), FIFOs with a reader, sockets, links. The
// system's /dev entries are only stat()ed, never opened or replaced.
#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

namespace pihyst::test {

// A mkdtemp directory, removed with everything in it.
class PrivateDir {
 public:
  PrivateDir() {
    std::string t = (std::filesystem::temp_directory_path() / "pihyst-out-XXXXXX").string();
    if (::mkdtemp(t.data())) path_ = t;
  }
  ~PrivateDir() {
    std::error_code ec;
    if (!path_.empty()) std::filesystem::remove_all(path_, ec);
  }
  PrivateDir(const PrivateDir&) = delete;
  PrivateDir& operator=(const PrivateDir&) = delete;
  bool ok() const { return !path_.empty(); }
  const std::string& path() const { return path_; }
  std::string operator/(const std::string& name) const { return path_ + "/" + name; }
  // The names in it (to see that no temporary is left).
  std::vector<std::string> names() const {
    std::vector<std::string> v;
    for (const auto& e : std::filesystem::directory_iterator(path_)) v.push_back(e.path().filename().string());
    return v;
  }

 private:
  std::string path_;
};

// A character device at `path` with the device numbers of `like` ("/dev/null",
// "/dev/full"); false (errno kept) when mknod is not permitted.
inline bool make_char_device_like(const std::string& path, const char* like) {
  struct stat st {};
  if (::stat(like, &st) != 0 || !S_ISCHR(st.st_mode)) return false;
  return ::mknod(path.c_str(), S_IFCHR | 0666, st.st_rdev) == 0;
}

inline bool is_char_device(const std::string& path, const char* like) {
  struct stat a {}, b {};
  return ::lstat(path.c_str(), &a) == 0 && S_ISCHR(a.st_mode) && ::stat(like, &b) == 0 && a.st_rdev == b.st_rdev;
}

inline bool is_fifo(const std::string& path) {
  struct stat st {};
  return ::lstat(path.c_str(), &st) == 0 && S_ISFIFO(st.st_mode);
}

inline bool is_symlink(const std::string& path) {
  struct stat st {};
  return ::lstat(path.c_str(), &st) == 0 && S_ISLNK(st.st_mode);
}

// A listening AF_UNIX socket file at `path` (kept open while the object lives).
class SocketFile {
 public:
  explicit SocketFile(const std::string& path) {
    fd_ = ::socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strncpy(a.sun_path, path.c_str(), sizeof a.sun_path - 1);
    if (fd_ >= 0 && ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
      ::close(fd_);
      fd_ = -1;
    }
  }
  ~SocketFile() {
    if (fd_ >= 0) ::close(fd_);
  }
  SocketFile(const SocketFile&) = delete;
  SocketFile& operator=(const SocketFile&) = delete;
  bool ok() const { return fd_ >= 0; }

 private:
  int fd_ = -1;
};

// The reading end of a FIFO, opened before any writer (O_NONBLOCK, so the open does not
// wait), read by a thread until the writers are gone: poll() waits for the first writer,
// read() returning 0 after data or a hang-up is the end. Everything read is in text().
class FifoReader {
 public:
  explicit FifoReader(const std::string& path, double timeout_s = 60.0) {
    fd_ = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd_ < 0) return;
    thread_ = std::thread([this, timeout_s] {
      char buf[65536];
      const int slices = static_cast<int>(timeout_s * 10);
      bool seen_writer = false;
      for (int i = 0; i < slices;) {
        pollfd p{fd_, POLLIN, 0};
        const int r = ::poll(&p, 1, 100);
        if (r == 0) {
          ++i;
          continue;
        }
        if (r < 0 && errno == EINTR) continue;
        const ssize_t n = ::read(fd_, buf, sizeof buf);
        if (n > 0) {
          text_.append(buf, static_cast<std::size_t>(n));
          seen_writer = true;
        } else if (n == 0) {
          if (seen_writer || (p.revents & POLLHUP)) break;  // the writer closed
          std::this_thread::sleep_for(std::chrono::milliseconds(5));
        } else if (errno != EAGAIN && errno != EINTR) {
          break;
        }
      }
    });
  }
  ~FifoReader() { close(); }
  FifoReader(const FifoReader&) = delete;
  FifoReader& operator=(const FifoReader&) = delete;
  bool ok() const { return fd_ >= 0; }
  // Waits for the end (the writer closed, or the time-out) and closes the reading end.
  const std::string& text() {
    close();
    return text_;
  }

 private:
  void close() {
    if (thread_.joinable()) thread_.join();
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }
  int fd_ = -1;
  std::thread thread_;
  std::string text_;
};

}  // namespace pihyst::test
