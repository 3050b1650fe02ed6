#pragma once
// What every qm node shares, so that a process is a thin main over a node library class:
//   - NodeContext: the LCM handle, the clock and the stop flag a node is given (a process passes
//     the real LCM URL, the monotonic clock and the signal-driven flag; a test passes memq://,
//     the same clock and a flag of its own);
//   - StandardFlags: --name, --rt-priority, --cpu and the LCM receive buffer, parsed the same way everywhere;
//   - run_node_main: signals, priority, LCM, and "<process>: <error>" with exit code 2;
//   - spin: the event loop of a node that only reacts to messages;
//   - SeqGate: refuses a seq that jumps far ahead of its sender's sequence;
//   - SeqJoiner: holds messages of several channels until all of one seq are in.
#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>
#include <lcm/lcm-cpp.hpp>

#include "qm/common/config.hpp"
#include "qm/common/lcm_decode.hpp"
#include "qm/common/process.hpp"

namespace qm {

// The time a node reads. One implementation today (CLOCK_MONOTONIC); the interface is where a
// node's sense of time comes in, so that nothing reads the system clock behind a test's back.
class Clock {
 public:
  virtual ~Clock() = default;
  virtual int64_t now_ns() const = 0;
  virtual void sleep_until_ns(int64_t t_ns) const = 0;
};

const Clock& monotonic_clock();

struct NodeContext {
  lcm::LCM& lcm;
  const Clock& clock;
  // Set by SIGINT/SIGTERM in a process (process_stop_flag()), by the test in a test.
  std::atomic<bool>& stop;
  std::string name;  // the process name in heartbeats and JOINT_CMD.source

  bool stop_requested() const { return stop.load(std::memory_order_relaxed); }
  void request_stop() const { stop.store(true, std::memory_order_relaxed); }
};

// The flag SIGINT/SIGTERM set (install_stop_signals()).
std::atomic<bool>& process_stop_flag();

struct StandardFlags {
  StandardFlags() = default;
  explicit StandardFlags(std::string default_name) : name(std::move(default_name)) {}

  std::string name;              // heartbeat name; each main sets its own default
  int rt_priority = 0;           // SCHED_FIFO priority 1..99, 0: normal scheduling
  std::vector<int> cpus;         // pin to these CPUs; empty: wherever the kernel schedules
  int receive_buffer_bytes = 0;  // SO_RCVBUF asked of udpm LCM, 0: the system default
};

// Adds --name, --rt-priority and --cpu to `app` (with `flags`' current values as defaults).
void add_standard_flags(CLI::App& app, StandardFlags& flags);

// A config option that may be given several times: later files override earlier keys.
CLI::Option* add_config_option(CLI::App& app, const std::string& flag, std::vector<std::string>& paths,
                               const std::string& what);

// The body of every main after parsing: installs the stop signals, applies --rt-priority (a
// warning when not permitted), opens LCM, calls `body` with the context, and turns any
// exception into "<process>: <what>" on stderr and exit code 2.
int run_node_main(const std::string& process, const StandardFlags& flags, const std::function<int(NodeContext&)>& body);

// Handles LCM until the stop flag is set, publishing heartbeats (for nodes driven by messages).
void spin(const NodeContext& ctx, HeartbeatPublisher& heartbeat, int poll_ms = 20);

// Whether a message's seq continues its sender's sequence: newer than the last one taken, and at
// most kMaxJump ahead of it. Lost packets make small gaps; a bigger jump is no run's sequence (the
// HAL's watchdog ends any run whose controller misses tens of ticks in a row) but a stale, foreign
// or corrupt sender, and taking it would make every real state after it look old (issue 13: one
// ROBOT_STATE at seq + 10^6 froze the whole stack). A sequence that really continues further on
// is followed once kResyncAfter consecutive seqs arrived there. Refusals are counted in the
// heartbeat ("seq_jumps") and named on stderr (the first 10).
class SeqGate {
 public:
  static constexpr int64_t kMaxJump = 1000;  // 1 s at 1 kHz
  static constexpr int kResyncAfter = 3;
  enum class Verdict { kTake, kOld, kJump };

  SeqGate(HeartbeatPublisher& heartbeat, std::string process);
  // `last_taken` is the newest seq the node took (-1: none yet, any seq starts the sequence).
  // The channel only names the refusal.
  Verdict check(int64_t seq, int64_t last_taken, const char* channel);
  bool admits(int64_t seq, int64_t last_taken, const char* channel) {
    return check(seq, last_taken, channel) == Verdict::kTake;
  }
  int64_t refused() const { return heartbeat_.counter(counter_); }

 private:
  HeartbeatPublisher& heartbeat_;
  std::string process_;
  int counter_;
  int64_t candidate_ = -1;  // the newest refused seq, and how many consecutive seqs led to it
  int run_ = 0;
};

// Holds the latest messages of several channels by seq (a ring of kSlots per channel) until all
// required ones of one seq are in; each seq is joined at most once, and nothing at or below the
// last joined seq is taken again (the HAL repeats state 0 until it is answered).
template <typename... Messages>
class SeqJoiner {
 public:
  static constexpr int kSlots = 32;

  SeqJoiner() {
    // Empty slots must not look like seq 0.
    std::apply([](auto&... rings) { (clear_ring(rings), ...); }, rings_);
  }

  // Stores m in its channel's ring; false if its seq was joined already.
  template <std::size_t I, typename M>
  bool offer(const M& m) {
    if (m.seq <= last_joined_) return false;
    std::get<I>(rings_)[slot(m.seq)] = m;
    return true;
  }

  template <std::size_t I>
  bool has(int64_t seq) const {
    return std::get<I>(rings_)[slot(seq)].seq == seq;
  }

  template <std::size_t I>
  const auto& get(int64_t seq) const {
    return std::get<I>(rings_)[slot(seq)];
  }

  // Marks seq joined: it and every older seq are refused from now on.
  void mark_joined(int64_t seq) { last_joined_ = seq; }
  int64_t last_joined() const { return last_joined_; }

 private:
  static std::size_t slot(int64_t seq) { return std::size_t(((seq % kSlots) + kSlots) % kSlots); }
  template <typename Ring>
  static void clear_ring(Ring& ring) {
    for (auto& m : ring) m.seq = -1;
  }

  std::tuple<std::array<Messages, kSlots>...> rings_{};
  int64_t last_joined_ = -1;
};

// Subscriptions that decode here rather than in lcm-gen's typed handler, which prints "error -1
// decoding ..." per bad packet and counts nothing. A packet that does not decode is counted in
// the heartbeat ("undecodable_messages") and named on stderr (the first 10), and never reaches
// the handler. Each message is decoded into one object per subscription, reused.
class DecodingSubscriber {
 public:
  explicit DecodingSubscriber(HeartbeatPublisher& heartbeat, std::string process)
      : heartbeat_(heartbeat), process_(std::move(process)), counter_(heartbeat.add_counter("undecodable_messages")) {}

  template <class Msg, class Node>
  void subscribe(lcm::LCM& lcm, const std::string& channel,
                 void (Node::*handler)(const lcm::ReceiveBuffer*, const std::string&, const Msg*), Node* node) {
    auto s = std::make_unique<Typed<Msg, Node>>(*this, handler, node);
    lcm.subscribe(channel, &Typed<Msg, Node>::on_raw, s.get());
    subscriptions_.push_back(std::move(s));
  }
  int64_t undecodable() const { return heartbeat_.counter(counter_); }

 private:
  struct Base {
    virtual ~Base() = default;
  };
  template <class Msg, class Node>
  struct Typed : Base {
    Typed(DecodingSubscriber& owner, void (Node::*handler)(const lcm::ReceiveBuffer*, const std::string&, const Msg*),
          Node* node)
        : owner(owner), handler(handler), node(node) {}
    void on_raw(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
      if (!try_decode(msg, rbuf->data, int(rbuf->data_size))) {
        owner.count_bad(channel, rbuf->data_size);
        return;
      }
      (node->*handler)(rbuf, channel, &msg);
    }
    DecodingSubscriber& owner;
    void (Node::*handler)(const lcm::ReceiveBuffer*, const std::string&, const Msg*);
    Node* node;
    Msg msg;
  };
  void count_bad(const std::string& channel, uint32_t bytes);

  HeartbeatPublisher& heartbeat_;
  std::string process_;
  int counter_;
  std::vector<std::unique_ptr<Base>> subscriptions_;
};

}  // namespace qm
