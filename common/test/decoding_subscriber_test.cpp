#include <gtest/gtest.h>
#include <qm/heartbeat_t.hpp>

#include "qm/common/node.hpp"
#include "qm/testing/memq_bus.hpp"

namespace qm {
namespace {

struct Receiver {
  int calls = 0;
  std::string last_process;
  void on_heartbeat(const lcm::ReceiveBuffer*, const std::string&, const qm::heartbeat_t* m) {
    ++calls;
    last_process = m->process;
  }
};

// Garbage on a channel is counted and never handed on; a message that decodes is, each time
// (the decode object is reused, so a second message must not see the first's fields).
TEST(DecodingSubscriber, CountsWhatDoesNotDecodeAndHandsOnTheRest) {
  testing::MemqBus bus("test");
  HeartbeatPublisher heartbeat(bus.lcm(), "decoder");
  DecodingSubscriber subscriber(heartbeat, "decoder");
  Receiver r;
  subscriber.subscribe(bus.lcm(), "SOME_HEARTBEAT", &Receiver::on_heartbeat, &r);

  const unsigned char garbage[] = {0xde, 0xad, 0xbe, 0xef, 1, 2, 3};
  bus.lcm().publish("SOME_HEARTBEAT", garbage, sizeof(garbage));
  bus.drain();
  EXPECT_EQ(r.calls, 0);
  EXPECT_EQ(subscriber.undecodable(), 1);
  EXPECT_EQ(heartbeat.counter("undecodable_messages"), 1);

  qm::heartbeat_t m{};
  m.process = "first";
  bus.publish("SOME_HEARTBEAT", m);
  m.process = "second";
  bus.publish("SOME_HEARTBEAT", m);
  bus.drain();
  EXPECT_EQ(r.calls, 2);
  EXPECT_EQ(r.last_process, "second");
  EXPECT_EQ(subscriber.undecodable(), 1);
}

}  // namespace
}  // namespace qm
