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

namespace {

// The loop's own fields (not an axis's).
void validate_loop_fields(const LoopConfig& c) {
  const double rate_hz = c.rate_hz;
  const int priority = c.priority, cpu = c.cpu, cpu_dma_latency_us = c.cpu_dma_latency_us;
  const std::size_t ring_capacity = c.ring_capacity;
  constexpr int cpu_dma_latency_auto = LoopConfig::cpu_dma_latency_auto;
  if (!(std::isfinite(rate_hz) && rate_hz >= 1.0 && rate_hz <= 100000.0))
    bad("loop.rate_hz", rate_hz, "must be a number in [1, 100000]");
  if (priority < 1 || priority > 99) bad("loop.priority", priority, "must be an integer in [1, 99] (SCHED_FIFO)");
  if (cpu < -1 || cpu >= CPU_SETSIZE) bad("loop.cpu", cpu, "must be -1 (any) or a CPU number");
  if (cpu_dma_latency_us != cpu_dma_latency_auto && (cpu_dma_latency_us < -1 || cpu_dma_latency_us > 1000000))
    bad("loop.cpu_dma_latency_us", cpu_dma_latency_us, "must be -1 (off) or an integer in [0, 1000000] µs");
  if (ring_capacity < 1024 || (ring_capacity & (ring_capacity - 1)) != 0 || ring_capacity > (1u << 24))
    bad("lcm.ring_capacity", static_cast<double>(ring_capacity), "must be a power of two in [1024, 16777216]");
}

// One axis's safety limits against its D/A's range.
void validate_safety(const SafetyConfig& s, const driver::OutputRange& range, double rate_hz) {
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
}

}  // namespace

void LoopConfig::validate(const driver::OutputRange& range) const {
  validate_loop_fields(*this);
  validate_safety(safety, range, rate_hz);
  control.validate(rate_hz);
}

namespace {

std::vector<AxisSetup> one_axis(const LoopConfig& cfg, RtCompensator& comp, Trajectory&& initial) {
  std::vector<AxisSetup> v;
  v.push_back(AxisSetup{comp, cfg.control, cfg.safety, std::move(initial)});
  return v;
}

}  // namespace

ControlLoop::ControlLoop(LoopConfig cfg, driver::IoDriver& driver, RtCompensator& comp, Trajectory initial)
    : ControlLoop(cfg, driver, one_axis(cfg, comp, std::move(initial))) {}

ControlLoop::ControlLoop(LoopConfig cfg, driver::IoDriver& driver, std::vector<AxisSetup> axes,
                                 std::vector<double> coupling)
    : cfg_(std::move(cfg)),
      driver_(driver),
      period_s_(1.0 / cfg_.rate_hz),
      period_ns_(static_cast<std::int64_t>(std::llround(1e9 / cfg_.rate_hz))),
      ring_(cfg_.ring_capacity) {
  const std::size_t n = axes.size();
  if (n < 1 || n > max_axes)
    bad("axes", static_cast<double>(n),
        "the loop takes 1 to " + std::to_string(max_axes) + " axes (its capacity, ControlLoop::max_axes)");
  if (driver_.axes() != n)
    bad("axes", static_cast<double>(n),
        std::string("the driver ") + driver_.name() + " serves " + std::to_string(driver_.axes()) + " axes");
  cfg_.safety = axes[0].safety;  // the one-axis fields are axis 0's
  cfg_.control = axes[0].control;
  validate_loop_fields(cfg_);
  period_s_ = static_cast<double>(period_ns_) * 1e-9;
  max_stop_samples_ = std::numeric_limits<std::int64_t>::max();
  for (std::size_t a = 0; a < n; ++a) {
    AxisSetup& ax = axes[a];
    try {
      validate_safety(ax.safety, driver_.axis_output_range(a), cfg_.rate_hz);
      ax.control.validate(cfg_.rate_hz);
      ax.trajectory.check_sampling(cfg_.rate_hz);
      ax.control.validate_trajectory(ax.trajectory.spec(), cfg_.rate_hz);
      axes_[a] = std::make_unique<AxisPipeline>(ax.control, ax.safety, cfg_.rate_hz, period_s_, ax.comp);
    } catch (const driver::ConfigError& e) {
      if (n == 1) throw;
      throw e.renamed("axis[" + std::to_string(a) + "]." + e.field());
    }
    // the strictest bound: every axis is at its safe output within its own max_stop_s
    max_stop_samples_ =
        std::min(max_stop_samples_, static_cast<std::int64_t>(std::ceil(ax.safety.max_stop_s / period_s_)));
    sensor_timeout_ns_[a] = static_cast<std::int64_t>(std::llround(ax.safety.sensor_timeout_s * 1e9));
    traj_[a][0] = std::move(ax.trajectory);
  }
  if (Error e = decoupling_.configure(Span<const double>(coupling.data(), coupling.size()), n))
    throw driver::ConfigError::from(e);
  if (!decoupling_.identity())
    for (std::size_t a = 0; a < n; ++a)
      if (axes[a].comp.method() == Method::preview)
        throw driver::ConfigError("axis[" + std::to_string(a) + "].compensator.method", "\"preview\"",
                                  "the preview inverse plans from its own axis's next extremum, which a coupled stage "
                                  "(coupling.matrix) mixes: use \"singularity-free\" or \"classical\"");
  axis_count_ = n;
  if (n > 1)
    axis_ring_ = std::make_unique<SpscRing<AxisTraceRecord>>(std::min(cfg_.ring_capacity, max_axis_trace_records));
}

ControlLoop::~ControlLoop() {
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
void ControlLoop::hold_dma_latency() {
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

void ControlLoop::release_dma_latency() noexcept {
  if (dma_fd_ >= 0) ::close(dma_fd_);
  dma_fd_ = -1;
}

void ControlLoop::start() {
  if (thread_.joinable()) throw std::logic_error("ControlLoop::start() called twice");
  hold_dma_latency();
  driver_.configure(period_s_);
  driver_.activate();
  for (std::size_t a = 0; a < axis_count_; ++a) axes_[a]->begin();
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

void ControlLoop::request_stop() noexcept { stop_request_.store(true, std::memory_order_release); }

void ControlLoop::request_stop_now() noexcept {
  stop_now_request_.store(true, std::memory_order_release);
  stop_request_.store(true, std::memory_order_release);
}

void ControlLoop::wait() {
  if (thread_.joinable()) {
    thread_.join();
    driver_.deactivate();
  }
  release_dma_latency();
}

bool ControlLoop::trajectory_pending(std::size_t axis) const noexcept {
  if (axis >= axis_count_) return false;
  return traj_requested_[axis].load(std::memory_order_acquire) != traj_active_[axis].load(std::memory_order_acquire);
}

bool ControlLoop::submit_trajectory(std::size_t axis, Trajectory&& next) {
  if (axis >= axis_count_)
    throw std::out_of_range("submit_trajectory: axis " + std::to_string(axis) + " of a loop with " +
                            std::to_string(axis_count_) + " axes");
  next.check_sampling(cfg_.rate_hz);  // throws: the running trajectory stays
  axes_[axis]->control().validate_trajectory(next.spec(), cfg_.rate_hz);  // ILC: the same period
  const int active = traj_active_[axis].load(std::memory_order_acquire);
  if (traj_requested_[axis].load(std::memory_order_acquire) != active) return false;
  const int slot = 1 - active;
  traj_[axis][static_cast<std::size_t>(slot)] = std::move(next);
  traj_requested_[axis].store(slot, std::memory_order_release);
  return true;
}

LoopStats ControlLoop::stats() const {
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
    const AxisStats a = axes_[0]->stats();  // one axis today
    s.tracking_samples = a.tracking_samples;
    s.rmse_um = a.rmse_um;
    s.max_error_um = a.max_error_um;
    s.holds = a.holds;
    s.hold_drift_um = a.hold_drift_um;
    s.slew_limited = a.slew_limited;
    s.clamped = a.clamped;
    s.weights_held = a.weights_held;
    s.rate_beyond_range = a.rate_beyond_range;
    s.fault_events = events_;
    for (std::size_t i = 0; i < axis_count_; ++i) s.axes.push_back(axes_[i]->stats());
  }
  return s;
}

ControlStats ControlLoop::control_stats() const noexcept { return axes_[0]->control_stats(); }

void ControlLoop::run() noexcept {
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
  last_good_reading_ns_.fill(deadline);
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
      if (state_.load(std::memory_order_relaxed) == LoopState::stopped) {
        // the last sample: no period follows it, none is skipped (the count would name
        // periods after the run that no trace record can show)
      } else if (cfg_.overrun_policy == OverrunPolicy::skip) {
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

void ControlLoop::raise(FaultCode c, int axis) noexcept {
  if (cur_state_ == LoopState::faulted) return;
  const std::uint64_t n = faults_.load(std::memory_order_relaxed);
  if (n < events_.size()) events_[n] = FaultEvent{c, index_, axis};
  faults_.store(n + 1, std::memory_order_relaxed);
  last_fault_.store(c, std::memory_order_relaxed);
  cur_flags_ |= trace_fault_event;
  cur_state_ = LoopState::faulted;
}

void ControlLoop::iterate(std::int64_t deadline, std::int64_t /*wake*/) noexcept {
  const std::size_t n = axis_count_;
  cur_flags_ = pending_flags_;  // the loop's flags; each axis adds its own (axis_flags)
  pending_flags_ = 0;
  cur_state_ = state_.load(std::memory_order_relaxed);
  std::array<std::uint32_t, max_axes> axis_flags{};

  // Requests from other threads.
  if (cfg_.max_samples != 0 && static_cast<std::uint64_t>(index_) >= cfg_.max_samples) stop_request_.store(true);
  const bool stop = stop_request_.load(std::memory_order_acquire);
  if (disarm_request_.exchange(false, std::memory_order_acq_rel) && cur_state_ == LoopState::running)
    cur_state_ = LoopState::disarmed;
  if (arm_request_.exchange(false, std::memory_order_acq_rel) && !stop && !output_disabled_ &&
      (cur_state_ == LoopState::disarmed || cur_state_ == LoopState::faulted)) {
    for (std::size_t a = 0; a < n; ++a) {
      axes_[a]->on_arm();
      traj_[a][static_cast<std::size_t>(traj_active_[a].load(std::memory_order_relaxed))].restart();
      traj_start_index_[a] = index_;
    }
    cur_state_ = LoopState::running;
  }
  if (stop && (cur_state_ == LoopState::running || cur_state_ == LoopState::disarmed)) cur_state_ = LoopState::stopping;
  if (stop && stop_start_index_ < 0) stop_start_index_ = index_;
  std::array<Trajectory*, max_axes> traj{};
  for (std::size_t a = 0; a < n; ++a) {
    const int requested = traj_requested_[a].load(std::memory_order_acquire);
    int active = traj_active_[a].load(std::memory_order_relaxed);
    if (requested != active) {
      active = requested;
      traj_[a][static_cast<std::size_t>(active)].restart();
      traj_active_[a].store(active, std::memory_order_release);
      traj_start_index_[a] = index_;
      axes_[a]->on_trajectory_switch();
      axis_flags[a] |= trace_trajectory_switch;
    }
    traj[a] = &traj_[a][static_cast<std::size_t>(active)];
  }

  // Sensor: every axis at once, each checked on its own.
  std::array<driver::Reading, max_axes> rd{};
  std::array<driver::IoStatus, max_axes> rs{};
  rs.fill(driver::IoStatus::no_data);
  driver_.read_all(deadline, rd.data(), rs.data());
  std::array<double, max_axes> measured{};
  for (std::size_t a = 0; a < n; ++a) {
    const std::int64_t timeout_ns = sensor_timeout_ns_[a];
    std::uint32_t& f = axis_flags[a];
    measured[a] = kNaN;
    if (rs[a] == driver::IoStatus::ok) {
      if (!std::isfinite(rd[a].position_um)) {
        raise(FaultCode::reading_not_finite, static_cast<int>(a));
      } else {
        if (rd[a].t_ns < deadline) f |= trace_late_reading;
        if (rd[a].flags & driver::reading_saturated) f |= trace_saturated_reading;
        if (rd[a].flags & driver::reading_before_last_command) f |= trace_reading_lags;
        if (deadline - rd[a].t_ns <= timeout_ns) {
          measured[a] = rd[a].position_um;
          if (rd[a].t_ns > last_good_reading_ns_[a]) last_good_reading_ns_[a] = rd[a].t_ns;
        }
      }
    } else if (rs[a] != driver::IoStatus::no_data) {
      raise(FaultCode::read_error, static_cast<int>(a));
    }
    if (std::isnan(measured[a])) f |= trace_no_reading;
    if (deadline - last_good_reading_ns_[a] > timeout_ns) raise(FaultCode::sensor_timeout, static_cast<int>(a));
  }

  // Whether a stop ends in this sample whatever the ramps (a second request comes first).
  StopEnd cut_end = StopEnd::none;
  if (cur_state_ == LoopState::stopping) {
    if (stop_now_request_.load(std::memory_order_acquire)) cut_end = StopEnd::second_request;
    else if (index_ - stop_start_index_ + 1 >= max_stop_samples_) cut_end = StopEnd::max_stop_s;
  }

  // The axes: each its command for the next period. A fault on one faults the loop, and
  // then every axis writes its own safe output in this sample.
  std::array<AxisSample, max_axes> in{};
  std::array<AxisCommand, max_axes> out{};
  bool reached_safe = true;  // every axis (stopping: the stop is over)
  bool cut_stop = false;     // the stop ends in this sample whatever the ramp
  const LoopState state_in = cur_state_;  // every axis sees the same state
  // The decoupling stage (math.md §9.2): every axis's next set-point z, then w = K⁻¹ z
  // (a non-finite z_j goes on as it is, so that axis's own check faults).
  std::array<double, max_axes> z_next{}, w_next{};
  for (std::size_t a = 0; a < n; ++a) {
    in[a].index = index_;
    in[a].traj_start = traj_start_index_[a];
    in[a].state = state_in;
    in[a].measured_um = measured[a];
    in[a].reading_lags = (axis_flags[a] & trace_reading_lags) != 0;
    in[a].stop_cut_due = cut_end != StopEnd::none;
    z_next[a] = axes_[a]->setpoints(in[a], *traj[a]);
    w_next[a] = z_next[a];
  }
  if (!decoupling_.identity()) {
    bool finite = true;
    for (std::size_t a = 0; a < n; ++a) finite = finite && std::isfinite(z_next[a]);
    if (finite) decoupling_.solve(z_next.data(), w_next.data());
  }
  for (std::size_t a = 0; a < n; ++a) {
    out[a] = axes_[a]->command(in[a], w_next[a]);
    axis_flags[a] |= out[a].flags;
    if (out[a].fault != FaultCode::none) raise(out[a].fault, static_cast<int>(a));
    reached_safe = reached_safe && out[a].reached_safe;
    cut_stop = cut_stop || out[a].stop_cut;
  }
  if (cut_stop) stop_end_ = cut_end;
  if (cur_state_ == LoopState::faulted)
    for (std::size_t a = 0; a < n; ++a) out[a].command_v = axes_[a]->safe_output_v();

  // D/A: every axis in one write; a failed write makes every axis safe and writes again,
  // and if that fails too, the amplifier output is disabled.
  std::array<driver::Command, max_axes> cmd{};
  for (std::size_t a = 0; a < n; ++a) cmd[a] = driver::Command{deadline, out[a].command_v};
  if (!output_disabled_) {
    const driver::IoStatus ws = driver_.write_all(cmd.data());
    if (ws != driver::IoStatus::ok) {
      raise(ws == driver::IoStatus::readback_mismatch ? FaultCode::dac_readback_mismatch : FaultCode::write_error);
      for (std::size_t a = 0; a < n; ++a) cmd[a].volts = axes_[a]->safe_output_v();
      if (driver_.write_all(cmd.data()) != driver::IoStatus::ok) {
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

  // Statistics (per axis, over samples whose reading answers a tracking command).
  for (std::size_t a = 0; a < n; ++a) {
    axes_[a]->record(in[a], cur_state_, cmd[a].volts, *traj[a], out[a]);
    axis_flags[a] |= out[a].flags;
  }

  switch (cur_state_) {
    case LoopState::disarmed: cur_flags_ |= trace_disarmed; break;
    case LoopState::faulted: cur_flags_ |= trace_faulted; break;
    case LoopState::stopping: cur_flags_ |= trace_stopping; break;
    default: break;
  }
  // The trace ring: axis 0, with the loop's flags.
  TraceSample ts;
  ts.index = index_;
  ts.t_ns = deadline;
  ts.desired_um = out[0].desired_um;
  ts.command_v = cmd[0].volts;
  ts.measured_um = measured[0];
  ts.model_um = out[0].model_um;
  ts.error_um = out[0].error_um;
  ts.flags = cur_flags_ | axis_flags[0];
  if (!ring_.push(ts)) {
    if (cfg_.paced) {
      dropped_.store(dropped_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
    } else {  // off-line: wait for the consumer rather than lose a sample
      while (!ring_.push(ts)) std::this_thread::yield();
    }
  }

  if (axis_ring_) {  // every axis, one record
    AxisTraceRecord r;
    r.index = index_;
    r.t_ns = deadline;
    r.loop_flags = cur_flags_;
    r.axes = static_cast<std::uint32_t>(n);
    for (std::size_t a = 0; a < n; ++a)
      r.axis[a] = AxisTraceValues{out[a].desired_um, cmd[a].volts, measured[a], out[a].model_um, out[a].error_um, axis_flags[a]};
    if (!axis_ring_->push(r)) axis_dropped_.store(axis_dropped_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  }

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
