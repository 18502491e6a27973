#pragma once
// The non-real-time side of the traces: a publisher thread drains the loop's SPSC
// ring, batches samples into pihyst_lcm::trace_batch_t, publishes them and the loop
// status (pihyst_lcm::loop_status_t) on a live LCM URL and/or into an LCM log file,
// and, when enabled, handles pihyst_lcm::command_t (arm, disarm, trajectory),
// validated field by field. It never blocks the loop: a full ring drops in the loop.
// A loop of more than one axis also has its per-axis ring (axis_trace.hpp): the publisher
// batches it into pihyst_lcm::axis_trace_batch_t and publishes pihyst_lcm::axis_status_t
// (each axis's error statistics and control state) beside loop_status_t.
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "pihyst/io/atomic_file.hpp"
#include "pihyst/runtime/loop.hpp"

namespace lcm {
class LCM;
}
namespace pihyst_lcm {
class command_t;
}

namespace pihyst::lcm {

struct LcmConfig {
  bool enabled = true;
  std::string url = "udpm://239.255.76.67:7667?ttl=0";  // "" : no live bus
  std::string log_file;                                 // "" : no log
  std::string trace_channel = "PIHYST_TRACE";
  std::string status_channel = "PIHYST_STATUS";
  std::string command_channel = "PIHYST_COMMAND";
  std::string axis_trace_channel = "PIHYST_AXIS_TRACE";    // more than one axis only
  std::string axis_status_channel = "PIHYST_AXIS_STATUS";  // more than one axis only
  bool commands = false;  // subscribe to the command channel
  int batch_size = 100;   // samples per trace message
  double status_period_s = 0.5;
  // Throws ConfigError (config_error.hpp) naming the field ("lcm.*") and the value.
  void validate() const;
};

// Validates a command and turns a "trajectory" command into a spec; returns "" when
// valid, otherwise the reason (naming the field and the value). `axis_names`: the loop's
// axes by name ([[axis]] tables; empty for a one-axis file, whose only axis is ""); the
// axis a trajectory command drives goes to *axis (0 for "").
std::string validate_command(const pihyst_lcm::command_t& cmd, runtime::TrajectorySpec* out,
                             const std::vector<std::string>& axis_names = {}, std::size_t* axis = nullptr);

// Decodes one command frame; returns "" on success, otherwise why it was refused. The
// declared array length is checked against the frame first: LCM's generated decoder
// allocates n_components doubles before it checks that the frame holds them, so a
// 100-byte frame could otherwise ask for 16 GiB (or a negative size) and kill ffctl.
std::string decode_command(const void* data, std::size_t size, pihyst_lcm::command_t& out);

// Takes a trajectory a command asks for, for one axis (0 in a one-axis loop): checks it as
// every other source of a trajectory is checked (ffctl::FfctlRunner::change_trajectory) and
// hands it to the loop; false while a previous hand-over is pending; throws
// driver::ConfigError (its "trajectory.*" field is reported as the command's "command.*")
// or another exception on a refusal.
using TrajectoryHandler = std::function<bool(std::size_t axis, const runtime::TrajectorySpec&)>;

// The refusal of a frame's n_components (the decoder and validate_command give one range).
std::string n_components_refusal(long long n);

class TracePublisher {
 public:
  // Opens the live URL and the log file (throws std::runtime_error naming them). The log
  // follows io::OutputFile's rule (atomic_file.hpp): a file is written under a unique
  // temporary name and renamed into place by finish() if keep_log() was called, so a run
  // that never starts (the loop refused to start) or whose log failed leaves an existing
  // log_file untouched; a device or FIFO is written in place.
  // `on_trajectory` is required when cfg.commands is set (std::invalid_argument otherwise).
  // Commands that arrive once a stop was requested (the stop ramp) are refused and counted.
  // `axis_names`: the loop's axes by name, one per axis of a loop of more than one axis (in
  // the per-axis messages, and how a command addresses an axis); empty for one axis.
  TracePublisher(LcmConfig cfg, runtime::ControlLoop& loop, TrajectoryHandler on_trajectory = {},
                 std::vector<std::string> axis_names = {});
  ~TracePublisher();
  TracePublisher(const TracePublisher&) = delete;
  TracePublisher& operator=(const TracePublisher&) = delete;

  void start();
  // The loop is running: finish() gives the log its name. Without it the temporary is removed.
  void keep_log();
  // Once the loop has stopped: drains the ring, publishes the rest and a final status,
  // joins the thread, commits the log (log_error() says why it could not be).
  void finish();
  // After finish(): "" when the log (if any) is complete, otherwise why it is not (the
  // option, the path and the errno text: a full disk, /dev/full, a FIFO's reader gone).
  const std::string& log_error() const noexcept { return log_error_; }

  std::uint64_t published() const noexcept { return published_.load(); }
  std::uint64_t publish_failures() const noexcept { return failed_.load(); }
  // The per-axis records (a loop of more than one axis): published, and lost (dropped in the
  // loop's full ring, or a failed publish).
  std::uint64_t axis_published() const noexcept { return axis_published_.load(); }
  std::uint64_t axis_dropped() const noexcept;
  std::uint64_t commands_accepted() const noexcept { return cmd_ok_.load(); }
  std::uint64_t commands_rejected() const noexcept { return cmd_bad_.load(); }
  std::string last_command_error() const;
  // The live LCM instance (nullptr without a URL), e.g. for an in-process memq
  // subscriber; its callbacks run on the publisher thread.
  ::lcm::LCM* live() noexcept { return live_.get(); }

 private:
  void run();
  void drain(bool final_flush);
  void publish_batch();
  void drain_axes(bool final_flush);
  void publish_axis_batch();
  void publish_status(bool final_status);
  void publish_axis_status(bool final_status);
  void on_command(const pihyst_lcm::command_t& cmd);
  void reject_command(const std::string& why);
  template <class Msg>
  void log_message(const std::string& channel, const Msg& msg);

  LcmConfig cfg_;
  runtime::ControlLoop& loop_;
  TrajectoryHandler on_trajectory_;
  std::unique_ptr<::lcm::LCM> live_;
  std::unique_ptr<io::OutputFile> log_;
  std::vector<unsigned char> log_buf_;  // one encoded log event (publisher thread)
  std::int64_t log_events_ = 0;
  std::string log_error_;  // the first log failure (publisher thread; read after finish())
  bool log_kept_ = false;
  std::vector<runtime::TraceSample> batch_;
  std::size_t fill_ = 0;
  std::vector<std::string> axis_names_;  // a loop of more than one axis: one per axis
  std::vector<runtime::AxisTraceRecord> axis_batch_;
  std::size_t axis_fill_ = 0;
  // each axis's error over the tracking records received (publisher thread only)
  struct AxisErrors {
    std::int64_t n = 0;
    double sum_sq = 0, max_abs = 0, last = 0;
  };
  std::vector<AxisErrors> axis_errors_;
  std::atomic<std::uint64_t> axis_published_{0}, axis_failed_{0};
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> published_{0}, failed_{0}, cmd_ok_{0}, cmd_bad_{0};
  mutable std::mutex err_mutex_;  // publisher thread vs. readers; never the loop
  std::string last_cmd_error_;
};

}  // namespace pihyst::lcm
