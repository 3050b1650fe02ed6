#include "qm/common/node.hpp"

#include <cstdio>
#include <exception>

#include "qm/common/clock.hpp"
#include "qm/common/lcm_url.hpp"
#include "qm/common/loop_trace.hpp"

namespace qm {

namespace {
class MonotonicClock final : public Clock {
 public:
  int64_t now_ns() const override { return monotonic_ns(); }
  void sleep_until_ns(int64_t t_ns) const override { sleep_until_monotonic_ns(t_ns); }
};
}  // namespace

const Clock& monotonic_clock() {
  static const MonotonicClock clock;
  return clock;
}

void add_standard_flags(CLI::App& app, StandardFlags& flags) {
  app.add_option("--name", flags.name, "process name in heartbeats")->capture_default_str();
  app.add_option("--rt-priority", flags.rt_priority,
                 "run at SCHED_FIFO priority 1..99 with locked memory (0: normal scheduling)")
      ->check(CLI::Range(0, 99));
  app.add_option("--cpu", flags.cpus, "pin the process to these CPUs (repeat or list; default: not pinned)")
      ->delimiter(',')
      ->check(CLI::NonNegativeNumber);
}

CLI::Option* add_config_option(CLI::App& app, const std::string& flag, std::vector<std::string>& paths,
                               const std::string& what) {
  return app.add_option(flag, paths, what + "; repeat to overlay files, later keys override earlier ones")
      ->take_all()
      ->allow_extra_args(false);
}

int run_node_main(const std::string& process, const StandardFlags& flags,
                  const std::function<int(NodeContext&)>& body) {
  install_stop_signals();
  trace::enable_from_environment(flags.name);
  if (flags.rt_priority > 0) {
    const std::string why = set_realtime_priority(flags.rt_priority);
    if (!why.empty())
      std::fprintf(stderr, "%s: warning: staying at normal priority: %s\n", process.c_str(), why.c_str());
  }
  if (!flags.cpus.empty()) {
    // Before LCM starts its receive thread, which inherits the mask.
    const std::string why = set_cpu_affinity(flags.cpus);
    if (!why.empty()) std::fprintf(stderr, "%s: warning: not pinned: %s\n", process.c_str(), why.c_str());
  }
  try {
    auto lcm = open_lcm(flags.receive_buffer_bytes > 0
                            ? with_receive_buffer(lcm_url_from_environment(), flags.receive_buffer_bytes)
                            : "");
    NodeContext ctx{*lcm, monotonic_clock(), process_stop_flag(), flags.name};
    return body(ctx);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", process.c_str(), e.what());
    return 2;
  }
}

void spin(const NodeContext& ctx, HeartbeatPublisher& heartbeat, int poll_ms) {
  while (!ctx.stop_requested()) {
    handle_lcm_for(ctx.lcm, poll_ms);
    heartbeat.maybe_publish();
  }
}

void DecodingSubscriber::count_bad(const std::string& channel, uint32_t bytes) {
  heartbeat_.increment_counter(counter_);
  if (heartbeat_.counter(counter_) <= 10) {
    std::fprintf(stderr, "%s: dropped a %u-byte message on %s that does not decode as its type%s\n", process_.c_str(),
                 unsigned(bytes), channel.c_str(),
                 heartbeat_.counter(counter_) == 10 ? " (further ones only counted: undecodable_messages)" : "");
  }
}

SeqGate::SeqGate(HeartbeatPublisher& heartbeat, std::string process)
    : heartbeat_(heartbeat), process_(std::move(process)), counter_(heartbeat.add_counter("seq_jumps")) {}

SeqGate::Verdict SeqGate::check(int64_t seq, int64_t last_taken, const char* channel) {
  if (seq <= last_taken) return Verdict::kOld;
  if (last_taken < 0 || seq - last_taken <= kMaxJump) {
    run_ = 0;
    candidate_ = -1;
    return Verdict::kTake;
  }
  // The same seq on another channel of a joined set leaves the run as it is.
  if (seq != candidate_) run_ = seq == candidate_ + 1 ? run_ + 1 : 1;
  candidate_ = seq;
  if (run_ >= kResyncAfter) {
    std::fprintf(stderr, "%s: %s continues at seq %lld, %lld after seq %lld: following it\n", process_.c_str(), channel,
                 (long long)seq, (long long)(seq - last_taken), (long long)last_taken);
    run_ = 0;
    candidate_ = -1;
    return Verdict::kTake;
  }
  heartbeat_.increment_counter(counter_);
  if (heartbeat_.counter(counter_) <= 10) {
    std::fprintf(stderr, "%s: refused %s seq %lld: %lld ahead of seq %lld (at most %lld)%s\n", process_.c_str(),
                 channel, (long long)seq, (long long)(seq - last_taken), (long long)last_taken, (long long)kMaxJump,
                 heartbeat_.counter(counter_) == 10 ? " (further ones only counted: seq_jumps)" : "");
  }
  return Verdict::kJump;
}

}  // namespace qm
