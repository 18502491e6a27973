#include "pihyst/repro/run_errors.hpp"

#include <algorithm>
#include <cmath>

namespace pihyst::repro {

WindowErrors window_errors(const runtime::PlantRun& run, std::int64_t from, std::int64_t to) {
  double sm = 0, st = 0, mx = 0;
  std::size_t nm = 0, nt = 0;
  for (const runtime::TraceSample& s : run.traces) {
    if (s.index < from || s.index >= to || !(s.flags & runtime::trace_tracking)) continue;
    sm += s.error_um * s.error_um;
    ++nm;
    const auto i = static_cast<std::size_t>(s.index);
    if (i < run.truth.size()) {
      const double e = run.truth[i] - s.desired_um;
      st += e * e;
      mx = std::max(mx, std::fabs(e));
      ++nt;
    }
  }
  WindowErrors w;
  w.rms_measured_um = nm ? std::sqrt(sm / static_cast<double>(nm)) : NAN;
  w.rms_true_um = nt ? std::sqrt(st / static_cast<double>(nt)) : NAN;
  w.max_true_um = mx;
  return w;
}

double sensor_floor(const runtime::PlantRun& run, std::int64_t from, std::int64_t to, int delay) {
  double s2 = 0;
  std::size_t n = 0;
  const auto d = static_cast<std::size_t>(delay);
  for (const runtime::TraceSample& s : run.traces) {
    const auto i = static_cast<std::size_t>(s.index);
    if (s.index < from || s.index >= to) continue;
    if (!(s.flags & runtime::trace_tracking) || i < d || i - d >= run.truth.size()) continue;
    const double e = s.measured_um - run.truth[i - d];
    s2 += e * e;
    ++n;
  }
  return n ? std::sqrt(s2 / static_cast<double>(n)) : NAN;
}

runtime::PlantRun axis_run(const runtime::CoupledPlantRun& run, std::size_t axis) {
  runtime::PlantRun out;
  out.loop = run.loop;
  out.traces.reserve(run.traces.size());
  for (const runtime::AxisTraceRecord& r : run.traces) {
    const runtime::AxisTraceValues& v = r.axis[axis];
    runtime::TraceSample s;
    s.index = r.index;
    s.t_ns = r.t_ns;
    s.desired_um = v.desired_um;
    s.command_v = v.command_v;
    s.measured_um = v.measured_um;
    s.model_um = v.model_um;
    s.error_um = v.error_um;
    s.flags = r.loop_flags | v.flags;
    out.traces.push_back(s);
  }
  if (axis < run.truth.size()) out.truth = run.truth[axis];
  return out;
}

}  // namespace pihyst::repro
