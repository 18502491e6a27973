#include "pihyst/runtime/plant_run.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <thread>

#include "pihyst/io/input_error.hpp"
#include "pihyst/offline/trajectory_tools.hpp"
#include "pihyst/runtime/rt_compensator.hpp"

namespace pihyst::runtime {

OpenLoopSampler::OpenLoopSampler(const SimPlantConfig& config, double period_s)
    : plant_(std::make_unique<SimPlant>(config)), period_s_(period_s) {
  plant_->configure(period_s);
  plant_->activate();
}

OpenLoopSample OpenLoopSampler::sample(double x) {
  const auto t_ns = static_cast<std::int64_t>(std::llround(static_cast<double>(k_) * period_s_ * 1e9));
  if (plant_->write(driver::Command{t_ns, x}) != driver::IoStatus::ok)
    throw std::runtime_error("the simulated plant refused a write");
  driver::Reading rd;
  if (plant_->read(t_ns + static_cast<std::int64_t>(std::llround(period_s_ * 1e9)), rd) != driver::IoStatus::ok)
    throw std::runtime_error("the simulated plant gave no reading");
  ++k_;
  OpenLoopSample s;
  s.reading_um = rd.position_um;
  s.true_um = plant_->true_position_um();
  s.dac_v = plant_->dac_voltage();
  s.saturated = (rd.flags & driver::reading_saturated) != 0;
  return s;
}

namespace {

OpenLoopRun sized(std::size_t n) {
  OpenLoopRun r;
  r.x.resize(n);
  r.reading_um.resize(n);
  r.true_um.resize(n);
  r.dac_v.resize(n);
  return r;
}

void keep(OpenLoopRun& r, std::size_t i, const OpenLoopSample& s) {
  r.reading_um[i] = s.reading_um;
  r.true_um[i] = s.true_um;
  r.dac_v[i] = s.dac_v;
  if (s.saturated) ++r.saturated;
}

}  // namespace

OpenLoopRun run_open_loop(OpenLoopSampler& plant, const std::vector<double>& x) {
  OpenLoopRun r = sized(x.size());
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (!std::isfinite(x[i])) throw io::InputError("x sample " + std::to_string(i) + " is not finite", "x", i, x[i]);
    r.x[i] = x[i];
    keep(r, i, plant.sample(x[i]));
  }
  return r;
}

OpenLoopRun track_open_loop(OpenLoopSampler& plant, const CompensatorStep& step, const std::vector<double>& z_desired,
                            bool preview) {
  OpenLoopRun r = sized(z_desired.size());
  offline::ExtremumTargets targets;
  if (preview) targets = offline::next_extremum_targets(z_desired);
  for (std::size_t i = 0; i < z_desired.size(); ++i) {
    StepInput<double> in;
    in.z = z_desired[i];
    if (preview) {
      in.target = targets.value[i];
      in.target_known = targets.known[i] != 0;
    }
    r.x[i] = step(in);
    keep(r, i, plant.sample(r.x[i]));
  }
  return r;
}

LoopConfig offline_loop(double rate_hz, double seconds, const ControlConfig& control) {
  LoopConfig lc;
  lc.rate_hz = rate_hz;
  lc.paced = false;
  lc.max_samples = static_cast<std::uint64_t>(std::llround(seconds * rate_hz));
  lc.control = control;
  return lc;
}

PlantRun run_on_plant(const SimPlantConfig& plant_cfg, const io::ModelFile& model, Method method, LoopConfig lc,
                      const TrajectorySpec& motion) {
  if (lc.max_samples == 0) throw std::invalid_argument("run_on_plant: loop.max_samples = 0: an off-line run needs a length");
  lc.paced = false;
  SimPlant plant(plant_cfg);
  const auto n = static_cast<std::size_t>(lc.max_samples);
  // room for the stop ramp, which ends within safety.max_stop_s
  const auto ramp = static_cast<std::size_t>(std::ceil(lc.rate_hz * std::max(1.0, lc.safety.max_stop_s))) + 1;
  TruthTap tap(plant, n + ramp);
  auto comp = make_compensator(model, method, method == Method::classical, model.name, 1.0 / lc.rate_hz);
  ControlLoop loop(lc, tap, *comp, Trajectory(motion));
  PlantRun run;
  run.traces.reserve(n + 4096);
  TraceSample buf[512];
  loop.start();
  for (;;) {
    const bool done = loop.finished();
    const std::size_t got = loop.traces().pop(buf, 512);
    run.traces.insert(run.traces.end(), buf, buf + got);
    if (done && got == 0) break;
    if (got == 0) std::this_thread::yield();
  }
  loop.wait();
  run.loop = loop.stats();
  run.control = loop.control_stats();
  run.truth = tap.truth();
  return run;
}

}  // namespace pihyst::runtime
