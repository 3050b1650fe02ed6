#pragma once
// In-process LCM for node tests (in the manner of Drake's in-process LCM): a memq:// bus, a stop
// flag and a NodeContext over them, and a recorder of what a channel carried. Everything runs on
// the test's thread: publish, then drain() delivers every queued message (and whatever the
// handlers publish in turn) to every subscriber, the node's and the test's.
#include <atomic>
#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "qm/common/node.hpp"

namespace qm::testing {

class MemqBus {
 public:
  explicit MemqBus(std::string name = "test")
      : lcm_("memq://"), ctx_{lcm_, monotonic_clock(), stop_, std::move(name)} {}

  lcm::LCM& lcm() { return lcm_; }
  NodeContext& context() { return ctx_; }
  NodeContext context_named(const std::string& name) { return NodeContext{lcm_, monotonic_clock(), stop_, name}; }
  std::atomic<bool>& stop() { return stop_; }

  template <typename Message>
  void publish(const std::string& channel, const Message& m) {
    lcm_.publish(channel, &m);
  }

  // Dispatches queued messages until none is left (bounded: a handler loop cannot hang a test).
  int drain(int max_messages = 100000) {
    int n = 0;
    while (n < max_messages && lcm_.handleTimeout(0) > 0) ++n;
    return n;
  }

 private:
  lcm::LCM lcm_;
  std::atomic<bool> stop_{false};
  NodeContext ctx_;
};

// Keeps every message of one channel, in arrival order.
template <typename Message>
class Recorder {
 public:
  Recorder(lcm::LCM& lcm, const std::string& channel) { lcm.subscribe(channel, &Recorder::on, this); }
  const std::vector<Message>& messages() const { return messages_; }
  std::size_t size() const { return messages_.size(); }
  const Message& last() const { return messages_.back(); }
  void clear() { messages_.clear(); }

 private:
  void on(const lcm::ReceiveBuffer*, const std::string&, const Message* m) { messages_.push_back(*m); }
  std::vector<Message> messages_;
};

}  // namespace qm::testing
