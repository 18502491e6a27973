#pragma once
// The one writer of every output a tool, ffctl or the Python package writes (every --out,
// --report, the model files, ffctl's LCM log, Python's writers). One rule for every path:
//
//   - a regular file, or a name that does not exist yet: the bytes go to a new temporary
//     file with a unique name in the file's own directory (mkstemp, so no user file is
//     ever overwritten or deleted by it), are fsync'ed, renamed over the name, and the
//     directory is fsync'ed: a failure or a power cut leaves the old file or the complete
//     new one, never a partial or empty "complete" file. The new file keeps the mode (and,
//     where permitted, the owner) of the file it replaces; a new one gets 0666 & ~umask.
//   - a symbolic link (any number of levels): followed; its final target is the file that
//     is replaced as above (or created, when the link dangles into an existing directory).
//     The link itself stays a link.
//   - a character device (/dev/null, a tty, ...) or a FIFO: written in place, opened
//     without O_CREAT/O_TRUNC, never replaced. A FIFO needs a reader when it is opened.
//     Every write and the close are checked: /dev/full's ENOSPC is an error.
//   - anything else is refused before anything is written: a directory, a socket, a block
//     device, a name in a directory that does not exist (also through a link), a link loop.
//
// Errors are io::InputError "OPTION PATH: reason" (OPTION: "--out", "lcm.log_file", ...).
#include <cstddef>
#include <string>

namespace pihyst::io {

// Where an output path leads, by the rule above.
struct OutputTarget {
  enum class Kind { replace, in_place };
  Kind kind = Kind::replace;
  std::string path;  // in_place: the path as given (opened through it); replace: the file renamed over
};

// Classifies PATH (following links) or throws the refusal. No side effect.
OutputTarget resolve_output_path(const std::string& path, const std::string& option);

// The same check, for tools to call before any work, so a refused output costs nothing.
void check_output_path(const std::string& path, const std::string& option);

// A stream to one output, by the rule above. Until commit() nothing is visible at a
// replaced path; destroyed without commit() (an error, a refused run) the temporary is
// removed and an existing file is untouched. write() and commit() throw InputError naming
// the option and the path (a failed write, ENOSPC, EPIPE from a FIFO whose reader left).
class OutputFile {
 public:
  OutputFile(const std::string& path, const std::string& option);
  ~OutputFile();
  OutputFile(const OutputFile&) = delete;
  OutputFile& operator=(const OutputFile&) = delete;

  void write(const void* data, std::size_t size);
  void write(const std::string& text) { write(text.data(), text.size()); }
  // replace: fchmod, fsync, close, rename, fsync the directory; in place: close (checked).
  void commit();
  // Stops writing and removes the temporary (replace) or closes (in place); never throws.
  void abandon() noexcept;

  bool in_place() const noexcept { return target_.kind == OutputTarget::Kind::in_place; }
  bool committed() const noexcept { return committed_; }
  const std::string& target() const noexcept { return target_.path; }

 private:
  [[noreturn]] void fail(const std::string& what, int err);

  std::string path_, option_;
  OutputTarget target_;
  std::string tmp_;  // replace: the temporary's name
  int fd_ = -1;
  unsigned mode_ = 0;
  bool chown_ = false;
  unsigned uid_ = 0, gid_ = 0;
  bool committed_ = false;
};

// Writes TEXT to PATH by the rule above (OutputFile + commit). Throws io::InputError
// naming `option` and the path; on failure no temporary is left and an existing regular
// file is untouched.
void write_file_atomically(const std::string& path, const std::string& text, const std::string& option = "output");

}  // namespace pihyst::io
