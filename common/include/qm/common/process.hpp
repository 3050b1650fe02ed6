#pragma once
// What every qm process shares: clean stop on SIGINT/SIGTERM, and a heartbeat on HEARTBEAT.
#include <atomic>
#include <memory>
#include <cstdint>
#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>
#include <qm/heartbeat_t.hpp>

#include "qm/common/window_stats.hpp"

namespace qm {

// Installs handlers for SIGINT and SIGTERM that only set a flag; loops poll stop_requested().
void install_stop_signals();
bool stop_requested();
void request_stop();
// The flag behind stop_requested(), for the nodes' contexts (qm/common/node.hpp).
std::atomic<bool>& process_stop_flag();

// Locks memory and switches the calling process to SCHED_FIFO at `priority` (1..99), as a 1 kHz
// loop on a real robot runs. Returns an empty string on success, else why not (e.g. no
// CAP_SYS_NICE); callers warn and go on at normal priority.
std::string set_realtime_priority(int priority);

// Pins the calling process (and the threads it starts later, e.g. LCM's receive thread) to
// these CPUs. Returns "" on success, else why not. On a 2-core machine a wake-up across cores
// costs several times one on the same core (docs/performance.md).
std::string set_cpu_affinity(const std::vector<int>& cpus);

// Opens LCM on LCM_DEFAULT_URL (or the given URL) and throws with the URL on failure.
std::unique_ptr<lcm::LCM> open_lcm(const std::string& url = "");

// Waits up to timeout_ms for one LCM message and dispatches it. Returns true if one arrived.
bool handle_lcm_for(lcm::LCM& lcm, int timeout_ms);
// Waits until the CLOCK_MONOTONIC time deadline_ns (nanosecond resolution, unlike LCM's
// millisecond timeouts) for one message and dispatches it. A past deadline polls once.
bool handle_lcm_until_ns(lcm::LCM& lcm, int64_t deadline_ns);

class HeartbeatPublisher {
 public:
  HeartbeatPublisher(lcm::LCM& lcm, std::string process_name, int64_t period_ms = 100);

  void set_state(int8_t state, const std::string& status);
  int8_t state() const { return msg_.state; }

  void add_tick() { ++msg_.ticks; }
  void add_overrun() { ++msg_.overruns; }
  void add_timeout() { ++msg_.timeouts; }
  int64_t ticks() const { return msg_.ticks; }
  int64_t overruns() const { return msg_.overruns; }
  int64_t timeouts() const { return msg_.timeouts; }
  void record_loop_time_us(double us) { loop_.add(us); }
  void record_latency_us(double us) { latency_.add(us); }

  // Registers a named counter once at start; returns its index for set/add.
  int add_counter(const std::string& name);
  void set_counter(int index, int64_t value) { msg_.counter_value[index] = value; }
  void increment_counter(int index, int64_t by = 1) { msg_.counter_value[index] += by; }
  int64_t counter(int index) const { return msg_.counter_value[index]; }
  // The counter registered as `name`; -1 if there is none (for tests and summaries).
  int64_t counter(const std::string& name) const;

  // Publishes when the period has elapsed on the wall clock. Cheap: call it every tick and in
  // every wait loop, so a process blocked on its inputs still shows it is alive.
  void maybe_publish();
  void publish_now();
  // True when the next maybe_publish() will publish: refresh counters that are costly to gather
  // only then, not on every tick.
  bool due() const;

 private:
  lcm::LCM& lcm_;
  qm::heartbeat_t msg_;
  int64_t period_ns_;
  int64_t last_publish_ns_ = 0;
  WindowStats loop_{2048};
  WindowStats latency_{2048};
};

}  // namespace qm
