#include "qm/gait/operator_command.hpp"

#include <cmath>

#include <gtest/gtest.h>

namespace qm::gait {
namespace {

qm::operator_command_t valid() {
  qm::operator_command_t m{};
  m.utime = 1000;
  m.ee_target_orientation_wxyz[0] = 1;
  m.base_target_position[2] = 0.37;
  m.gait = qm::operator_command_t::GAIT_TROT;
  m.gait_period = 0.5;
  m.gait_duty = 0.6;
  return m;
}

TEST(OperatorCommand, ConvertsAValidCommand) {
  qm::operator_command_t m = valid();
  m.base_velocity[0] = 0.3;
  m.yaw_rate = 0.2;
  OperatorCommand c;
  const CommandCheck check = from_message(m, c);
  EXPECT_EQ(check.refused, nullptr);
  EXPECT_EQ(check.clamped, nullptr);
  EXPECT_EQ(c.gait, GaitType::kTrot);
  EXPECT_EQ(c.trunk.velocity.x(), 0.3);
  EXPECT_EQ(c.trunk.utime, 1000);
}

TEST(OperatorCommand, RefusesWithANamedReason) {
  struct Case {
    void (*spoil)(qm::operator_command_t&);
    const char* reason;
  };
  const Case cases[] = {
      {[](qm::operator_command_t& m) { m.base_velocity[0] = NAN; }, "not finite"},
      {[](qm::operator_command_t& m) { m.ee_target_orientation_wxyz[0] = 0; }, "quaternion"},
      {[](qm::operator_command_t& m) { m.gait = 77; }, "unknown gait"},
      {[](qm::operator_command_t& m) { m.ee_frame = 5; }, "frame"},
      {[](qm::operator_command_t& m) { m.gait_period = 0; }, "period"},
      {[](qm::operator_command_t& m) { m.gait_duty = 0.5; }, "duty"},
      {[](qm::operator_command_t& m) { m.base_target_position[2] = 1e6; }, "height"},
  };
  for (const Case& k : cases) {
    qm::operator_command_t m = valid();
    k.spoil(m);
    OperatorCommand c;
    const CommandCheck check = from_message(m, c);
    ASSERT_NE(check.refused, nullptr) << k.reason;
    EXPECT_NE(std::string(check.refused).find(k.reason), std::string::npos) << check.refused;
  }
}

TEST(OperatorCommand, ClampsVelocities) {
  qm::operator_command_t m = valid();
  m.base_velocity[1] = -5;
  m.yaw_rate = 9;
  OperatorCommand c;
  const CommandCheck check = from_message(m, c);
  EXPECT_EQ(check.refused, nullptr);
  ASSERT_NE(check.clamped, nullptr);
  EXPECT_EQ(c.trunk.velocity.y(), -kLimits.max_lateral);
  EXPECT_EQ(c.trunk.yaw_rate, kLimits.max_yaw_rate);
}

TEST(OperatorCommand, EndEffectorCarriedByTheTrunkReference) {
  OperatorCommand c;
  c.ee_in_trunk_reference = true;
  c.ee_position = Eigen::Vector3d(0.3, 0, 0.5);
  TrunkReference r;
  r.position = Eigen::Vector3d(1, 0, 0.37);
  r.rpy.z() = M_PI / 2;
  r.velocity = Eigen::Vector3d(0, 0.3, 0);
  r.rpy_rate.z() = 0.5;
  const WorldTarget t = end_effector_target(c, r);
  EXPECT_NEAR((t.position - Eigen::Vector3d(1, 0.3, 0.87)).norm(), 0, 1e-12);
  // w x r: 0.5 z x (0, 0.3, 0.5) = (-0.15, 0, 0), plus the trunk's 0.3 along y.
  EXPECT_NEAR((t.velocity.head<3>() - Eigen::Vector3d(-0.15, 0.3, 0)).norm(), 0, 1e-12);
  c.ee_in_trunk_reference = false;
  EXPECT_EQ(end_effector_target(c, r).position, c.ee_position);
}

TEST(CommandQueue, AppliesEachAtItsUtimeInOrder) {
  CommandQueue q;
  OperatorCommand a, b;
  a.utime = 2000;
  b.utime = 1000;
  q.push(a);
  q.push(b);
  std::vector<int64_t> applied;
  q.pop_due(999, [&](const OperatorCommand& c) { applied.push_back(c.utime); });
  EXPECT_TRUE(applied.empty());
  q.pop_due(2000, [&](const OperatorCommand& c) { applied.push_back(c.utime); });
  EXPECT_EQ(applied, (std::vector<int64_t>{1000, 2000}));
  for (int i = 0; i < CommandQueue::kCapacity; ++i) EXPECT_TRUE(q.push(a));
  EXPECT_FALSE(q.push(a));
  EXPECT_EQ(q.size(), CommandQueue::kCapacity);
}

}  // namespace
}  // namespace qm::gait
