#include "pihyst/io/atomic_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <vector>

#include "pihyst/io/input_error.hpp"
#include "pihyst/io/input_file.hpp"

namespace pihyst::io {
namespace {

std::string errno_text(int e) { return std::string(std::strerror(e)); }

// The directory part ("." for a bare name) and the file name.
void split_path(const std::string& path, std::string& dir, std::string& name) {
  const auto slash = path.find_last_of('/');
  if (slash == std::string::npos) {
    dir = ".";
    name = path;
  } else {
    dir = slash == 0 ? "/" : path.substr(0, slash);
    name = path.substr(slash + 1);
  }
}

mode_t new_file_mode(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode)) return st.st_mode & 07777;
  const mode_t mask = ::umask(0);  // read the umask (single-threaded tools)
  ::umask(mask);
  return static_cast<mode_t>(0666 & ~mask);
}

}  // namespace

void check_output_path(const std::string& path, const std::string& option) {
  if (path.empty()) throw InputError(option + " '': the output path is empty (it must name a file)");
  const std::string p = path_text(path);
  if (path.back() == '/')
    throw InputError(option + " " + p + ": names a directory (ends in '/'); it must name a file");
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode))
    throw InputError(option + " " + p + ": is a directory; it must name a file");
  std::string dir, name;
  split_path(path, dir, name);
  if (::stat(dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode))
    throw InputError(option + " " + p + ": the directory " + path_text(dir) + " does not exist");
}

void write_file_atomically(const std::string& path, const std::string& text) {
  check_output_path(path, "output");
  const std::string p = path_text(path);
  std::string dir, name;
  split_path(path, dir, name);
  std::string tmpl = (dir == "/" ? std::string("/") : dir + "/") + "." + name + ".XXXXXX";
  std::vector<char> buf(tmpl.begin(), tmpl.end());
  buf.push_back('\0');
  const mode_t mode = new_file_mode(path);
  const int fd = ::mkstemp(buf.data());  // O_CREAT | O_EXCL: a name nobody has
  if (fd < 0) throw InputError(p + ": cannot write (" + errno_text(errno) + ")");
  const std::string tmp(buf.data());
  auto fail = [&](const std::string& what, int e) {
    ::close(fd);
    ::unlink(tmp.c_str());
    throw InputError(p + ": " + what + " (" + errno_text(e) + ")");
  };
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      fail("write failed", errno);
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fchmod(fd, mode) != 0) fail("cannot set the file mode", errno);
  if (::fsync(fd) != 0) fail("fsync failed", errno);
  if (::close(fd) != 0) {
    const int e = errno;
    ::unlink(tmp.c_str());
    throw InputError(p + ": write failed (" + errno_text(e) + ")");
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const int e = errno;
    ::unlink(tmp.c_str());
    throw InputError(p + ": cannot rename the temporary file into place (" + errno_text(e) + ")");
  }
  // The rename is durable once the directory entry is.
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    const int rc = ::fsync(dfd);
    const int e = errno;
    ::close(dfd);
    if (rc != 0 && e != EINVAL) throw InputError(p + ": written, but fsync of its directory failed (" + errno_text(e) + ")");
  }
}

}  // namespace pihyst::io
