// 04: feed-forward, PID and iterative learning on the simulated plant, through the real loop.
// The plant has a 1 kHz resonance, one sample of sensor delay and creep (configs/scan-ilc.toml);
// the model was identified from its records (configs/models/feedback-identified-creep.toml).
// The loop runs unpaced (simulated time), as `pihyst repro feedback` runs it: 31 periods of
// the 20 Hz raster line, the ILC learning a correction period by period (docs/feedback.md).
//
//   example_04_feedback_with_ilc configs/models/feedback-identified-creep.toml
#include <cmath>
#include <cstdio>
#include <exception>
#include <string>

#include <pihyst/io/model_file.hpp>
#include <pihyst/runtime/plant_run.hpp>
#include <pihyst/runtime/trace_flags.hpp>

namespace rt = pihyst::runtime;

namespace {

// rms of the true error (true displacement - set-point) over the tracking samples of period n
double period_rms(const rt::PlantRun& run, std::int64_t period, std::int64_t n) {
  double sum = 0;
  std::size_t count = 0;
  for (const rt::TraceSample& s : run.traces) {
    if (s.index < n * period || s.index >= (n + 1) * period || !(s.flags & rt::trace_tracking)) continue;
    const double e = run.truth[static_cast<std::size_t>(s.index)] - s.desired_um;
    sum += e * e;
    ++count;
  }
  return count ? std::sqrt(sum / static_cast<double>(count)) : NAN;
}

}  // namespace

int main(int argc, char** argv) try {
  const std::string model_path = argc > 1 ? argv[1] : "configs/models/feedback-identified-creep.toml";
  const pihyst::io::ModelFile model = pihyst::io::load_model_file(model_path);

  rt::SimPlantConfig plant = rt::SimPlantConfig::defaults();  // the Section IV plant...
  plant.dynamics = true;                                       // ...with a lightly damped resonance,
  plant.natural_frequency_hz = 1000.0;
  plant.damping_ratio = 0.05;
  plant.sensor_delay_samples = 1;                              // a sensor one sample late
  plant.creep.enabled = true;                                  // and creep (math.md §8.6)

  const double rate_hz = 10000.0, line_hz = 20.0;
  const auto period = static_cast<std::int64_t>(rate_hz / line_hz);  // 500 samples
  rt::TrajectorySpec line;  // the raster's fast axis: 12 um about the middle of the model's range
  line.kind = rt::TrajectoryKind::triangle;
  line.triangle = {line_hz, 2.1601, 14.1601, 0.8};

  rt::ControlConfig control;  // feed-forward + PID in displacement + a notch + ILC
  control.mode = rt::ControlMode::both;
  control.sensor_delay_samples = 1;
  control.pid.ki = 100.0;
  control.pid.kp = control.pid.ki / 15000.0;
  control.pid.derivative_filter_s = 1e-4;
  control.pid.output_min = -3.0;
  control.pid.output_max = 3.0;
  control.pid.back_calculation = 1000.0;
  control.notch = {{1000.0}, {20.0}, {500.0}};
  control.ilc.enabled = true;
  control.ilc.period_samples = static_cast<std::size_t>(period);
  control.ilc.gain = 0.3;

  rt::ControlConfig ff_only;  // the same motion with the inverse alone
  const double seconds = 31.0 / line_hz;
  const rt::PlantRun ff =
      rt::run_on_plant(plant, model, pihyst::Method::singularity_free, rt::offline_loop(rate_hz, seconds, ff_only), line);
  const rt::PlantRun learnt =
      rt::run_on_plant(plant, model, pihyst::Method::singularity_free, rt::offline_loop(rate_hz, seconds, control), line);

  const double rms_ff = period_rms(ff, period, 30), rms_first = period_rms(learnt, period, 1);
  const double rms_30 = period_rms(learnt, period, 30);
  std::printf("true rms over one line (um): feed-forward alone %.4f; with PID + ILC: period 1 %.4f, period 30 %.4f\n",
              rms_ff, rms_first, rms_30);
  std::printf("ILC: %llu periods learnt, %llu holds\n", static_cast<unsigned long long>(learnt.loop.control.ilc_iterations),
              static_cast<unsigned long long>(learnt.loop.control.ilc_holds));
  // what the example shows: learning takes the error well below the feed-forward's
  return rms_30 < rms_ff / 3 && rms_30 < rms_first ? 0 : 1;
} catch (const std::exception& e) {
  std::fprintf(stderr, "example 04: %s\n", e.what());
  return 2;
}
