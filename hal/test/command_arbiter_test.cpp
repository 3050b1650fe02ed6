#include "qm/hal/command_arbiter.hpp"

#include <cmath>
#include <gtest/gtest.h>

namespace qm::hal {
namespace {

JointCommand torque_command(double tau) {
  JointCommand c;
  c.mode = CommandMode::kTorque;
  c.tau_ff.fill(tau);
  return c;
}

TEST(CommandArbiter, DampsUntilTheFirstCommand) {
  CommandArbiter a(20);
  auto s = a.select(0);
  EXPECT_EQ(s.state, HalState::kDamping);
  EXPECT_EQ(s.command->mode, CommandMode::kDamping);
  EXPECT_FALSE(s.tripped_now);
}

TEST(CommandArbiter, AppliesTheLatestAnswer) {
  CommandArbiter a(20);
  EXPECT_EQ(a.offer(0, torque_command(1.0), 0), CommandArbiter::Offer::kAccepted);
  EXPECT_TRUE(a.answered(0));
  EXPECT_EQ(a.offer(1, torque_command(2.0), 1), CommandArbiter::Offer::kAccepted);
  auto s = a.select(1);
  EXPECT_EQ(s.state, HalState::kRunning);
  EXPECT_EQ(s.command->tau_ff[0], 2.0);
}

TEST(CommandArbiter, RejectsDuplicatesFutureAndNonFiniteCommands) {
  CommandArbiter a(20);
  ASSERT_EQ(a.offer(5, torque_command(1.0), 5), CommandArbiter::Offer::kAccepted);
  EXPECT_EQ(a.offer(5, torque_command(9.0), 5), CommandArbiter::Offer::kDuplicate);
  EXPECT_EQ(a.offer(4, torque_command(9.0), 5), CommandArbiter::Offer::kDuplicate);
  EXPECT_EQ(a.offer(7, torque_command(9.0), 6), CommandArbiter::Offer::kFromTheFuture);
  EXPECT_EQ(a.offer(6, torque_command(std::nan("")), 6), CommandArbiter::Offer::kNotFinite);
  // The last valid command still holds.
  EXPECT_EQ(a.select(6).command->tau_ff[0], 1.0);
}

// Before the first command, a negative seq passed every check and was stored at recent_[seq % 8],
// a negative index: it overwrote the arbiter's own fields.
TEST(CommandArbiter, RefusesANegativeSeqBeforeAndAfterTheFirstCommand) {
  CommandArbiter a(20);
  EXPECT_EQ(a.offer(-5, torque_command(1.0), 0), CommandArbiter::Offer::kNegativeSeq);
  EXPECT_FALSE(a.have_command());
  EXPECT_EQ(a.last_seq(), -1);
  EXPECT_EQ(a.offer(0, torque_command(2.0), 0), CommandArbiter::Offer::kAccepted);
  EXPECT_EQ(a.offer(-1, torque_command(3.0), 0), CommandArbiter::Offer::kNegativeSeq);
  EXPECT_EQ(a.select(0).command->tau_ff[0], 2.0);
}

TEST(CommandArbiter, WatchdogTripsOnceAfterTheStaleLimitAndLatches) {
  CommandArbiter a(3);
  ASSERT_EQ(a.offer(10, torque_command(1.0), 10), CommandArbiter::Offer::kAccepted);
  EXPECT_EQ(a.select(13).state, HalState::kRunning);  // 3 ticks old: still fresh
  auto s = a.select(14);                              // 4 ticks old: stale
  EXPECT_TRUE(s.tripped_now);
  EXPECT_EQ(s.state, HalState::kDamping);
  EXPECT_EQ(s.command->mode, CommandMode::kDamping);
  // A fresh command does not silently re-arm the robot.
  ASSERT_EQ(a.offer(15, torque_command(1.0), 15), CommandArbiter::Offer::kAccepted);
  auto later = a.select(15);
  EXPECT_EQ(later.state, HalState::kDamping);
  EXPECT_FALSE(later.tripped_now);
  EXPECT_TRUE(a.watchdog_tripped());
}

TEST(CommandArbiter, ControllerCanAskForDampingOrOff) {
  CommandArbiter a(20);
  JointCommand c;
  c.mode = CommandMode::kDamping;
  a.offer(0, c, 0);
  EXPECT_EQ(a.select(0).state, HalState::kDamping);
  c.mode = CommandMode::kOff;
  a.offer(1, c, 1);
  EXPECT_EQ(a.select(1).state, HalState::kOff);
  EXPECT_FALSE(a.watchdog_tripped());
}

}  // namespace
}  // namespace qm::hal
