#pragma once
// The non-real-time side of the traces: a publisher thread drains the loop's SPSC
// ring, batches samples into pihyst_lcm::trace_batch_t, publishes them and the loop
// status (pihyst_lcm::loop_status_t) on a live LCM URL and/or into an LCM log file,
// and, when enabled, handles pihyst_lcm::command_t (arm, disarm, trajectory),
// validated field by field. It never blocks the loop: a full ring drops in the loop.
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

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
  bool commands = false;  // subscribe to the command channel
  int batch_size = 100;   // samples per trace message
  double status_period_s = 0.5;
  // Throws ConfigError (config_error.hpp) naming the field ("lcm.*") and the value.
  void validate() const;
};

// Validates a command and turns a "trajectory" command into a spec; returns "" when
// valid, otherwise the reason (naming the field and the value).
std::string validate_command(const pihyst_lcm::command_t& cmd, runtime::TrajectorySpec* out);

// Decodes one command frame; returns "" on success, otherwise why it was refused. The
// declared array length is checked against the frame first: LCM's generated decoder
// allocates n_components doubles before it checks that the frame holds them, so a
// 100-byte frame could otherwise ask for 16 GiB (or a negative size) and kill ffctl.
std::string decode_command(const void* data, std::size_t size, pihyst_lcm::command_t& out);

class TracePublisher {
 public:
  // Opens the live URL and the log file (throws std::runtime_error naming them). The log
  // is written to "<log_file>.tmp" until keep_log(): a run that never starts (the loop
  // refused to start) leaves no log behind and an existing log_file untouched.
  TracePublisher(LcmConfig cfg, runtime::FeedforwardLoop& loop);
  ~TracePublisher();
  TracePublisher(const TracePublisher&) = delete;
  TracePublisher& operator=(const TracePublisher&) = delete;

  void start();
  // The loop is running: the log gets its name (renames "<log_file>.tmp"; throws on failure).
  // Without it the destructor removes the temporary log.
  void keep_log();
  // Once the loop has stopped: drains the ring, publishes the rest and a final status,
  // closes the log file, joins the thread.
  void finish();

  std::uint64_t published() const noexcept { return published_.load(); }
  std::uint64_t publish_failures() const noexcept { return failed_.load(); }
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
  void publish_status(bool final_status);
  void on_command(const pihyst_lcm::command_t& cmd);
  void reject_command(const std::string& why);

  LcmConfig cfg_;
  runtime::FeedforwardLoop& loop_;
  std::unique_ptr<::lcm::LCM> live_, log_;
  std::string log_path_, log_tmp_;  // log_file made absolute, and where it is written until keep_log()
  bool log_kept_ = false;
  std::vector<runtime::TraceSample> batch_;
  std::size_t fill_ = 0;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> published_{0}, failed_{0}, cmd_ok_{0}, cmd_bad_{0};
  mutable std::mutex err_mutex_;  // publisher thread vs. readers; never the loop
  std::string last_cmd_error_;
};

}  // namespace pihyst::lcm
