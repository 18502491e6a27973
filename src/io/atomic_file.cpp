#include "pihyst/io/atomic_file.hpp"

#include <fcntl.h>
#include <pthread.h>
#include <signal.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstdlib>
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

bool is_directory(const std::string& dir) {
  struct stat st {};
  return ::stat(dir.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

// The file a dangling link chain ends at (each relative link read against its own
// directory); throws on a loop.
std::string dangling_target(const std::string& path, const std::string& head) {
  std::string cur = path;
  for (int depth = 0; depth < 40; ++depth) {
    struct stat st {};
    if (::lstat(cur.c_str(), &st) != 0 || !S_ISLNK(st.st_mode)) return cur;
    std::vector<char> buf(PATH_MAX + 1);
    const ssize_t n = ::readlink(cur.c_str(), buf.data(), buf.size() - 1);
    if (n < 0) throw InputError(head + ": cannot read the symbolic link " + path_text(cur) + " (" + errno_text(errno) + ")");
    const std::string link(buf.data(), static_cast<std::size_t>(n));
    if (link.empty()) throw InputError(head + ": the symbolic link " + path_text(cur) + " is empty");
    if (link.front() == '/') {
      cur = link;
    } else {
      const auto slash = cur.find_last_of('/');
      cur = slash == std::string::npos ? link : cur.substr(0, slash + 1) + link;  // against the link's own directory
    }
  }
  throw InputError(head + ": too many levels of symbolic links");
}

// SIGPIPE stays off while writing to a FIFO whose reader may leave: the write fails
// with EPIPE (an error naming the path) instead of the signal ending the process.
class SigpipeGuard {
 public:
  explicit SigpipeGuard(bool active) {
    if (!active) return;
    sigemptyset(&set_);
    sigaddset(&set_, SIGPIPE);
    sigset_t pending;
    sigemptyset(&pending);
    was_pending_ = sigpending(&pending) == 0 && sigismember(&pending, SIGPIPE) == 1;
    ok_ = pthread_sigmask(SIG_BLOCK, &set_, &old_) == 0;
  }
  // A SIGPIPE this thread raised while blocked is taken here, never delivered later.
  void consume() noexcept {
    if (!ok_ || was_pending_) return;
    timespec zero{0, 0};
    while (sigtimedwait(&set_, nullptr, &zero) == SIGPIPE) {
    }
  }
  ~SigpipeGuard() {
    if (ok_) pthread_sigmask(SIG_SETMASK, &old_, nullptr);
  }
  SigpipeGuard(const SigpipeGuard&) = delete;
  SigpipeGuard& operator=(const SigpipeGuard&) = delete;

 private:
  sigset_t set_{}, old_{};
  bool was_pending_ = false, ok_ = false;
};

}  // namespace

OutputTarget resolve_output_path(const std::string& path, const std::string& option) {
  if (path.empty()) throw InputError(option + " '': the output path is empty (it must name a file)");
  const std::string head = option + " " + path_text(path);
  if (path.back() == '/') throw InputError(head + ": names a directory (ends in '/'); it must name a file");
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) {  // follows every link
    if (S_ISDIR(st.st_mode)) throw InputError(head + ": is a directory; it must name a file");
    if (S_ISCHR(st.st_mode) || S_ISFIFO(st.st_mode)) return {OutputTarget::Kind::in_place, path};
    if (S_ISSOCK(st.st_mode))
      throw InputError(head + ": is a socket; an output must be a file, a FIFO or a character device");
    if (S_ISBLK(st.st_mode))
      throw InputError(head + ": is a block device; not writing over it (an output must be a file, a FIFO or a character device)");
    if (!S_ISREG(st.st_mode)) throw InputError(head + ": is not a file, a FIFO or a character device");
    std::string target = path;
    struct stat lst {};
    if (::lstat(path.c_str(), &lst) == 0 && S_ISLNK(lst.st_mode)) {
      // the link's final target is what is replaced (the kernel resolves it, /proc links too)
      char* real = ::realpath(path.c_str(), nullptr);
      if (!real) throw InputError(head + ": cannot resolve the symbolic link (" + errno_text(errno) + ")");
      target = real;
      std::free(real);
    }
    return {OutputTarget::Kind::replace, target};
  }
  const int e = errno;
  if (e == ELOOP) throw InputError(head + ": too many levels of symbolic links");
  if (e != ENOENT) {
    std::string dir, name;
    split_path(path, dir, name);
    if (e == ENOTDIR) throw InputError(head + ": the directory " + path_text(dir) + " is not a directory");
    throw InputError(head + ": cannot reach it (" + errno_text(e) + ")");
  }
  struct stat lst {};
  std::string target = path;
  const bool link = ::lstat(path.c_str(), &lst) == 0 && S_ISLNK(lst.st_mode);
  if (link) target = dangling_target(path, head);
  std::string dir, name;
  split_path(target, dir, name);
  if (name.empty() || name == "." || name == "..")
    throw InputError(head + (link ? ": is a symbolic link to " + path_text(target) : std::string()) +
                     ": it must name a file");
  if (!is_directory(dir)) {
    if (link)
      throw InputError(head + ": is a symbolic link to " + path_text(target) + ", whose directory " + path_text(dir) +
                       " does not exist");
    throw InputError(head + ": the directory " + path_text(dir) + " does not exist");
  }
  return {OutputTarget::Kind::replace, target};
}

void check_output_path(const std::string& path, const std::string& option) { (void)resolve_output_path(path, option); }

OutputFile::OutputFile(const std::string& path, const std::string& option)
    : path_(path), option_(option), target_(resolve_output_path(path, option)) {
  const std::string head = option_ + " " + path_text(path_);
  if (in_place()) {
    // O_NONBLOCK: a FIFO without a reader is refused at once (ENXIO) instead of waiting,
    // and a tty's open does not wait for carrier; writes below block normally.
    fd_ = ::open(path_.c_str(), O_WRONLY | O_NOCTTY | O_CLOEXEC | O_NONBLOCK);
    if (fd_ < 0) {
      const int e = errno;
      if (e == ENXIO) throw InputError(head + ": is a FIFO with no reader (start the reader first)");
      throw InputError(head + ": cannot open it for writing (" + errno_text(e) + ")");
    }
    struct stat st {};
    if (::fstat(fd_, &st) != 0 || !(S_ISCHR(st.st_mode) || S_ISFIFO(st.st_mode))) {
      ::close(fd_);
      fd_ = -1;
      throw InputError(head + ": changed while it was opened; not writing to it");
    }
    const int fl = ::fcntl(fd_, F_GETFL);
    if (fl >= 0) (void)::fcntl(fd_, F_SETFL, fl & ~O_NONBLOCK);
    return;
  }
  std::string dir, name;
  split_path(target_.path, dir, name);
  std::string tmpl = (dir == "/" ? std::string("/") : dir + "/") + "." + name + ".XXXXXX";
  std::vector<char> buf(tmpl.begin(), tmpl.end());
  buf.push_back('\0');
  struct stat st {};
  if (::stat(target_.path.c_str(), &st) == 0 && S_ISREG(st.st_mode)) {
    mode_ = st.st_mode & 07777;
    chown_ = true;
    uid_ = st.st_uid;
    gid_ = st.st_gid;
  } else {
    const mode_t mask = ::umask(0);  // read the umask (at configuration, never in a loop)
    ::umask(mask);
    mode_ = static_cast<unsigned>(0666 & ~mask);
  }
  fd_ = ::mkstemp(buf.data());  // O_CREAT | O_EXCL: a name nobody has
  if (fd_ < 0) throw InputError(head + ": cannot write in " + path_text(dir) + " (" + errno_text(errno) + ")");
  tmp_ = buf.data();
}

OutputFile::~OutputFile() {
  if (!committed_) abandon();
}

void OutputFile::abandon() noexcept {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  if (!tmp_.empty()) ::unlink(tmp_.c_str());
  tmp_.clear();
}

void OutputFile::fail(const std::string& what, int err) {
  abandon();
  std::string why = what + " (" + errno_text(err) + ")";
  if (err == EPIPE) why = "the reader closed it before the end (" + errno_text(err) + ")";
  throw InputError(option_ + " " + path_text(path_) + ": " + why +
                   (in_place() ? std::string() : "; an existing file is left as it was"));
}

void OutputFile::write(const void* data, std::size_t size) {
  if (fd_ < 0 || committed_)
    throw InputError(option_ + " " + path_text(path_) + ": write after the output was closed");
  const char* p = static_cast<const char*>(data);
  std::size_t done = 0;
  SigpipeGuard guard(in_place());
  int err = 0;
  while (done < size) {
    const ssize_t n = ::write(fd_, p + done, size - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      err = errno;
      break;
    }
    if (n == 0) {
      err = EIO;
      break;
    }
    done += static_cast<std::size_t>(n);
  }
  if (err == EPIPE) guard.consume();
  if (err != 0) fail("write failed", err);
}

void OutputFile::commit() {
  if (committed_) return;
  if (fd_ < 0) throw InputError(option_ + " " + path_text(path_) + ": commit after the output was abandoned");
  if (in_place()) {
    const int rc = ::close(fd_);
    const int e = errno;
    fd_ = -1;
    if (rc != 0 && e != EINTR) fail("write failed when closing it", e);
    committed_ = true;
    return;
  }
  if (::fchmod(fd_, static_cast<mode_t>(mode_)) != 0) fail("cannot set the file mode", errno);
  if (chown_ && (uid_ != ::geteuid() || gid_ != ::getegid()))
    (void)::fchown(fd_, static_cast<uid_t>(uid_), static_cast<gid_t>(gid_));  // where permitted (root)
  if (::fsync(fd_) != 0) fail("fsync failed", errno);
  {
    const int rc = ::close(fd_);
    const int e = errno;
    fd_ = -1;
    if (rc != 0) fail("write failed when closing it", e);
  }
  if (::rename(tmp_.c_str(), target_.path.c_str()) != 0)
    fail("cannot rename the temporary file " + path_text(tmp_) + " into place", errno);
  tmp_.clear();
  committed_ = true;
  // The rename is durable once the directory entry is.
  std::string dir, name;
  split_path(target_.path, dir, name);
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    const int rc = ::fsync(dfd);
    const int e = errno;
    ::close(dfd);
    if (rc != 0 && e != EINVAL)
      throw InputError(option_ + " " + path_text(path_) + ": written, but fsync of its directory failed (" + errno_text(e) + ")");
  }
}

void write_file_atomically(const std::string& path, const std::string& text, const std::string& option) {
  OutputFile f(path, option);
  f.write(text);
  f.commit();
}

}  // namespace pihyst::io
