#pragma once
// Figures are drawn by python/pihyst_plot.py (matplotlib): the tool writes the data as
// CSV and runs the script, so the C++ side needs no graphics library.
#include <string>

namespace pihyst::app {

// Runs `python pihyst_plot.py kind csv png`. Throws std::runtime_error with the reason.
// The interpreter is $PIHYST_PYTHON or /usr/bin/python3 (Debian's, which has
// python3-matplotlib); the script is $PIHYST_PLOT_SCRIPT, the installed copy, or the
// source tree's.
// The PNG goes through io::write_file_atomically; its errors name `option`.
void draw_plot(const std::string& kind, const std::string& csv_path, const std::string& png_path,
               const std::string& argv0, const std::string& option = "--plot");

}  // namespace pihyst::app
