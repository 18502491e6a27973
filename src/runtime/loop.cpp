#include "pihyst/runtime/loop.hpp"


#include <fcntl.h>
#include <pthread.h>
#include <unistd.h>
#include <sched.h>
#include <sys/prctl.h>
#include <sys/mman.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <utility>

#include "pihyst/text/error_text.hpp"
#include "pihyst/text/number_text.hpp"
#include "pihyst/driver/config_error.hpp"

namespace pihyst::runtime {
namespace {

[[noreturn]] void bad(const char* field, double value, const std::string& why) { throw driver::ConfigError(field, value, why); }

std::int64_t now_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

timespec to_timespec(std::int64_t ns) noexcept {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(ns / 1000000000);
  ts.tv_nsec = static_cast<long>(ns % 1000000000);
  return ts;
}

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

}  // namespace

const char* loop_state_name(LoopState s) noexcept {
  switch (s) {
    case LoopState::running: return "running";
    case LoopState::disarmed: return "disarmed";
    case LoopState::faulted: return "faulted";
    case LoopState::stopping: return "stopping";
    case LoopState::stopped: return "stopped";
  }
  return "unknown";
}

const char* overrun_policy_name(OverrunPolicy p) noexcept {
  return p == OverrunPolicy::skip ? "skip" : "catch-up";
}

const char* fault_code_name(FaultCode c) noexcept {
  switch (c) {
    case FaultCode::none: return "none";
    case FaultCode::setpoint_not_finite: return "setpoint_not_finite";
    case FaultCode::command_not_finite: return "command_not_finite";
    case FaultCode::reading_not_finite: return "reading_not_finite";
    case FaultCode::sensor_timeout: return "sensor_timeout";
    case FaultCode::read_error: return "read_error";
    case FaultCode::write_error: return "write_error";
    case FaultCode::dac_readback_mismatch: return "dac_readback_mismatch";
  }
  return "unknown";
}

const char* stop_end_name(StopEnd e) noexcept {
  switch (e) {
    case StopEnd::none: return "none";
    case StopEnd::ramp: return "ramp";
    case StopEnd::max_stop_s: return "max_stop_s";
    case StopEnd::second_request: return "second_request";
  }
  return "unknown";
}

void LoopConfig::validate(const driver::OutputRange& range) const {
  if (!(std::isfinite(rate_hz) && rate_hz >= 1.0 && rate_hz <= 100000.0))
    bad("loop.rate_hz", rate_hz, "must be a number in [1, 100000]");
  if (priority < 1 || priority > 99) bad("loop.priority", priority, "must be an integer in [1, 99] (SCHED_FIFO)");
  if (cpu < -1 || cpu >= CPU_SETSIZE) bad("loop.cpu", cpu, "must be -1 (any) or a CPU number");
  if (cpu_dma_latency_us != cpu_dma_latency_auto && (cpu_dma_latency_us < -1 || cpu_dma_latency_us > 1000000))
    bad("loop.cpu_dma_latency_us", cpu_dma_latency_us, "must be -1 (off) or an integer in [0, 1000000] µs");
  if (ring_capacity < 1024 || (ring_capacity & (ring_capacity - 1)) != 0 || ring_capacity > (1u << 24))
    bad("lcm.ring_capacity", static_cast<double>(ring_capacity), "must be a power of two in [1024, 16777216]");
  const SafetyConfig& s = safety;
  if (!(std::isfinite(s.output_min_v) && s.output_min_v >= range.min_v))
    bad("safety.output_min_v", s.output_min_v, "must be finite and >= the driver's usable minimum " + text::number_text(range.min_v) + " V");
  if (!(std::isfinite(s.output_max_v) && s.output_max_v <= range.max_v && s.output_max_v > s.output_min_v))
    bad("safety.output_max_v", s.output_max_v,
        "must be finite, > safety.output_min_v and <= the driver's usable maximum " + text::number_text(range.max_v) + " V");
  if (!(std::isfinite(s.safe_output_v) && s.safe_output_v >= s.output_min_v && s.safe_output_v <= s.output_max_v))
    bad("safety.safe_output_v", s.safe_output_v, "must lie in [safety.output_min_v, safety.output_max_v]");
  if (!(std::isfinite(s.slew_rate_v_per_s) && s.slew_rate_v_per_s > 0))
    bad("safety.slew_rate_v_per_s", s.slew_rate_v_per_s, "must be a finite number > 0");
  if (!(std::isfinite(s.ramp_rate_v_per_s) && s.ramp_rate_v_per_s > 0 && s.ramp_rate_v_per_s <= s.slew_rate_v_per_s))
    bad("safety.ramp_rate_v_per_s", s.ramp_rate_v_per_s, "must be finite, > 0 and <= safety.slew_rate_v_per_s");
  if (!(std::isfinite(s.max_stop_s) && s.max_stop_s > 0 && s.max_stop_s <= 60.0))
    bad("safety.max_stop_s", s.max_stop_s, "must be a number in (0, 60] s");
  if (s.max_stop_s * rate_hz < 1.0)
    bad("safety.max_stop_s", s.max_stop_s,
        "must be at least one loop period (" + text::number_text(1.0 / rate_hz) + " s at loop.rate_hz = " + text::number_text(rate_hz) + ")");
  // The stop must reach the safe output from anywhere in the output range within the bound.
  const double far = std::max(s.output_max_v - s.safe_output_v, s.safe_output_v - s.output_min_v);
  if (s.ramp_rate_v_per_s * s.max_stop_s < far)
    bad("safety.ramp_rate_v_per_s", s.ramp_rate_v_per_s,
        "cannot ramp to safety.safe_output_v = " + text::number_text(s.safe_output_v) + " V from the far end of [" +
            text::number_text(s.output_min_v) + ", " + text::number_text(s.output_max_v) + "] V within safety.max_stop_s = " +
            text::number_text(s.max_stop_s) + " s (needs >= " + text::number_text(far / s.max_stop_s) + " V/s)");
  if (!(std::isfinite(s.sensor_timeout_s) && s.sensor_timeout_s >= 0 && s.sensor_timeout_s <= 1.0))
    bad("safety.sensor_timeout_s", s.sensor_timeout_s, "must be a number in [0, 1] s");
  control.validate(rate_hz);
}

FeedforwardLoop::FeedforwardLoop(LoopConfig cfg, driver::IoDriver& driver, RtCompensator& comp, Trajectory initial)
    : cfg_(std::move(cfg)),
      driver_(driver),
      comp_(comp),
      period_s_(1.0 / cfg_.rate_hz),
      period_ns_(static_cast<std::int64_t>(std::llround(1e9 / cfg_.rate_hz))),
      ring_(cfg_.ring_capacity) {
  cfg_.validate(driver_.output_range());
  period_s_ = static_cast<double>(period_ns_) * 1e-9;
  max_stop_samples_ = static_cast<std::int64_t>(std::ceil(cfg_.safety.max_stop_s / period_s_));
  initial.check_sampling(cfg_.rate_hz);
  const ControlConfig& cc = cfg_.control;
  cc.validate_trajectory(initial.spec(), cfg_.rate_hz);
  if ((cc.feedback() || cc.ilc.enabled) && comp_.method() == Method::preview)
    throw driver::ConfigError(cc.feedback() ? "control.mode" : "ilc.enabled",
                      cc.feedback() ? std::string("\"") + control_mode_name(cc.mode) + "\"" : std::string("true"),
                      "the preview inverse plans its reversals from the set-points it previews; a correction added "
                      "to them breaks that: use compensator.method = \"singularity-free\" or \"classical\"");
  control::PidOptions<double> po = cc.pid;
  po.sample_period_s = period_s_;
  if (Error e = pid_.configure(po)) throw driver::ConfigError::from(e).renamed(std::string("control.") + e.field);
  notches_ = cc.notch.frequencies_hz.size();
  for (std::size_t i = 0; i < notches_; ++i) {
    control::BiquadCoefficients<double> c;
    if (Error e = control::design_notch<double>(
            {cc.notch.frequencies_hz[i], cc.notch.depths_db[i], cc.notch.widths_hz[i]}, cfg_.rate_hz, c))
      throw driver::ConfigError("control.notch.frequencies_hz", e.value, text::reason(e), i);
    notch_[i].set(c);
    ilc_notch_[i].set(c);
  }
  ilc_notches_ = cc.ilc.enabled && cc.ilc.error_notch ? notches_ : 0;
  low_pass_on_ = cc.low_pass_hz > 0;
  if (low_pass_on_)
    if (Error e = low_pass_.configure(cc.low_pass_hz, cfg_.rate_hz)) throw driver::ConfigError("control.low_pass_hz", e.value, text::reason(e));
  if (cc.ilc.enabled) {
    ilc_ = std::make_unique<control::Ilc<double, max_ilc_period>>();
    if (Error e = ilc_->configure(cc.ilc_options(cfg_.rate_hz))) throw driver::ConfigError::from(e);
  }
  traj_[0] = std::move(initial);
}

FeedforwardLoop::~FeedforwardLoop() {
  if (thread_.joinable()) {
    request_stop();
    thread_.join();
    try {
      driver_.deactivate();
    } catch (...) {
    }
  }
  release_dma_latency();
}

// Writes the value (a binary 32-bit integer, as the kernel's PM QoS interface and
// cyclictest expect) and keeps the descriptor open: the request lasts while it is open.
void FeedforwardLoop::hold_dma_latency() {
  const int us = cfg_.effective_cpu_dma_latency_us();
  if (us < 0) return;
  const std::int32_t value = us;
  const int fd = ::open("/dev/cpu_dma_latency", O_WRONLY | O_CLOEXEC);
  if (fd >= 0 && ::write(fd, &value, sizeof value) == static_cast<ssize_t>(sizeof value)) {
    dma_fd_ = fd;
    dma_held_us_ = us;
    return;
  }
  const std::string why = std::string("loop.cpu_dma_latency_us = ") + std::to_string(us) +
                          ": /dev/cpu_dma_latency " + (fd < 0 ? "open" : "write") + " failed: " +
                          std::strerror(errno) + " (needs root or write access to /dev/cpu_dma_latency)";
  if (fd >= 0) ::close(fd);
  if (cfg_.cpu_dma_latency_required) throw std::runtime_error(why + "; loop.cpu_dma_latency_required = true");
  dma_warning_ = why;
}

void FeedforwardLoop::release_dma_latency() noexcept {
  if (dma_fd_ >= 0) ::close(dma_fd_);
  dma_fd_ = -1;
}

void FeedforwardLoop::start() {
  if (thread_.joinable()) throw std::logic_error("FeedforwardLoop::start() called twice");
  hold_dma_latency();
  driver_.configure(period_s_);
  driver_.activate();
  command_v_ = cfg_.safety.safe_output_v;
  state_.store(cfg_.start_armed ? LoopState::running : LoopState::disarmed, std::memory_order_release);
  setup_.store(0);
  thread_ = std::thread([this] { run(); });
  while (setup_.load(std::memory_order_acquire) == 0) std::this_thread::yield();
  if (setup_.load() < 0) {
    thread_.join();
    driver_.deactivate();
    release_dma_latency();
    throw std::runtime_error(setup_error_);
  }
}

void FeedforwardLoop::request_stop() noexcept { stop_request_.store(true, std::memory_order_release); }

void FeedforwardLoop::request_stop_now() noexcept {
  stop_now_request_.store(true, std::memory_order_release);
  stop_request_.store(true, std::memory_order_release);
}

void FeedforwardLoop::wait() {
  if (thread_.joinable()) {
    thread_.join();
    driver_.deactivate();
  }
  release_dma_latency();
}

bool FeedforwardLoop::trajectory_pending() const noexcept {
  return traj_requested_.load(std::memory_order_acquire) != traj_active_.load(std::memory_order_acquire);
}

bool FeedforwardLoop::submit_trajectory(Trajectory&& next) {
  next.check_sampling(cfg_.rate_hz);  // throws: the running trajectory stays
  cfg_.control.validate_trajectory(next.spec(), cfg_.rate_hz);  // ILC: the same period
  const int active = traj_active_.load(std::memory_order_acquire);
  if (traj_requested_.load(std::memory_order_acquire) != active) return false;
  const int slot = 1 - active;
  traj_[static_cast<std::size_t>(slot)] = std::move(next);
  traj_requested_.store(slot, std::memory_order_release);
  return true;
}

LoopStats FeedforwardLoop::stats() const {
  LoopStats s;
  s.samples = samples();
  s.overruns = overruns();
  s.skipped_periods = skipped_periods();
  s.faults = faults();
  s.trace_dropped = trace_dropped();
  s.final_state = state();
  s.period_s = period_s_;
  s.catch_up_samples = catch_up_.total();
  s.catch_up_max_us = catch_up_.max_us();
  s.cpu_dma_latency_us = dma_held_us_;
  s.cpu_dma_latency_warning = dma_warning_;
  s.control = control_stats();
  if (!thread_.joinable()) {
    s.stop_end = stop_end_;
    s.stop_samples = stop_start_index_ >= 0 ? static_cast<std::uint64_t>(index_ - stop_start_index_) : 0;
    s.tracking_samples = tracking_;
    s.rmse_um = tracking_ ? std::sqrt(sum_sq_ / static_cast<double>(tracking_)) : 0.0;
    s.max_error_um = max_err_;
    s.holds = hold_drift_.holds();
    for (std::size_t i = 0; i < s.hold_drift_um.size(); ++i) s.hold_drift_um[i] = hold_drift_.drift(i);
    s.slew_limited = slew_limited_;
    s.clamped = clamped_;
    s.weights_held = weights_held_;
    s.fault_events = events_;
  }
  return s;
}

ControlStats FeedforwardLoop::control_stats() const noexcept {
  ControlStats c;
  c.mode = cfg_.control.mode;
  c.inject = cfg_.control.inject;
  c.feedback_output = fb_output_.load(std::memory_order_relaxed);
  c.integrator = fb_integrator_.load(std::memory_order_relaxed);
  c.ilc_enabled = cfg_.control.ilc.enabled;
  c.ilc_iterations = ilc_iterations_.load(std::memory_order_relaxed);
  c.ilc_period_rms_um = ilc_rms_.load(std::memory_order_relaxed);
  c.ilc_state = ilc_state_.load(std::memory_order_relaxed);
  c.ilc_holds = ilc_holds_.load(std::memory_order_relaxed);
  return c;
}

void FeedforwardLoop::control_arm(double r, double y) noexcept {
  // bumpless: the feedback output continues from what is applied now (the command itself
  // when the PID alone drives the D/A, else no correction)
  const double u0 = cfg_.control.mode == ControlMode::feedback ? command_v_ : 0.0;
  pid_.reset();
  pid_.preset(u0, r, y);
  const double u = pid_.output();
  for (std::size_t i = 0; i < notches_; ++i) notch_[i].settle(u);
  low_pass_.reset(u);
  u_fb_ = u;
  last_saturation_ = control::Saturation::none;
  fb_armed_ = true;
}

double FeedforwardLoop::feedback_step(double r, double y, bool valid) noexcept {
  double u = pid_.step(r, y, valid, last_saturation_);
  for (std::size_t i = 0; i < notches_; ++i) u = notch_[i].step(u);
  if (low_pass_on_) u = low_pass_.step(u);
  u_fb_ = u;
  return u;
}

void FeedforwardLoop::publish_control() noexcept {
  fb_output_.store(u_fb_, std::memory_order_relaxed);
  fb_integrator_.store(pid_.integrator(), std::memory_order_relaxed);
  if (ilc_) {
    ilc_iterations_.store(ilc_->iterations(), std::memory_order_relaxed);
    ilc_rms_.store(ilc_->last_period_rms(), std::memory_order_relaxed);
    ilc_state_.store(ilc_->state(), std::memory_order_relaxed);
    ilc_holds_.store(ilc_->holds(), std::memory_order_relaxed);
  }
}

void FeedforwardLoop::run() noexcept {
  // Real-time set-up in the thread itself, before the first deadline.
  std::string err;
  if (cfg_.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(cfg_.cpu, &set);
    if (int e = pthread_setaffinity_np(pthread_self(), sizeof set, &set))
      err = "loop.cpu = " + std::to_string(cfg_.cpu) + ": pthread_setaffinity_np failed: " + std::strerror(e);
  }
  if (err.empty() && cfg_.lock_memory && mlockall(MCL_CURRENT | MCL_FUTURE) != 0)
    err = std::string("loop.lock_memory = true: mlockall failed: ") + std::strerror(errno) +
          " (needs CAP_IPC_LOCK or a large enough RLIMIT_MEMLOCK)";
  if (err.empty() && cfg_.realtime) {
    sched_param sp{};
    sp.sched_priority = cfg_.priority;
    if (int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp))
      err = "loop.realtime = true: SCHED_FIFO priority " + std::to_string(cfg_.priority) +
            " refused: " + std::strerror(e) + " (needs CAP_SYS_NICE or an rtprio limit)";
  }
  if (!err.empty()) {
    setup_error_ = err;
    setup_.store(-1, std::memory_order_release);
    return;
  }
  // 1 ns timer slack (the default 50 µs would add itself to every wake-up).
  (void)prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);
  {  // pre-fault the stack the loop will use
    volatile unsigned char stack[64 * 1024];
    for (std::size_t i = 0; i < sizeof stack; i += 4096) stack[i] = 0;
  }
  setup_.store(1, std::memory_order_release);

  std::int64_t deadline = now_ns() + period_ns_;
  last_good_reading_ns_ = deadline;
  bool catching_up = false;
  for (;;) {
    if (!cfg_.paced) {  // simulated time: no clock, no timing statistics
      iterate(deadline, deadline);
      deadline += period_ns_;
      if (state_.load(std::memory_order_relaxed) == LoopState::stopped) break;
      continue;
    }
    const timespec ts = to_timespec(deadline);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
    const std::int64_t wake = now_ns();
    // A sample whose deadline had passed before the loop slept (catching up after an
    // overrun) did not wake late: its lateness is the stall's, counted apart.
    (catching_up ? catch_up_ : latency_).record(wake - deadline);
    iterate(deadline, wake);
    const std::int64_t end = now_ns();
    compute_.record(end - wake);
    std::int64_t next = deadline + period_ns_;
    catching_up = false;
    if (end > next) {
      overruns_.store(overruns_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
      pending_flags_ |= trace_overrun;
      if (cfg_.overrun_policy == OverrunPolicy::skip) {
        // Deadlines next, next + T, ... up to end have passed: skip them; the sample
        // index (and so the set-point) follows the clock.
        const std::int64_t missed = (end - next) / period_ns_ + 1;
        next += missed * period_ns_;
        index_ += missed;
        skipped_.store(skipped_.load(std::memory_order_relaxed) + static_cast<std::uint64_t>(missed),
                       std::memory_order_relaxed);
        pending_flags_ |= trace_periods_skipped;
      } else {
        catching_up = true;
      }
    }
    deadline = next;
    if (state_.load(std::memory_order_relaxed) == LoopState::stopped) break;
  }
}

void FeedforwardLoop::raise(FaultCode c) noexcept {
  if (cur_state_ == LoopState::faulted) return;
  const std::uint64_t n = faults_.load(std::memory_order_relaxed);
  if (n < events_.size()) events_[n] = FaultEvent{c, index_};
  faults_.store(n + 1, std::memory_order_relaxed);
  last_fault_.store(c, std::memory_order_relaxed);
  cur_flags_ |= trace_fault_event;
  cur_state_ = LoopState::faulted;
}

void FeedforwardLoop::iterate(std::int64_t deadline, std::int64_t /*wake*/) noexcept {
  const SafetyConfig& sc = cfg_.safety;
  cur_flags_ = pending_flags_;
  pending_flags_ = 0;
  cur_state_ = state_.load(std::memory_order_relaxed);

  // Requests from other threads.
  if (cfg_.max_samples != 0 && static_cast<std::uint64_t>(index_) >= cfg_.max_samples) stop_request_.store(true);
  const bool stop = stop_request_.load(std::memory_order_acquire);
  if (disarm_request_.exchange(false, std::memory_order_acq_rel) && cur_state_ == LoopState::running)
    cur_state_ = LoopState::disarmed;
  if (arm_request_.exchange(false, std::memory_order_acq_rel) && !stop && !output_disabled_ &&
      (cur_state_ == LoopState::disarmed || cur_state_ == LoopState::faulted)) {
    comp_.reset();
    traj_[static_cast<std::size_t>(traj_active_.load(std::memory_order_relaxed))].restart();
    traj_start_index_ = index_;
    hold_drift_.reset();
    have_next_ = false;
    cur_state_ = LoopState::running;
    fb_armed_ = false;               // presets at the first valid reading (bumpless)
    if (ilc_) ilc_->resume();        // same trajectory, restarted: the correction still fits
  }
  if (stop && (cur_state_ == LoopState::running || cur_state_ == LoopState::disarmed)) cur_state_ = LoopState::stopping;
  if (stop && stop_start_index_ < 0) stop_start_index_ = index_;
  const int requested = traj_requested_.load(std::memory_order_acquire);
  int active = traj_active_.load(std::memory_order_relaxed);
  if (requested != active) {
    active = requested;
    traj_[static_cast<std::size_t>(active)].restart();
    traj_active_.store(active, std::memory_order_release);
    traj_start_index_ = index_;
    hold_drift_.reset();
    cur_flags_ |= trace_trajectory_switch;
    if (ilc_) ilc_->reset();  // a correction learnt on another trajectory does not fit
  }
  Trajectory& traj = traj_[static_cast<std::size_t>(active)];

  // Sensor.
  const std::int64_t timeout_ns = static_cast<std::int64_t>(std::llround(sc.sensor_timeout_s * 1e9));
  double measured = kNaN;
  driver::Reading rd;
  const driver::IoStatus rs = driver_.read(deadline, rd);
  if (rs == driver::IoStatus::ok) {
    if (!std::isfinite(rd.position_um)) {
      raise(FaultCode::reading_not_finite);
    } else {
      if (rd.t_ns < deadline) cur_flags_ |= trace_late_reading;
      if (rd.flags & driver::reading_saturated) cur_flags_ |= trace_saturated_reading;
      if (rd.flags & driver::reading_before_last_command) cur_flags_ |= trace_reading_lags;
      if (deadline - rd.t_ns <= timeout_ns) {
        measured = rd.position_um;
        if (rd.t_ns > last_good_reading_ns_) last_good_reading_ns_ = rd.t_ns;
      }
    }
  } else if (rs != driver::IoStatus::no_data) {
    raise(FaultCode::read_error);
  }
  if (std::isnan(measured)) cur_flags_ |= trace_no_reading;
  if (deadline - last_good_reading_ns_ > timeout_ns) raise(FaultCode::sensor_timeout);

  // Set-points: the one the previous command aimed at (now) and the next one.
  const double t_now = static_cast<double>(index_ - traj_start_index_) * period_s_;
  const double desired = have_next_ ? desired_next_ : traj.at(t_now).z_um;
  const Setpoint next = traj.at(t_now + period_s_);
  desired_next_ = next.z_um;
  have_next_ = true;
  desired_hist_[static_cast<std::size_t>(index_) % desired_history] = desired;
  sat_hist_[static_cast<std::size_t>(index_) % desired_history] = last_saturation_;  // of the command that aimed at it
  // The set-point this reading answers (control.sensor_delay_samples older), and whether
  // the reading answers a running command at all.
  const int delay = cfg_.control.sensor_delay_samples;
  const double desired_answered =
      delay == 0 ? desired : desired_hist_[static_cast<std::size_t>(index_ - delay) % desired_history];
  const bool answers_running = cur_state_ == LoopState::running && running_samples_ > delay;
  const bool reading_valid = answers_running && !std::isnan(measured) && !(cur_flags_ & trace_reading_lags);

  // Command.
  const ControlConfig& cc = cfg_.control;
  double x = command_v_;
  double model_next = model_um_;
  if (cur_state_ != LoopState::running) fb_armed_ = false;
  if (cur_state_ == LoopState::faulted && ilc_ && !ilc_->held()) ilc_->hold();
  if (cur_state_ == LoopState::running) {
    // Feedback (PID, notches, low-pass) on the reading, and the learnt correction.
    // The ILC learns from the tracking error of the sample this reading answers; its
    // correction shifts the PID's set-point too (serial learning: the PID then does not
    // fight the correction, and the loop from correction to position is close to 1).
    double correction = 0.0, correction_answered = 0.0;
    if (ilc_) {
      const std::int64_t k_answered = index_ - delay - traj_start_index_;
      double e = reading_valid ? desired_answered - measured : 0.0;
      for (std::size_t i = 0; i < ilc_notches_; ++i) e = ilc_notch_[i].step(e);
      // not into a clamp: where the command that answered was clamped (the input range or
      // the slew limit), an error asking for more in that direction is not learnt - the
      // correction cannot act there, and learning it would wind up (and Q spread it around)
      const control::Saturation sat = sat_hist_[static_cast<std::size_t>(index_ - delay) % desired_history];
      const bool into_clamp = (sat == control::Saturation::low && e < 0.0) || (sat == control::Saturation::high && e > 0.0);
      ilc_->learn(k_answered, e, reading_valid && !into_clamp);
      correction = ilc_->correction(index_ + 1 - traj_start_index_);
      correction_answered = ilc_->correction(k_answered);
    }
    double u = 0.0;
    if (cc.feedback()) {
      const double r = desired_answered + correction_answered;
      if (!fb_armed_ && reading_valid) control_arm(r, measured);
      if (fb_armed_) u = feedback_step(r, measured, reading_valid);
      else if (cc.mode == ControlMode::feedback) u = command_v_;  // hold until the first reading
    }
    const bool inject_z = cc.mode == ControlMode::both && cc.inject == ControlInject::displacement;
    const bool inject_v = cc.mode == ControlMode::both && cc.inject == ControlInject::voltage;
    const double z_in = next.z_um + correction + (inject_z ? u : 0.0);
    // only the preview method uses the next extremum (the others get the set-point)
    const double target = comp_.method() == Method::preview ? next.next_extremum_um : z_in;
    if (!std::isfinite(z_in) || !std::isfinite(target)) {
      cur_flags_ |= trace_setpoint_rejected;
      raise(FaultCode::setpoint_not_finite);
    } else {
      // The slew window goes into the compensator, which clamps to it and stays in step
      // with the command actually written.
      const double max_step = sc.slew_rate_v_per_s * period_s_;
      StepInput<double> in;
      in.z = z_in;
      in.rate_z = next.z_um;  // the weights follow the motion, not the corrections
      in.target = target;
      in.target_known = true;
      in.lo = command_v_ - max_step;
      in.hi = command_v_ + max_step;
      if (inject_v) in.x_offset = u;
      if (cc.mode == ControlMode::feedback) {
        // The PID alone: its output is the command (within the window and the model's
        // range); the compensator steps with its window pinned there, so its model follows.
        const double lo = std::max(in.lo, comp_.input_min()), hi = std::min(in.hi, comp_.input_max());
        const double xf = std::isfinite(u) ? std::min(std::max(u, lo), hi) : command_v_;
        in.z = next.z_um;
        in.lo = in.hi = xf;
      }
      StepResult<double> r = comp_.step(in);
      if (cc.mode == ControlMode::feedback && !(r.flags & step_rejected)) {
        // the clamp that counts is the PID output's, not the inverse's answer's
        const double want = u;
        r.flags &= ~static_cast<std::uint32_t>(step_clamped_low | step_clamped_high);
        if (r.x > want) r.flags |= step_clamped_low;
        if (r.x < want) r.flags |= step_clamped_high;
      }
      last_saturation_ = (r.flags & step_clamped_high)  ? control::Saturation::high
                         : (r.flags & step_clamped_low) ? control::Saturation::low
                                                        : control::Saturation::none;
      if (r.flags & step_rejected) {
        cur_flags_ |= trace_setpoint_rejected;
        raise(FaultCode::setpoint_not_finite);
      } else if (!std::isfinite(r.x) || !std::isfinite(r.z_model)) {
        // a command that is not a number, or one whose model output is not (the
        // compensator's model diverged: its next commands mean nothing either)
        raise(FaultCode::command_not_finite);
      } else {
        x = r.x;
        model_next = r.z_model;
        // A clamp at the model's input range is a clamp; one inside it is the slew window.
        if (r.flags & step_clamped_low) cur_flags_ |= x <= comp_.input_min() ? trace_clamped_low : trace_slew_limited;
        if (r.flags & step_clamped_high) cur_flags_ |= x >= comp_.input_max() ? trace_clamped_high : trace_slew_limited;
        if (r.flags & step_weights_held) cur_flags_ |= trace_weights_held;
        // Defence in depth: never step past the slew limit, whatever the compensator did.
        if (x > command_v_ + max_step) {
          x = command_v_ + max_step;
          cur_flags_ |= trace_slew_limited;
        } else if (x < command_v_ - max_step) {
          x = command_v_ - max_step;
          cur_flags_ |= trace_slew_limited;
        }
      }
    }
  }
  bool reached_safe = false;
  bool cut_stop = false;  // the stop ends in this sample whatever the ramp
  if (cur_state_ == LoopState::stopping || cur_state_ == LoopState::disarmed) {
    const double max_step = sc.ramp_rate_v_per_s * period_s_;
    const double d = sc.safe_output_v - command_v_;
    x = std::fabs(d) <= max_step ? sc.safe_output_v : command_v_ + (d > 0 ? max_step : -max_step);
    reached_safe = x == sc.safe_output_v;
    if (cur_state_ == LoopState::stopping && !reached_safe) {
      if (stop_now_request_.load(std::memory_order_acquire)) {
        stop_end_ = StopEnd::second_request;
        cut_stop = true;
      } else if (index_ - stop_start_index_ + 1 >= max_stop_samples_) {
        stop_end_ = StopEnd::max_stop_s;
        cut_stop = true;
      }
      if (cut_stop) {
        x = sc.safe_output_v;
        cur_flags_ |= trace_stop_cut;
      }
    }
  }
  // Defence in depth: whatever produced it (the compensator, the feedback, the stop ramp),
  // a command that is not a finite number is never written: the loop faults to the safe
  // output in this sample.
  if (!std::isfinite(x)) raise(FaultCode::command_not_finite);
  if (cur_state_ == LoopState::faulted) x = sc.safe_output_v;
  if (x < sc.output_min_v) {
    x = sc.output_min_v;
    cur_flags_ |= trace_clamped_low;
  } else if (x > sc.output_max_v) {
    x = sc.output_max_v;
    cur_flags_ |= trace_clamped_high;
  }

  // D/A.
  if (!output_disabled_) {
    const driver::IoStatus ws = driver_.write(driver::Command{deadline, x});
    if (ws != driver::IoStatus::ok) {
      raise(ws == driver::IoStatus::readback_mismatch ? FaultCode::dac_readback_mismatch : FaultCode::write_error);
      x = sc.safe_output_v;
      if (driver_.write(driver::Command{deadline, x}) != driver::IoStatus::ok) {
        (void)driver_.disable_output();
        output_disabled_ = true;
      }
    }
  }
  // The stop bound elapsed: the safe output is written, then the amplifier is switched off.
  if (cut_stop && stop_end_ == StopEnd::max_stop_s && !output_disabled_) {
    (void)driver_.disable_output();
    output_disabled_ = true;
  }
  if (output_disabled_) cur_flags_ |= trace_output_disabled;
  command_v_ = x;

  // Statistics over samples whose reading answers a tracking command.
  const bool running = cur_state_ == LoopState::running;
  const bool answered = running_samples_ > delay;  // the reading answers a running command
  running_samples_ = running ? std::min(running_samples_ + 1, 1 << 20) : 0;
  const double error = measured - desired_answered;
  // (a reading that lags the command compares an older position with this set-point)
  if (running && answered && !std::isnan(measured) && !(cur_flags_ & trace_reading_lags)) {
    cur_flags_ |= trace_tracking;
    sum_sq_ += error * error;
    if (std::fabs(error) > max_err_) max_err_ = std::fabs(error);
    ++tracking_;
    hold_drift_.add(traj, static_cast<double>(index_ - delay - traj_start_index_) * period_s_, error);
  }
  if (cur_flags_ & trace_slew_limited) ++slew_limited_;
  if (cur_flags_ & (trace_clamped_low | trace_clamped_high)) ++clamped_;
  if (cur_flags_ & trace_weights_held) ++weights_held_;
  prev_running_ = running;
  publish_control();

  switch (cur_state_) {
    case LoopState::disarmed: cur_flags_ |= trace_disarmed; break;
    case LoopState::faulted: cur_flags_ |= trace_faulted; break;
    case LoopState::stopping: cur_flags_ |= trace_stopping; break;
    default: break;
  }
  TraceSample ts;
  ts.index = index_;
  ts.t_ns = deadline;
  ts.desired_um = desired;
  ts.command_v = x;
  ts.measured_um = measured;
  ts.model_um = model_um_;
  ts.error_um = error;
  ts.flags = cur_flags_;
  if (!ring_.push(ts)) {
    if (cfg_.paced) {
      dropped_.store(dropped_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
    } else {  // off-line: wait for the consumer rather than lose a sample
      while (!ring_.push(ts)) std::this_thread::yield();
    }
  }
  model_um_ = model_next;

  if (cur_state_ == LoopState::stopping && reached_safe) {
    stop_end_ = StopEnd::ramp;
    cur_state_ = LoopState::stopped;
  }
  if (cur_state_ == LoopState::stopping && cut_stop) cur_state_ = LoopState::stopped;
  if (stop && (cur_state_ == LoopState::faulted)) cur_state_ = LoopState::stopped;
  ++index_;
  samples_.store(samples_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  state_.store(cur_state_, std::memory_order_release);
}

}  // namespace pihyst::runtime
