#include "pihyst/runtime/ffctl.hpp"

#include <chrono>
#include <utility>

namespace pihyst::runtime {

FfctlRunner::FfctlRunner(FfctlConfig cfg) : cfg_(std::move(cfg)) {
  if (cfg_.backend == "can") driver_ = std::make_unique<CanDriver>(cfg_.can);
  else driver_ = std::make_unique<SimPlant>(cfg_.sim);
  comp_ = make_compensator(cfg_.model, cfg_.method, cfg_.allow_ill_conditioned, cfg_.model_path,
                           1.0 / cfg_.loop.rate_hz);
  loop_ = std::make_unique<FeedforwardLoop>(cfg_.loop, *driver_, *comp_, Trajectory(cfg_.trajectory));
  if (cfg_.lcm.enabled && (!cfg_.lcm.url.empty() || !cfg_.lcm.log_file.empty()))
    pub_ = std::make_unique<TracePublisher>(cfg_.lcm, *loop_);
}

FfctlRunner::~FfctlRunner() {
  if (!finished_) {
    try {
      request_stop();
      (void)finish();
    } catch (...) {
    }
  }
}

void FfctlRunner::start() {
  if (pub_) pub_->start();
  else drain_ = std::thread([this] { discard_traces(); });
  loop_->start();             // throws when it cannot (e.g. SCHED_FIFO refused): no log is left
  if (pub_) pub_->keep_log();
}

void FfctlRunner::discard_traces() {
  TraceSample buf[256];
  while (!drain_stop_.load(std::memory_order_acquire)) {
    if (loop_->traces().pop(buf, 256) == 0) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  while (loop_->traces().pop(buf, 256) > 0) {
  }
}

void FfctlRunner::request_stop() noexcept { loop_->request_stop(); }

void FfctlRunner::request_stop_now() noexcept { loop_->request_stop_now(); }

bool FfctlRunner::finished() const noexcept { return loop_->finished(); }

bool FfctlRunner::change_trajectory(const TrajectorySpec& spec) { return loop_->submit_trajectory(Trajectory(spec)); }

FfctlSummary FfctlRunner::finish() {
  loop_->wait();
  if (pub_) pub_->finish();
  if (drain_.joinable()) {
    drain_stop_.store(true);
    drain_.join();
  }
  finished_ = true;
  const LoopStats st = loop_->stats();
  FfctlSummary s;
  s.samples = st.samples;
  s.tracking_samples = st.tracking_samples;
  s.overruns = st.overruns;
  s.skipped_periods = st.skipped_periods;
  s.rmse_um = st.rmse_um;
  s.max_error_um = st.max_error_um;
  s.latency_p50_us = loop_->latency().percentile_us(0.5);
  s.latency_p99_us = loop_->latency().percentile_us(0.99);
  s.latency_p999_us = loop_->latency().percentile_us(0.999);
  s.latency_max_us = loop_->latency().max_us();
  s.compute_p50_us = loop_->compute_time().percentile_us(0.5);
  s.compute_p99_us = loop_->compute_time().percentile_us(0.99);
  s.compute_max_us = loop_->compute_time().max_us();
  s.trace_published = pub_ ? pub_->published() : 0;
  s.trace_dropped = st.trace_dropped + (pub_ ? pub_->publish_failures() : 0);
  s.faults = st.faults;
  for (std::size_t i = 0; i < st.fault_events.size() && i < st.faults; ++i) s.fault_events.push_back(st.fault_events[i]);
  s.slew_limited = st.slew_limited;
  s.clamped = st.clamped;
  s.weights_held = st.weights_held;
  s.commands_accepted = pub_ ? pub_->commands_accepted() : 0;
  s.commands_rejected = pub_ ? pub_->commands_rejected() : 0;
  s.final_state = loop_state_name(st.final_state);
  s.stop_end = stop_end_name(st.stop_end);
  s.stop_s = static_cast<double>(st.stop_samples) * loop_->period_s();
  s.period_s = loop_->period_s();
  s.method = method_name(cfg_.method);
  s.preview = comp_->preview_status();
  if (const auto* can = dynamic_cast<const CanDriver*>(driver_.get())) {
    const CanCounters& c = can->counters();
    s.driver_fault = can_fault_name(can->fault());
    s.driver_counters = {{"frames_rx", c.frames_rx},
                         {"samples_accepted", c.samples_accepted},
                         {"samples_used", c.samples_used},
                         {"superseded", c.superseded},
                         {"bursts", c.bursts},
                         {"seq_gaps", c.seq_gaps},
                         {"samples_lost", c.samples_lost},
                         {"duplicates", c.duplicates},
                         {"stale", c.stale},
                         {"malformed", c.malformed},
                         {"heartbeats", c.heartbeats},
                         {"fault_frames", c.fault_frames},
                         {"error_frames", c.error_frames},
                         {"no_data_reads", c.no_data_reads},
                         {"readback_mismatches", c.readback_mismatches},
                         {"lagging_samples", c.lagging_samples},
                         {"setpoints_sent", c.setpoints_sent},
                         {"tx_eagain", c.tx_eagain},
                         {"disable_retries", c.disable_retries},
                         {"nonfinite_commands", c.nonfinite_commands},
                         {"tx_errors", c.tx_errors}};
  }
  return s;
}

}  // namespace pihyst::runtime
