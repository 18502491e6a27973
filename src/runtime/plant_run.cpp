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

AxesOpenLoopRun sample_axes(const std::vector<SimPlantConfig>& axes, const std::vector<double>& coupling,
                            const std::vector<std::vector<double>>& x, double period_s) {
  CoupledSimPlant plant(axes, coupling);
  const std::size_t a = axes.size();
  if (x.size() != a) throw std::invalid_argument("sample_axes: " + std::to_string(x.size()) + " inputs for " + std::to_string(a) + " axes");
  plant.configure(period_s);
  plant.activate();
  const std::size_t n = x[0].size();
  AxesOpenLoopRun r;
  r.dac_v.assign(a, std::vector<double>(n));
  r.reading_um = r.true_um = r.dac_v;
  std::vector<driver::Command> cmd(a);
  std::vector<driver::Reading> rd(a);
  std::vector<driver::IoStatus> st(a);
  for (std::size_t k = 0; k < n; ++k) {
    const auto t_ns = static_cast<std::int64_t>(std::llround(static_cast<double>(k) * period_s * 1e9));
    for (std::size_t i = 0; i < a; ++i) {
      if (x[i].size() != n) throw std::invalid_argument("sample_axes: inputs of different lengths");
      cmd[i] = driver::Command{t_ns, x[i][k]};
    }
    if (plant.write_all(cmd.data()) != driver::IoStatus::ok) throw std::runtime_error("the simulated stage refused a write");
    plant.read_all(t_ns + static_cast<std::int64_t>(std::llround(period_s * 1e9)), rd.data(), st.data());
    for (std::size_t i = 0; i < a; ++i) {
      if (st[i] != driver::IoStatus::ok) throw std::runtime_error("the simulated stage gave no reading");
      r.reading_um[i][k] = rd[i].position_um;
      r.true_um[i][k] = plant.axis(i).true_position_um();
      r.dac_v[i][k] = plant.axis(i).dac_voltage();
    }
  }
  plant.deactivate();
  return r;
}

namespace {

// Forwards to the coupled stage and keeps every axis's true displacement at every read
// (TruthTap's rule), reserved up front so the loop thread does not allocate.
class AxesTruthTap final : public driver::IoDriver {
 public:
  AxesTruthTap(CoupledSimPlant& plant, std::size_t capacity) : plant_(plant), truth_(plant.axes()) {
    for (auto& t : truth_) t.reserve(capacity);
  }
  void configure(double period_s) override { plant_.configure(period_s); }
  void activate() override { plant_.activate(); }
  void deactivate() override { plant_.deactivate(); }
  std::size_t axes() const noexcept override { return plant_.axes(); }
  void read_all(std::int64_t now_ns, driver::Reading* out, driver::IoStatus* status) noexcept override {
    plant_.read_all(now_ns, out, status);
    for (std::size_t i = 0; i < truth_.size(); ++i)
      if (truth_[i].size() < truth_[i].capacity()) truth_[i].push_back(plant_.axis(i).true_position_um());
  }
  [[nodiscard]] driver::IoStatus write_all(const driver::Command* cmds) noexcept override { return plant_.write_all(cmds); }
  driver::OutputRange axis_output_range(std::size_t axis) const noexcept override { return plant_.axis_output_range(axis); }
  [[nodiscard]] driver::IoStatus read(std::int64_t now_ns, driver::Reading& out) noexcept override {
    driver::Reading r[max_loop_axes];
    driver::IoStatus s[max_loop_axes];
    read_all(now_ns, r, s);
    out = r[0];
    return s[0];
  }
  [[nodiscard]] driver::IoStatus write(const driver::Command& c) noexcept override { return plant_.write(c); }
  [[nodiscard]] driver::IoStatus disable_output() noexcept override { return plant_.disable_output(); }
  driver::OutputRange output_range() const noexcept override { return plant_.output_range(); }
  const char* name() const noexcept override { return "sim (truth tap)"; }
  const std::vector<std::vector<double>>& truth() const noexcept { return truth_; }

 private:
  CoupledSimPlant& plant_;
  std::vector<std::vector<double>> truth_;
};

}  // namespace

CoupledPlantRun run_on_coupled_plant(const std::vector<CoupledAxisRun>& axes, const std::vector<double>& plant_coupling,
                                     const std::vector<double>& decoupling, Method method, LoopConfig lc) {
  if (lc.max_samples == 0)
    throw std::invalid_argument("run_on_coupled_plant: loop.max_samples = 0: an off-line run needs a length");
  lc.paced = false;
  std::vector<SimPlantConfig> plants;
  for (const CoupledAxisRun& a : axes) plants.push_back(a.plant);
  CoupledSimPlant plant(plants, plant_coupling);
  const auto n = static_cast<std::size_t>(lc.max_samples);
  const auto ramp = static_cast<std::size_t>(std::ceil(lc.rate_hz * std::max(1.0, lc.safety.max_stop_s))) + 1;
  AxesTruthTap tap(plant, n + ramp);
  std::vector<std::unique_ptr<RtCompensator>> comps;
  std::vector<AxisSetup> setups;
  for (const CoupledAxisRun& a : axes) {
    comps.push_back(make_compensator(a.model, method, method == Method::classical, a.model.name, 1.0 / lc.rate_hz));
    setups.push_back(AxisSetup{*comps.back(), a.control, lc.safety, Trajectory(a.motion)});
  }
  ControlLoop loop(lc, tap, std::move(setups), decoupling);
  CoupledPlantRun run;
  run.traces.reserve(n + 4096);
  std::vector<AxisTraceRecord> buf(512);
  TraceSample drain[512];
  // The off-line loop waits while axis 0's ring is full, and drops an axis record when its
  // ring is: axis 0's records are taken no further than the axis records already taken,
  // so the axis ring always has room when the loop pushes into it.
  std::size_t drained = 0;
  loop.start();
  for (;;) {
    const bool done = loop.finished();
    const std::size_t got = loop.axis_traces()->pop(buf.data(), buf.size());
    run.traces.insert(run.traces.end(), buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(got));
    for (std::size_t want; (want = std::min<std::size_t>(512, run.traces.size() - drained)) > 0;) {
      const std::size_t d = loop.traces().pop(drain, want);
      drained += d;
      if (d == 0) break;
    }
    if (done && got == 0) break;
    if (got == 0) std::this_thread::yield();
  }
  loop.wait();
  if (loop.axis_trace_dropped() > 0)
    throw std::runtime_error("run_on_coupled_plant: " + std::to_string(loop.axis_trace_dropped()) + " trace records dropped");
  run.loop = loop.stats();
  run.truth = tap.truth();
  return run;
}

}  // namespace pihyst::runtime
