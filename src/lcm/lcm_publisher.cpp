#include "pihyst/lcm/lcm_publisher.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstring>
#include <cstdint>
#include <algorithm>
#include <initializer_list>
#include <string>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>

#include <lcm/lcm-cpp.hpp>
#include <pihyst_lcm/axis_status_t.hpp>
#include <pihyst_lcm/axis_trace_batch_t.hpp>
#include <pihyst_lcm/command_t.hpp>
#include <pihyst_lcm/loop_status_t.hpp>
#include <pihyst_lcm/trace_batch_t.hpp>

#include "pihyst/io/atomic_file.hpp"
#include "pihyst/io/input_error.hpp"
#include "pihyst/text/echo_text.hpp"
#include "pihyst/text/number_text.hpp"

namespace pihyst::lcm {
namespace {

std::int64_t utime_now() {
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

bool valid_channel(const std::string& c) {
  if (c.empty() || c.size() > 63) return false;
  for (char ch : c)
    if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '-' || ch == '/' || ch == '.')) return false;
  return true;
}

// Moves what `ring` holds into `batch` (fill of it used), publishing each full batch, and
// what is left when final_flush.
template <class T, class Publish>
void drain_ring(runtime::SpscRing<T>& ring, std::vector<T>& batch, std::size_t& fill, bool final_flush, Publish publish) {
  for (;;) {
    const std::size_t want = batch.size() - fill;
    const std::size_t n = ring.pop(batch.data() + fill, want);
    fill += n;
    if (fill == batch.size()) {
      publish();
      continue;
    }
    if (n == 0 || n < want) break;
  }
  if (final_flush) publish();
}

}  // namespace

void LcmConfig::validate() const {
  if (!url.empty() && url.rfind("udpm://", 0) != 0 && url.rfind("memq://", 0) != 0 && url.rfind("file://", 0) != 0 &&
      url.rfind("tcpq://", 0) != 0)
    throw driver::ConfigError("lcm.url", "\"" + url + "\"", "must start with udpm://, memq://, tcpq:// or file://");
  for (auto [name, v] : {std::pair<const char*, const std::string*>{"lcm.trace_channel", &trace_channel},
                         {"lcm.status_channel", &status_channel},
                         {"lcm.command_channel", &command_channel},
                         {"lcm.axis_trace_channel", &axis_trace_channel},
                         {"lcm.axis_status_channel", &axis_status_channel}})
    if (!valid_channel(*v)) throw driver::ConfigError(name, "\"" + *v + "\"", "must be 1-63 characters of letters, digits, _ - / .");
  if (batch_size < 1 || batch_size > 10000)
    throw driver::ConfigError("lcm.batch_size", std::to_string(batch_size), "must be an integer in [1, 10000]");
  if (!(std::isfinite(status_period_s) && status_period_s >= 0.01 && status_period_s <= 3600))
    throw driver::ConfigError("lcm.status_period_s", status_period_s, "must be a number in [0.01, 3600]");
  if (commands && url.empty()) throw driver::ConfigError("lcm.commands", "true", "needs lcm.url (commands arrive on the live bus)");
}

std::string n_components_refusal(long long n) {
  return "command.n_components = " + std::to_string(n) + ": must be in [1, " +
         std::to_string(runtime::SinesSpec::max_components) + "] (the number of sines of kind \"sines\"; 0 for other commands)";
}

namespace {

// A configuration error of the spec a command became, under the command's field names:
// "trajectory.z_min_um" is the command's "command.z_min_um".
std::string command_error(const driver::ConfigError& e) {
  const std::string& f = e.field();
  std::string msg = e.renamed("command." + (f.rfind("trajectory.", 0) == 0 ? f.substr(11) : f)).what();
  // a ramps command has no min_swing_um: it is derived from the command's z range
  const std::string file_term = "min_swing_um x loop.rate_hz";
  if (const auto at = msg.find(file_term); at != std::string::npos)
    msg.replace(at, file_term.size(), "the shortest swing min(1, (z_max_um - z_min_um) / 4) um x loop.rate_hz");
  return msg;
}

}  // namespace

std::string validate_command(const pihyst_lcm::command_t& c, runtime::TrajectorySpec* out,
                             const std::vector<std::string>& axis_names, std::size_t* axis) {
  if (c.action == "arm" || c.action == "disarm") {
    if (!c.axis.empty())
      return "command.axis = \"" + text::echo_text(c.axis) + "\": " + c.action +
             " acts on every axis (the loop arms and disarms as one); leave axis \"\"";
    return "";
  }
  if (c.action != "trajectory")
    return "command.action = \"" + text::echo_text(c.action) + "\": must be \"arm\", \"disarm\" or \"trajectory\"";
  std::size_t ax = 0;
  if (!c.axis.empty()) {
    const auto at = std::find(axis_names.begin(), axis_names.end(), c.axis);
    if (at == axis_names.end()) {
      std::string known;
      for (const std::string& n : axis_names) known += (known.empty() ? "\"" : ", \"") + text::echo_text(n) + "\"";
      return "command.axis = \"" + text::echo_text(c.axis) + "\": " +
             (axis_names.empty() ? std::string("the loop has one axis; leave axis \"\"")
                                 : "no such axis (the loop's axes: " + known + "; \"\" is the first)");
    }
    ax = static_cast<std::size_t>(at - axis_names.begin());
  }
  runtime::TrajectorySpec s;
  if (c.kind == "triangle") {
    s.kind = runtime::TrajectoryKind::triangle;
    s.triangle.frequency_hz = c.frequency_hz;
    s.triangle.z_min_um = c.z_min_um;
    s.triangle.z_max_um = c.z_max_um;
    s.triangle.turnaround = c.turnaround;
  } else if (c.kind == "ramps") {
    s.kind = runtime::TrajectoryKind::ramps;
    if (c.seed < 0) return "command.seed = " + std::to_string(c.seed) + ": must be >= 0";
    s.ramps.seed = static_cast<std::uint64_t>(c.seed);
    s.ramps.z_min_um = c.z_min_um;
    s.ramps.z_max_um = c.z_max_um;
    s.ramps.velocity_min_um_s = c.velocity_min_um_s;
    s.ramps.velocity_max_um_s = c.velocity_max_um_s;
    s.ramps.min_swing_um = std::min(1.0, 0.25 * (c.z_max_um - c.z_min_um));
  } else if (c.kind == "sines") {
    s.kind = runtime::TrajectoryKind::sines;
    if (c.n_components < 1 || c.n_components > static_cast<int>(runtime::SinesSpec::max_components))
      return n_components_refusal(c.n_components);
    s.sines.offset_um = c.offset_um;
    s.sines.amplitudes_um = c.amplitudes_um;
    s.sines.frequencies_hz = c.frequencies_hz;
    s.sines.phases_rad = c.phases_rad;
  } else {
    return "command.kind = \"" + text::echo_text(c.kind) + "\": must be \"triangle\", \"ramps\" or \"sines\" (csv only from the config file)";
  }
  try {
    s.validate();
  } catch (const driver::ConfigError& e) {
    return command_error(e);  // the command's fields have the configuration's names under "command."
  }
  if (out) *out = std::move(s);
  if (axis) *axis = ax;
  return "";
}

TracePublisher::TracePublisher(LcmConfig cfg, runtime::ControlLoop& loop, TrajectoryHandler on_trajectory,
                               std::vector<std::string> axis_names)
    : cfg_(std::move(cfg)), loop_(loop), on_trajectory_(std::move(on_trajectory)), axis_names_(std::move(axis_names)) {
  cfg_.validate();
  if (loop_.axis_traces()) {
    // every axis gets a name in the per-axis messages (a caller without names: "0", "1", ...)
    if (axis_names_.size() != loop_.axis_count()) {
      axis_names_.clear();
      for (std::size_t a = 0; a < loop_.axis_count(); ++a) axis_names_.push_back(std::to_string(a));
    }
    axis_batch_.resize(static_cast<std::size_t>(cfg_.batch_size));
    axis_errors_.resize(loop_.axis_count());
  }
  if (cfg_.commands && !on_trajectory_)
    throw std::invalid_argument("TracePublisher: lcm.commands needs a trajectory handler (the run's one trajectory check)");
  batch_.resize(static_cast<std::size_t>(cfg_.batch_size));
  if (!cfg_.url.empty()) {
    live_ = std::make_unique<::lcm::LCM>(cfg_.url);
    if (!live_->good())
      throw std::runtime_error("lcm.url = \"" + cfg_.url +
                               "\": LCM could not open it (for udpm://, a multicast route is needed; "
                               "see docs/ffctl.md, 'LCM')");
  }
  if (!cfg_.log_file.empty()) {
    // Opened here, before the loop writes a first set-point, by the one output rule
    // (io::OutputFile): a file or a link's target gets a unique temporary in its directory,
    // renamed into place at finish(); a device or FIFO is written in place; a directory,
    // a missing directory, a socket or a FIFO without a reader is refused.
    try {
      log_ = std::make_unique<io::OutputFile>(cfg_.log_file, "lcm.log_file");
    } catch (const io::InputError& e) {
      throw std::runtime_error(e.what());
    }
  }
  if (cfg_.commands && live_) {
    live_->subscribeFunction<TracePublisher*>(  // raw frames: decode_command checks them first
        cfg_.command_channel,
        [](const ::lcm::ReceiveBuffer* rbuf, const std::string&, TracePublisher* self) {
          pihyst_lcm::command_t msg;
          const std::string err = decode_command(rbuf->data, rbuf->data_size, msg);
          if (err.empty()) {
            self->on_command(msg);
          } else {
            self->reject_command(err);
          }
        },
        this);
  }
}

TracePublisher::~TracePublisher() {
  if (thread_.joinable()) {
    stop_.store(true);
    thread_.join();
  }
  // without finish() (a run refused at start) the OutputFile removes its temporary
}

void TracePublisher::keep_log() { log_kept_ = true; }

// One event of the LCM log format (lcm/eventlog.c: big-endian magic 0xEDA1DA01, event
// number, timestamp in µs, channel length, data length, channel, data), written through
// the checked OutputFile instead of LCM's file provider (which ignores write errors).
template <class Msg>
void TracePublisher::log_message(const std::string& channel, const Msg& msg) {
  if (!log_ || !log_error_.empty()) return;
  const int size = msg.getEncodedSize();
  const std::size_t head = 4 + 8 + 8 + 4 + 4;
  log_buf_.resize(head + channel.size() + static_cast<std::size_t>(size));
  unsigned char* b = log_buf_.data();
  auto put = [&b](std::uint64_t v, int bytes) {
    for (int i = bytes - 1; i >= 0; --i) *b++ = static_cast<unsigned char>(v >> (8 * i));
  };
  put(0xEDA1DA01u, 4);
  put(static_cast<std::uint64_t>(log_events_), 8);
  put(static_cast<std::uint64_t>(utime_now()), 8);
  put(channel.size(), 4);
  put(static_cast<std::uint64_t>(size), 4);
  std::memcpy(b, channel.data(), channel.size());
  b += channel.size();
  if (msg.encode(b, 0, size) != size) {
    log_error_ = "lcm.log_file " + cfg_.log_file + ": a message could not be encoded";
    return;
  }
  try {
    log_->write(log_buf_.data(), log_buf_.size());
    ++log_events_;
  } catch (const io::InputError& e) {
    log_error_ = e.what();  // the log stops here; an existing file is left as it was
  }
}

void TracePublisher::start() {
  thread_ = std::thread([this] { run(); });
}

std::string TracePublisher::last_command_error() const {
  std::lock_guard<std::mutex> g(err_mutex_);
  return last_cmd_error_;
}

void TracePublisher::on_command(const pihyst_lcm::command_t& cmd) {
  runtime::TrajectorySpec spec;
  std::size_t axis = 0;
  std::string err = validate_command(cmd, &spec, axis_names_, &axis);
  if (err.empty() && loop_.stop_requested()) {
    // the stop ramp (SIGINT/SIGTERM, the end of --duration): nothing more is taken
    err = "command.action = \"" + text::echo_text(cmd.action) +
          "\": refused, ffctl is stopping (ramping to the safe output)";
  } else if (err.empty()) {
    if (cmd.action == "arm") {
      loop_.arm();
    } else if (cmd.action == "disarm") {
      loop_.disarm();
    } else {
      try {
        if (!on_trajectory_(axis, spec))
          err = "command.action = \"trajectory\": a previous trajectory change is still pending";
      } catch (const driver::ConfigError& e) {
        err = command_error(e);
      } catch (const std::exception& e) {
        err = e.what();
      }
    }
  }
  if (err.empty()) {
    cmd_ok_.fetch_add(1);
  } else {
    reject_command(err);
  }
}

void TracePublisher::reject_command(const std::string& why) {
  cmd_bad_.fetch_add(1);
  std::lock_guard<std::mutex> g(err_mutex_);
  last_cmd_error_ = why;
}

std::string decode_command(const void* data, std::size_t size, pihyst_lcm::command_t& out) {
  constexpr std::size_t max_frame = 4096;  // the largest valid frame is well under 1 KiB
  if (size > max_frame)
    return "command frame of " + std::to_string(size) + " bytes: larger than " + std::to_string(max_frame);
  const auto* b = static_cast<const unsigned char*>(data);
  auto read_i32 = [&](std::size_t at, std::int64_t& v) {
    if (at + 4 > size) return false;
    v = static_cast<std::int32_t>((std::uint32_t{b[at]} << 24) | (std::uint32_t{b[at + 1]} << 16) |
                                  (std::uint32_t{b[at + 2]} << 8) | std::uint32_t{b[at + 3]});
    return true;
  };
  // the fingerprint first: a frame of another type (or of an older command_t) is named so
  std::uint64_t hash = 0;
  for (std::size_t i = 0; i < 8 && i < size; ++i) hash = (hash << 8) | b[i];
  if (size < 8 || hash != static_cast<std::uint64_t>(pihyst_lcm::command_t::getHash()))
    return "command frame: not a pihyst_lcm.command_t (wrong fingerprint; a sender built from an older "
           "lcm/command_t.lcm, without turnaround or axis, has another)";
  // utime, sequence; then two strings (int32 length with the NUL, bytes)
  std::size_t pos = 8 + 8 + 8;
  for (const char* field : {"action", "kind"}) {
    std::int64_t len = 0;
    if (!read_i32(pos, len) || len < 1 || static_cast<std::size_t>(len) > size - pos - 4)
      return std::string("command frame truncated or corrupt at command.") + field;
    pos += 4 + static_cast<std::size_t>(len);
  }
  pos += 5 * 8 + 8 + 8;  // frequency, z range, velocity range, seed, offset
  std::int64_t n = 0;
  if (!read_i32(pos, n)) return "command frame truncated before command.n_components";
  if (n < 0 || n > static_cast<std::int64_t>(runtime::SinesSpec::max_components)) return n_components_refusal(n);
  pos += 4 + 3 * 8 * static_cast<std::size_t>(n) + 8;  // the sines' arrays, then turnaround
  std::int64_t axis_len = 0;  // then the axis string, the frame's last field
  if (!read_i32(pos, axis_len) || axis_len < 1 || size != pos + 4 + static_cast<std::size_t>(axis_len))
    return "command frame of " + std::to_string(size) + " bytes: does not match command.n_components = " +
           std::to_string(n) + " and a command.axis string at its end";
  if (out.decode(data, 0, static_cast<int>(size)) < 0) return "command frame: corrupt (the decoder refused it)";
  return "";
}

void TracePublisher::publish_batch() {
  if (fill_ == 0) return;
  pihyst_lcm::trace_batch_t m;
  m.utime = utime_now();
  m.first_sample = batch_[0].index;
  m.n = static_cast<std::int32_t>(fill_);
  m.t_ns.resize(fill_);
  m.desired_um.resize(fill_);
  m.command_v.resize(fill_);
  m.measured_um.resize(fill_);
  m.model_um.resize(fill_);
  m.error_um.resize(fill_);
  m.flags.resize(fill_);
  for (std::size_t i = 0; i < fill_; ++i) {
    const runtime::TraceSample& s = batch_[i];
    m.t_ns[i] = s.t_ns;
    m.desired_um[i] = s.desired_um;
    m.command_v[i] = s.command_v;
    m.measured_um[i] = s.measured_um;
    m.model_um[i] = s.model_um;
    m.error_um[i] = s.error_um;
    m.flags[i] = static_cast<std::int32_t>(s.flags);
  }
  bool ok = true;
  if (live_ && live_->publish(cfg_.trace_channel, &m) != 0) ok = false;
  if (log_) {
    log_message(cfg_.trace_channel, m);
    if (!log_error_.empty()) ok = false;
  }
  (ok ? published_ : failed_).fetch_add(fill_);
  fill_ = 0;
}

void TracePublisher::publish_axis_batch() {
  if (axis_fill_ == 0) return;
  const std::size_t n = axis_fill_, na = axis_names_.size();
  pihyst_lcm::axis_trace_batch_t m;
  m.utime = utime_now();
  m.first_sample = axis_batch_[0].index;
  m.n = static_cast<std::int32_t>(n);
  m.n_axes = static_cast<std::int32_t>(na);
  m.axis_names = axis_names_;
  m.t_ns.resize(n);
  m.loop_flags.resize(n);
  for (auto* f : {&m.desired_um, &m.command_v, &m.measured_um, &m.model_um, &m.error_um})
    f->assign(na, std::vector<double>(n));
  m.flags.assign(na, std::vector<std::int32_t>(n));
  for (std::size_t i = 0; i < n; ++i) {
    const runtime::AxisTraceRecord& r = axis_batch_[i];
    m.t_ns[i] = r.t_ns;
    m.loop_flags[i] = static_cast<std::int32_t>(r.loop_flags);
    for (std::size_t a = 0; a < na && a < r.axes; ++a) {
      const runtime::AxisTraceValues& v = r.axis[a];
      m.desired_um[a][i] = v.desired_um;
      m.command_v[a][i] = v.command_v;
      m.measured_um[a][i] = v.measured_um;
      m.model_um[a][i] = v.model_um;
      m.error_um[a][i] = v.error_um;
      m.flags[a][i] = static_cast<std::int32_t>(v.flags);
      if ((v.flags & runtime::trace_tracking) && std::isfinite(v.error_um)) {
        AxisErrors& e = axis_errors_[a];
        ++e.n;
        e.sum_sq += v.error_um * v.error_um;
        e.max_abs = std::max(e.max_abs, std::fabs(v.error_um));
        e.last = v.error_um;
      }
    }
  }
  bool ok = true;
  if (live_ && live_->publish(cfg_.axis_trace_channel, &m) != 0) ok = false;
  if (log_) {
    log_message(cfg_.axis_trace_channel, m);
    if (!log_error_.empty()) ok = false;
  }
  (ok ? axis_published_ : axis_failed_).fetch_add(n);
  axis_fill_ = 0;
}

std::uint64_t TracePublisher::axis_dropped() const noexcept { return loop_.axis_trace_dropped() + axis_failed_.load(); }

void TracePublisher::publish_axis_status(bool final_status) {
  const std::size_t na = axis_names_.size();
  pihyst_lcm::axis_status_t s;
  s.utime = utime_now();
  s.samples = static_cast<std::int64_t>(loop_.samples());
  s.n_axes = static_cast<std::int32_t>(na);
  s.axis_names = axis_names_;
  for (std::size_t a = 0; a < na; ++a) {
    const AxisErrors& e = axis_errors_[a];
    s.tracking_samples.push_back(e.n);
    s.rmse_um.push_back(e.n ? std::sqrt(e.sum_sq / static_cast<double>(e.n)) : 0.0);
    s.max_error_um.push_back(e.max_abs);
    s.last_error_um.push_back(e.n ? e.last : std::nan(""));
    const runtime::ControlStats c = loop_.axis(a).control_stats();
    s.control_mode.push_back(runtime::control_mode_name(c.mode));
    s.feedback_output.push_back(c.feedback_output);
    s.integrator.push_back(c.integrator);
    s.ilc_iterations.push_back(static_cast<std::int64_t>(c.ilc_iterations));
    s.ilc_period_rms_um.push_back(c.ilc_period_rms_um);
    s.ilc_state.push_back(c.ilc_enabled ? control::ilc_state_name(c.ilc_state) : "");
  }
  s.trace_dropped = static_cast<std::int64_t>(axis_dropped());
  s.final = final_status ? 1 : 0;
  if (live_) live_->publish(cfg_.axis_status_channel, &s);
  log_message(cfg_.axis_status_channel, s);
}

void TracePublisher::drain_axes(bool final_flush) {
  if (runtime::SpscRing<runtime::AxisTraceRecord>* ring = loop_.axis_traces())
    drain_ring(*ring, axis_batch_, axis_fill_, final_flush, [this] { publish_axis_batch(); });
}

void TracePublisher::publish_status(bool final_status) {
  pihyst_lcm::loop_status_t s;
  s.utime = utime_now();
  s.period_s = loop_.period_s();
  s.samples = static_cast<std::int64_t>(loop_.samples());
  s.overruns = static_cast<std::int64_t>(loop_.overruns());
  const runtime::LatencyHistogram& lat = loop_.latency();
  const runtime::LatencyHistogram& cmp = loop_.compute_time();
  s.latency_p50_us = lat.percentile_us(0.5);
  s.latency_p99_us = lat.percentile_us(0.99);
  s.latency_p999_us = lat.percentile_us(0.999);
  s.latency_max_us = lat.max_us();
  s.compute_p50_us = cmp.percentile_us(0.5);
  s.compute_p99_us = cmp.percentile_us(0.99);
  s.compute_max_us = cmp.max_us();
  const runtime::LoopState st = loop_.state();
  s.state = static_cast<std::int8_t>(st);
  s.state_text = runtime::loop_state_name(st);
  s.faults = static_cast<std::int64_t>(loop_.faults());
  s.last_fault = loop_.faults() ? runtime::fault_code_name(loop_.last_fault()) : "";
  s.trace_published = static_cast<std::int64_t>(published_.load());
  s.trace_dropped = static_cast<std::int64_t>(loop_.trace_dropped() + failed_.load());
  s.commands_accepted = static_cast<std::int64_t>(cmd_ok_.load());
  s.commands_rejected = static_cast<std::int64_t>(cmd_bad_.load());
  s.last_command_error = last_command_error();
  const runtime::ControlStats c = loop_.control_stats();
  s.control_mode = runtime::control_mode_name(c.mode);
  s.feedback_output = c.feedback_output;
  s.integrator = c.integrator;
  s.ilc_iterations = static_cast<std::int64_t>(c.ilc_iterations);
  s.ilc_period_rms_um = c.ilc_period_rms_um;
  s.ilc_state = c.ilc_enabled ? control::ilc_state_name(c.ilc_state) : "";
  s.ilc_holds = static_cast<std::int64_t>(c.ilc_holds);
  s.final = final_status ? 1 : 0;
  if (live_) live_->publish(cfg_.status_channel, &s);
  log_message(cfg_.status_channel, s);
  if (loop_.axis_traces()) publish_axis_status(final_status);
}

void TracePublisher::drain(bool final_flush) {
  drain_ring(loop_.traces(), batch_, fill_, final_flush, [this] { publish_batch(); });
}

void TracePublisher::run() {
  using clock = std::chrono::steady_clock;
  const auto status_period = std::chrono::duration<double>(cfg_.status_period_s);
  auto next_status = clock::now();
  while (!stop_.load(std::memory_order_acquire)) {
    drain(false);
    drain_axes(false);
    if (clock::now() >= next_status) {
      publish_status(false);
      next_status += std::chrono::duration_cast<clock::duration>(status_period);
    }
    if (live_) {
      // dispatches commands and memq deliveries; at most 2 ms
      live_->handleTimeout(2);
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  }
}

void TracePublisher::finish() {
  if (thread_.joinable()) {
    stop_.store(true, std::memory_order_release);
    thread_.join();
  }
  drain(true);
  drain_axes(true);
  publish_status(true);
  if (live_)
    while (live_->handleTimeout(0) > 0) {
    }
  if (log_ && log_error_.empty() && log_kept_) {
    // fsync'ed and renamed into place (a file), or closed and checked (a device, a FIFO)
    try {
      log_->commit();
    } catch (const io::InputError& e) {
      log_error_ = e.what();
    }
  }
  if (log_ && !log_->committed()) log_->abandon();  // a failed log: an existing file stays as it was
}

}  // namespace pihyst::lcm
