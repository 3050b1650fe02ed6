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

// One packet far ahead (a stale, foreign or corrupt sender) is refused and counted; the real
// sequence goes on being taken; a sequence that really continues far ahead is followed after
// kResyncAfter consecutive seqs (the same seq on several channels counts once).
TEST(SeqGate, RefusesAJumpAndFollowsASequenceThatContinuesThere) {
  testing::MemqBus bus("test");
  HeartbeatPublisher heartbeat(bus.lcm(), "gate");
  SeqGate gate(heartbeat, "gate");
  using V = SeqGate::Verdict;
  EXPECT_EQ(gate.check(7, -1, "X"), V::kTake);  // nothing taken yet: any seq starts
  EXPECT_EQ(gate.check(10, 9, "X"), V::kTake);
  EXPECT_EQ(gate.check(9, 9, "X"), V::kOld);
  EXPECT_EQ(gate.check(9 + SeqGate::kMaxJump, 9, "X"), V::kTake);  // lost packets, however many
  EXPECT_EQ(gate.check(1'000'010, 10, "X"), V::kJump);
  EXPECT_EQ(gate.check(11, 10, "X"), V::kTake);
  EXPECT_EQ(gate.refused(), 1);
  EXPECT_EQ(heartbeat.counter("seq_jumps"), 1);
  // A sender whose sequence goes on at 5000: 5000, 5000 (another channel), 5001, then 5002 taken.
  EXPECT_EQ(gate.check(5000, 11, "X"), V::kJump);
  EXPECT_EQ(gate.check(5000, 11, "Y"), V::kJump);
  EXPECT_EQ(gate.check(5001, 11, "X"), V::kJump);
  EXPECT_EQ(gate.check(5002, 11, "X"), V::kTake);
  EXPECT_EQ(gate.refused(), 4);
  // Isolated far packets never add up to a run.
  for (int64_t seq : {900'000, 800'000, 900'000, 700'000}) EXPECT_EQ(gate.check(seq, 5002, "X"), V::kJump);
}

}  // namespace
}  // namespace qm
