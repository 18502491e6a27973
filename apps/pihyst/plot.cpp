#include "plot.hpp"

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <vector>

#include "pihyst/io/atomic_file.hpp"
#include "pihyst/io/input_file.hpp"

namespace pihyst::app {
namespace {

bool exists(const std::string& p) {
  struct stat st {};
  return ::stat(p.c_str(), &st) == 0;
}

std::string exe_dir(const std::string& argv0) {
  char buf[4096];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
  std::string self = n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : argv0;
  const auto slash = self.rfind('/');
  return slash == std::string::npos ? "." : self.substr(0, slash);
}

std::string find_script(const std::string& argv0) {
  if (const char* env = std::getenv("PIHYST_PLOT_SCRIPT")) return env;
  const std::string installed = exe_dir(argv0) + "/" PIHYST_INSTALLED_PLOT_SCRIPT;
  if (exists(installed)) return installed;
  return PIHYST_SOURCE_PLOT_SCRIPT;
}

}  // namespace

void draw_plot(const std::string& kind, const std::string& csv_path, const std::string& png_path,
               const std::string& argv0, const std::string& option) {
  const std::string script = find_script(argv0);
  if (!exists(script)) throw std::runtime_error("plot script not found: " + script + " (set PIHYST_PLOT_SCRIPT)");
  const char* py_env = std::getenv("PIHYST_PYTHON");
  const std::string python = py_env ? py_env : "/usr/bin/python3";
  // The plotter draws into a unique temporary; the PNG then goes through the one atomic
  // writer like every other output (never a half-drawn or clobbered file).
  char tmpl[] = "/tmp/pihyst-plot-XXXXXX.png";
  const int tfd = ::mkstemps(tmpl, 4);
  if (tfd < 0) throw std::runtime_error("cannot create a temporary file for the plot");
  ::close(tfd);
  const std::string tmp_png = tmpl;
  struct Remove {
    std::string p;
    ~Remove() { std::remove(p.c_str()); }
  } remove_tmp{tmp_png};
  std::vector<std::string> args{python, script, kind, csv_path, tmp_png};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error("cannot start the plotter (fork failed)");
  if (pid == 0) {
    ::execv(python.c_str(), argv.data());
    ::_exit(127);
  }
  int status = 0;
  if (::waitpid(pid, &status, 0) < 0) throw std::runtime_error("lost the plotter process");
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw std::runtime_error("plotting with " + python + " " + script +
                             " failed (status " + std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) +
                             "); it needs matplotlib (Debian: python3-matplotlib)");
  io::write_file_atomically(png_path, io::read_input_file(tmp_png, io::InputKind{"plot", std::size_t{256} << 20}), option);
}

}  // namespace pihyst::app
