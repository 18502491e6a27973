// 03: the compensator inside your own real-time loop.
// Each period: read the set-point, compensate (noexcept, no allocation, bounded work),
// clamp to this period's slew window through StepInput::lo/hi (the compensator follows
// the input actually applied), write the D/A. Here the "DAQ" is a model of the actuator;
// in a controller it is your driver, and the loop runs on your timer (clock_nanosleep to
// absolute deadlines, SCHED_FIFO: docs/ffctl.md, "Running in real time").
#include <cmath>
#include <cstdio>

#include <pihyst/paper.hpp>
#include <pihyst/pihyst.hpp>

namespace {

// Your hardware: the D/A writes volts, the sensor reads micrometres.
struct Daq {
  pihyst::PiModel<double, 16, 4> actuator;
  double write_and_read(double volts) { return actuator.step(volts); }
};

}  // namespace

int main() {
  const pihyst::ModelParams<double> model = pihyst::paper::sec3d_model();  // S_0 < 0: ill-conditioned
  pihyst::Compensator<double, 16, 4> comp;  // fixed capacity: configured once, before the loop
  Daq daq;
  pihyst::PiModel<double, 16, 4> reference;  // makes a desired motion on the major loop
  if (comp.configure(model, {pihyst::Method::singularity_free}) || daq.actuator.configure(model) ||
      reference.configure(model))
    return 1;

  const double rate_hz = 10000.0, slew_v_per_s = 2000.0;  // the amplifier's slew limit
  const double max_step = slew_v_per_s / rate_hz;
  double x_last = 0, worst = 0;
  std::size_t limited = 0;
  // 2 s of an 8 Hz motion over the major loop, the one Table I is built for (minor loops
  // inside it take the preview method: docs/library.md)
  for (int k = 0; k < 20000; ++k) {
    const double phase = std::fmod(k / rate_hz * 8.0, 1.0);
    const double u = phase < 0.5 ? 2 * phase : 2 - 2 * phase;
    pihyst::StepInput<double> in;
    in.z = reference.step(10.0 * u);  // desired displacement (um)
    in.lo = x_last - max_step;    // this period's slew window
    in.hi = x_last + max_step;
    const pihyst::StepResult<double> s = comp.step(in);
    if (s.flags & (pihyst::step_clamped_low | pihyst::step_clamped_high)) ++limited;
    const double z = daq.write_and_read(s.x);
    x_last = s.x;
    // (a slew-limited sample lags; the next ones catch up, the inverse following the input applied)
    if (k > 100 && !(s.flags & (pihyst::step_clamped_low | pihyst::step_clamped_high))) worst = std::fmax(worst, std::fabs(z - in.z));
  }
  std::printf("03_own_loop: %zu slew-limited samples; max tracking error after them %.2e um\n", limited, worst);
  return worst < 1e-9 ? 0 : 1;
}
