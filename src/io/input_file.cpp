#include "pihyst/io/input_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "pihyst/text/echo_text.hpp"

namespace pihyst::io {

std::string path_text(const std::string& path) {
  return path.empty() ? std::string("''") : text::echo_text(path, 256);
}

std::string read_input_file(const std::string& path, const InputKind& kind) {
  const std::string p = path_text(path);
  if (path.empty()) throw InputError("'': no " + std::string(kind.name) + " given (the path is empty)");
  // O_NONBLOCK: opening a FIFO must not wait for a writer (it is refused below).
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY | O_NONBLOCK);
  if (fd < 0) {
    const int e = errno;
    if (e == ENOENT) throw InputError(p + ": cannot open " + kind.name + " (no such file)");
    throw InputError(p + ": cannot open " + kind.name + " (" + std::strerror(e) + ")");
  }
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) throw InputError(p + ": cannot read " + kind.name + " (" + std::strerror(errno) + ")");
  if (S_ISDIR(st.st_mode)) throw InputError(p + ": is a directory, not a " + std::string(kind.name));
  if (!S_ISREG(st.st_mode))
    throw InputError(p + ": not a regular file (a " + std::string(kind.name) + " must be a regular file)");
  const std::string limit = std::to_string(kind.max_bytes) + " bytes";
  if (static_cast<unsigned long long>(st.st_size) > kind.max_bytes)
    throw InputError(p + ": " + std::to_string(static_cast<long long>(st.st_size)) + " bytes, more than the " + limit +
                     " a " + kind.name + " may have");
  std::string text;
  text.resize(static_cast<std::size_t>(st.st_size) + 1);  // one more: sees a file that grew
  std::size_t got = 0;
  for (;;) {
    if (got == text.size()) {
      if (text.size() > kind.max_bytes)
        throw InputError(p + ": more than the " + limit + " a " + kind.name + " may have (it grew while read)");
      text.resize(std::min(kind.max_bytes + 1, text.size() * 2 + 4096));
    }
    const ssize_t n = ::read(fd, &text[got], text.size() - got);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw InputError(p + ": cannot read " + kind.name + " (" + std::strerror(errno) + ")");
    }
    if (n == 0) break;
    got += static_cast<std::size_t>(n);
  }
  if (got > kind.max_bytes)
    throw InputError(p + ": more than the " + limit + " a " + kind.name + " may have (it grew while read)");
  text.resize(got);
  return text;
}

}  // namespace pihyst::io
