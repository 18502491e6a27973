// Test helper: subscribes to pihyst traces and status on an LCM URL, writes READY_FILE
// once subscribed, and when the final status arrives (or after TIMEOUT_S) writes one
// JSON object to OUT_FILE: batches, samples, contiguous, final status counters.
//   lcm_trace_listener URL READY_FILE OUT_FILE [TIMEOUT_S]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>

#include <lcm/lcm-cpp.hpp>
#include <pihyst_lcm/loop_status_t.hpp>
#include <pihyst_lcm/trace_batch_t.hpp>

namespace {
struct State {
  long long batches = 0, samples = 0, expected = 0;
  bool contiguous = true, final_seen = false;
  long long final_samples = -1, final_published = -1, final_dropped = -1;
};
}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: %s URL READY_FILE OUT_FILE [TIMEOUT_S]\n", argv[0]);
    return 2;
  }
  const double timeout_s = argc > 4 ? std::atof(argv[4]) : 30.0;
  lcm::LCM lc(argv[1]);
  if (!lc.good()) {
    std::fprintf(stderr, "lcm_trace_listener: cannot open %s\n", argv[1]);
    return 1;
  }
  State st;
  lc.subscribeFunction<pihyst_lcm::trace_batch_t, State*>(
      "PIHYST_TRACE",
      [](const lcm::ReceiveBuffer*, const std::string&, const pihyst_lcm::trace_batch_t* m, State* s) {
        if (s->batches > 0 && m->first_sample != s->expected) s->contiguous = false;
        s->expected = m->first_sample + m->n;
        ++s->batches;
        s->samples += m->n;
      },
      &st);
  lc.subscribeFunction<pihyst_lcm::loop_status_t, State*>(
      "PIHYST_STATUS",
      [](const lcm::ReceiveBuffer*, const std::string&, const pihyst_lcm::loop_status_t* m, State* s) {
        if (m->final) {
          s->final_seen = true;
          s->final_samples = m->samples;
          s->final_published = m->trace_published;
          s->final_dropped = m->trace_dropped;
        }
      },
      &st);
  { std::ofstream(argv[2]) << "ready\n"; }
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (!st.final_seen && std::chrono::steady_clock::now() < end) lc.handleTimeout(50);
  // anything still in flight after the final status
  while (lc.handleTimeout(100) > 0) {
  }
  std::ofstream out(argv[3]);
  out << "{\"batches\": " << st.batches << ", \"samples\": " << st.samples
      << ", \"contiguous\": " << (st.contiguous ? "true" : "false") << ", \"final_seen\": " << (st.final_seen ? "true" : "false")
      << ", \"final_samples\": " << st.final_samples << ", \"final_published\": " << st.final_published
      << ", \"final_dropped\": " << st.final_dropped << "}\n";
  return st.final_seen ? 0 : 1;
}
