#include "qm/common/process.hpp"

#include <csignal>
#include <stdexcept>
#include <algorithm>
#include <cerrno>
#include <cstring>
#include <sched.h>
#include <sys/mman.h>
#include <poll.h>
#include <unistd.h>

#include "qm/common/channels.hpp"
#include "qm/common/clock.hpp"

namespace qm {

namespace {
std::atomic<bool> g_stop{false};
extern "C" void on_stop_signal(int) {
  g_stop.store(true);
}
}  // namespace

void install_stop_signals() {
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

bool stop_requested() {
  return g_stop.load(std::memory_order_relaxed);
}
void request_stop() {
  g_stop.store(true);
}
std::atomic<bool>& process_stop_flag() {
  return g_stop;
}

std::string set_realtime_priority(int priority) {
  if (priority < 1 || priority > 99) return "realtime priority must be in 1..99";
  if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) return std::string("mlockall: ") + std::strerror(errno);
  sched_param p{};
  p.sched_priority = priority;
  if (sched_setscheduler(0, SCHED_FIFO, &p) != 0) {
    return std::string("sched_setscheduler(SCHED_FIFO): ") + std::strerror(errno);
  }
  return "";
}

std::string set_cpu_affinity(const std::vector<int>& cpus) {
  if (cpus.empty()) return "";
  cpu_set_t set;
  CPU_ZERO(&set);
  const long online = sysconf(_SC_NPROCESSORS_ONLN);
  for (int c : cpus) {
    if (c < 0 || c >= online)
      return "CPU " + std::to_string(c) + " does not exist (" + std::to_string(online) + " online)";
    CPU_SET(c, &set);
  }
  if (sched_setaffinity(0, sizeof set, &set) != 0) return std::string("sched_setaffinity: ") + std::strerror(errno);
  return "";
}

std::unique_ptr<lcm::LCM> open_lcm(const std::string& url) {
  auto lcm = std::make_unique<lcm::LCM>(url);
  if (!lcm->good()) {
    const char* env = getenv("LCM_DEFAULT_URL");
    std::string shown = !url.empty() ? url : (env ? env : "<LCM default>");
    throw std::runtime_error("cannot open LCM at " + shown);
  }
  return lcm;
}

bool handle_lcm_for(lcm::LCM& lcm, int timeout_ms) {
  return lcm.handleTimeout(timeout_ms) > 0;
}

bool handle_lcm_until_ns(lcm::LCM& lcm, int64_t deadline_ns) {
  int64_t left = std::max<int64_t>(0, deadline_ns - monotonic_ns());
  pollfd fd{lcm.getFileno(), POLLIN, 0};
  timespec ts{time_t(left / 1000000000), long(left % 1000000000)};
  if (ppoll(&fd, 1, &ts, nullptr) > 0 && (fd.revents & POLLIN)) return lcm.handle() == 0;
  return false;
}

HeartbeatPublisher::HeartbeatPublisher(lcm::LCM& lcm, std::string process_name, int64_t period_ms)
    : lcm_(lcm), period_ns_(period_ms * 1000000) {
  msg_.process = std::move(process_name);
  msg_.pid = getpid();
  msg_.state = qm::heartbeat_t::STATE_STARTING;
  msg_.status = "starting";
  msg_.ticks = msg_.overruns = msg_.timeouts = 0;
  msg_.num_counters = 0;
  msg_.loop_time_p50_us = msg_.loop_time_p99_us = msg_.loop_time_max_us = 0;
  msg_.latency_p50_us = msg_.latency_p99_us = msg_.latency_max_us = 0;
}

void HeartbeatPublisher::set_state(int8_t state, const std::string& status) {
  bool changed = state != msg_.state || status != msg_.status;
  msg_.state = state;
  msg_.status = status;
  if (changed) publish_now();
}

int HeartbeatPublisher::add_counter(const std::string& name) {
  msg_.counter_name.push_back(name);
  msg_.counter_value.push_back(0);
  msg_.num_counters = int32_t(msg_.counter_name.size());
  return msg_.num_counters - 1;
}

int64_t HeartbeatPublisher::counter(const std::string& name) const {
  for (std::size_t i = 0; i < msg_.counter_name.size(); ++i) {
    if (msg_.counter_name[i] == name) return msg_.counter_value[i];
  }
  return -1;
}

bool HeartbeatPublisher::due() const {
  return monotonic_ns() - last_publish_ns_ >= period_ns_;
}

void HeartbeatPublisher::maybe_publish() {
  if (due()) publish_now();
}

void HeartbeatPublisher::publish_now() {
  Percentiles loop = loop_.summarize();
  Percentiles lat = latency_.summarize();
  msg_.loop_time_p50_us = loop.p50;
  msg_.loop_time_p99_us = loop.p99;
  msg_.loop_time_max_us = loop.max;
  msg_.latency_p50_us = lat.p50;
  msg_.latency_p99_us = lat.p99;
  msg_.latency_max_us = lat.max;
  loop_.clear();
  latency_.clear();
  msg_.utime = wall_clock_us();
  lcm_.publish(channel::kHeartbeat, &msg_);
  last_publish_ns_ = monotonic_ns();
}

}  // namespace qm
