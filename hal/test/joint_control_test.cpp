#include "qm/hal/joint_control.hpp"

#include <cmath>
#include <gtest/gtest.h>

namespace qm::hal {
namespace {

JointArray filled(double v) {
  JointArray a;
  a.fill(v);
  return a;
}

TEST(JointControl, TorqueModeIsFeedForwardPlusPd) {
  JointCommand c;
  c.mode = CommandMode::kTorque;
  c.tau_ff = filled(1.0);
  c.q_des = filled(0.5);
  c.qd_des = filled(0.1);
  c.kp = filled(10.0);
  c.kd = filled(2.0);
  TorqueResult r = compute_joint_torques(c, filled(0.4), filled(0.3), filled(100.0), filled(0.0));
  for (double t : r.tau) EXPECT_NEAR(t, 1.0 + 10.0 * 0.1 + 2.0 * (0.1 - 0.3), 1e-12);
  EXPECT_EQ(r.clamped_mask, 0u);
}

TEST(JointControl, ClampsToTheEffortLimitAndReportsWhichJoint) {
  JointCommand c;
  c.mode = CommandMode::kTorque;
  c.tau_ff = filled(0.0);
  c.tau_ff[3] = 50.0;
  c.tau_ff[17] = -50.0;
  TorqueResult r = compute_joint_torques(c, filled(0), filled(0), filled(20.0), filled(0));
  EXPECT_DOUBLE_EQ(r.tau[3], 20.0);
  EXPECT_DOUBLE_EQ(r.tau[17], -20.0);
  EXPECT_EQ(r.clamped_mask, (1u << 3) | (1u << 17));
}

TEST(JointControl, DampingUsesTheDefaultGainWhereTheCommandHasNone) {
  JointCommand c;
  c.mode = CommandMode::kDamping;
  c.kd = filled(0.0);
  c.kd[0] = 5.0;
  c.tau_ff = filled(99.0);  // ignored in damping
  TorqueResult r = compute_joint_torques(c, filled(0), filled(2.0), filled(100), filled(1.5));
  EXPECT_DOUBLE_EQ(r.tau[0], -10.0);
  EXPECT_DOUBLE_EQ(r.tau[1], -3.0);
}

TEST(JointControl, OffIsZeroTorque) {
  JointCommand c;
  c.mode = CommandMode::kOff;
  c.tau_ff = filled(5.0);
  TorqueResult r = compute_joint_torques(c, filled(1), filled(1), filled(100), filled(1));
  for (double t : r.tau) EXPECT_EQ(t, 0.0);
}

TEST(JointControl, FiniteCheckCatchesAnyNan) {
  JointCommand c;
  EXPECT_TRUE(is_finite(c));
  c.kd[11] = std::nan("");
  EXPECT_FALSE(is_finite(c));
  c.kd[11] = 0;
  c.q_des[0] = INFINITY;
  EXPECT_FALSE(is_finite(c));
}

}  // namespace
}  // namespace qm::hal
