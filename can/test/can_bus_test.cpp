// The CanBus implementations that run on any machine: the userspace pair, and the clear error of
// SocketCAN where the kernel has none (the vcan tests in tests/vcan/ exercise SocketCAN itself).
#include <gtest/gtest.h>

#include "qm/common/clock.hpp"
#include "qm/can/can_bus.hpp"

using namespace qm::can;

TEST(UserspaceBus, FramesPassInOrderWithTimestamps) {
  auto [a, b] = make_userspace_pair("test0");
  Frame f;
  EXPECT_EQ(b->receive(f), IoStatus::kEmpty);
  for (int i = 0; i < 100; ++i) {
    Frame s;
    s.id = 0x100 + i;
    s.len = 2;
    s.data[0] = uint8_t(i);
    ASSERT_EQ(a->send(s), IoStatus::kOk);
  }
  ASSERT_EQ(wait_readable({b.get()}, qm::monotonic_ns() + 1000000000), 1);
  for (int i = 0; i < 100; ++i) {
    ASSERT_EQ(b->receive(f), IoStatus::kOk);
    EXPECT_EQ(f.id, 0x100u + i);
    EXPECT_EQ(f.data[0], i);
    EXPECT_GT(f.timestamp_ns, 0);
  }
  EXPECT_EQ(b->receive(f), IoStatus::kEmpty);
}

TEST(UserspaceBus, PeerGoneIsDown) {
  auto [a, b] = make_userspace_pair("test1");
  a.reset();
  Frame f;
  EXPECT_EQ(b->receive(f), IoStatus::kDown);
  EXPECT_EQ(b->send(f), IoStatus::kDown);
  EXPECT_FALSE(b->last_error().empty());
}

TEST(UserspaceBus, WaitTimesOut) {
  auto [a, b] = make_userspace_pair("test2");
  int64_t t0 = qm::monotonic_ns();
  EXPECT_EQ(wait_readable({b.get()}, t0 + 20000000), 0);
  EXPECT_GE(qm::monotonic_ns() - t0, 19000000);
}

TEST(SocketCan, OpeningNamesTheProblem) {
  std::string why;
  bool available = socketcan_available(&why);
  try {
    open_socketcan("qmnosuchcan0");
    FAIL() << "opened an interface that does not exist";
  } catch (const CanError& e) {
    std::string what = e.what();
    EXPECT_NE(what.find("qmnosuchcan0"), std::string::npos) << what;
    if (!available) {
      EXPECT_NE(what.find("no SocketCAN"), std::string::npos) << what;
    } else {
      EXPECT_NE(what.find("no CAN interface"), std::string::npos) << what;
    }
  }
}
