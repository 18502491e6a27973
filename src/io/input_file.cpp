#include "pihyst/io/input_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "pihyst/text/echo_text.hpp"

namespace pihyst::io {

// UTF-32 or UTF-16 text (a spreadsheet's "Unicode text"), by its byte-order mark or, without
// one, by a NUL in every other byte of its first characters; nullptr for anything else (a
// stray NUL inside UTF-8 text is the parser's to name, with its line and column).
const char* wide_text_encoding(const std::string& t) {
  auto at = [&](std::size_t i) { return static_cast<unsigned char>(t[i]); };
  if (t.size() >= 4 && at(0) == 0xFF && at(1) == 0xFE && at(2) == 0 && at(3) == 0) return "UTF-32 (little-endian)";
  if (t.size() >= 4 && at(0) == 0 && at(1) == 0 && at(2) == 0xFE && at(3) == 0xFF) return "UTF-32 (big-endian)";
  if (t.size() >= 2 && at(0) == 0xFF && at(1) == 0xFE) return "UTF-16 (little-endian)";
  if (t.size() >= 2 && at(0) == 0xFE && at(1) == 0xFF) return "UTF-16 (big-endian)";
  const std::size_t n = std::min<std::size_t>(t.size() & ~std::size_t(1), 64);
  if (n < 8) return nullptr;
  bool even_nul = true, odd_nul = true;
  for (std::size_t i = 0; i < n; i += 2) {
    even_nul = even_nul && at(i) == 0 && at(i + 1) != 0;
    odd_nul = odd_nul && at(i + 1) == 0 && at(i) != 0;
  }
  return odd_nul ? "UTF-16 (little-endian, no byte-order mark)" : even_nul ? "UTF-16 (big-endian, no byte-order mark)" : nullptr;
}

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
  if (const char* enc = wide_text_encoding(text))
    throw InputError(p + ": is " + enc + " text; pihyst reads UTF-8 (or ASCII): save the " + kind.name + " as UTF-8");
  return text;
}

}  // namespace pihyst::io
