#include "qm/hal/joint_control.hpp"

#include <cmath>
#include <fstream>
#include <gtest/gtest.h>

#include "qm/common/config.hpp"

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

// With the compensation, the torque the joint really gets (g tau_sent + o - friction at the desired
// velocity) is the command's law: what the controller asked for.
TEST(FrictionCompensation, TheJointGetsTheRequestedTorque) {
  FrictionCompensation f;
  f.enabled = true;
  f.gain.fill(1.0);
  f.fitted[2] = f.fitted[13] = true;
  f.gain[2] = 0.9;
  f.offset[2] = 0.1;
  f.coulomb[2] = 0.6;
  f.viscous[2] = 0.3;
  f.gain[13] = 0.8;
  f.coulomb[13] = 1.0;
  JointCommand c;
  c.mode = CommandMode::kTorque;
  c.tau_ff = filled(2.0);
  c.q_des = filled(0.5);
  c.qd_des = filled(1.5);
  c.kp = filled(40.0);
  c.kd = filled(2.0);
  JointCommand out;
  compensate(f, c, filled(0.0), out);
  const JointArray q = filled(0.45), qd = filled(1.4);
  const TorqueResult want = compute_joint_torques(c, q, qd, filled(100), filled(1));
  const TorqueResult sent = compute_joint_torques(out, q, qd, filled(100), filled(1));
  for (int j : {2, 13}) {
    const double friction = f.coulomb[j] * std::tanh(1.5 / f.velocity_epsilon) + f.viscous[j] * 1.5;
    EXPECT_NEAR(f.gain[j] * sent.tau[j] + f.offset[j] - friction, want.tau[j], 1e-12) << j;
  }
  EXPECT_DOUBLE_EQ(sent.tau[0], want.tau[0]);  // not fitted: unchanged
  // Damping passes unchanged; a joint told to hold (qd_des = 0) gets no Coulomb push.
  c.mode = CommandMode::kDamping;
  compensate(f, c, filled(0.0), out);
  EXPECT_EQ(out.kd, c.kd);
  c.mode = CommandMode::kTorque;
  c.qd_des = filled(0.0);
  c.kp = c.kd = filled(0.0);
  c.tau_ff = filled(0.0);
  compensate(f, c, filled(0.0), out);
  EXPECT_NEAR(out.tau_ff[2], -0.1 / 0.9, 1e-12);
  // With the measured velocity (pure-torque controllers): the friction of the joint's motion.
  f.use_measured_velocity = true;
  compensate(f, c, filled(-0.8), out);
  EXPECT_NEAR(out.tau_ff[2], (0.6 * std::tanh(-0.8 / f.velocity_epsilon) + 0.3 * -0.8 - 0.1) / 0.9, 1e-12);
}

TEST(FrictionCompensation, LoadsAFittedFileAndRefusesBadOnes) {
  const std::string path = std::string(::testing::TempDir()) + "/qm_fc.toml";
  {
    std::ofstream o(path);
    o << "[meta]\nlog = \"x\"\n[joint.RF_KFE]\ngain = 0.9\ngain_sigma = 0.001\noffset = 0.1\ncoulomb = 0.6\n"
         "viscous = 0.3\ntermination = \"CONVERGENCE\"\n[not_identified]\nj2n6s300_joint_6 = \"why\"\n";
  }
  const FrictionCompensation f = load_friction_compensation(path, 0.02);
  EXPECT_TRUE(f.enabled);
  EXPECT_TRUE(f.fitted[2]);
  EXPECT_FALSE(f.fitted[17]);
  EXPECT_DOUBLE_EQ(f.gain[2], 0.9);
  EXPECT_DOUBLE_EQ(f.viscous[2], 0.3);
  {
    std::ofstream o(path);
    o << "[joint.RF_KFE]\ngain = -1.0\noffset = 0.0\ncoulomb = 0.0\nviscous = 0.0\n";
  }
  try {
    load_friction_compensation(path, 0.02);
    FAIL() << "a negative gain was accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("RF_KFE"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace qm::hal
