#include "qm/stand/stand_controller.hpp"

#include <cmath>
#include <gtest/gtest.h>

namespace qm::stand {
namespace {

StandConfig config() {
  StandConfig c;
  for (int i = 0; i < kNumJoints; ++i) {
    c.target[i] = 0.1 * i;
    c.kp[i] = 100;
    c.kd[i] = 2;
  }
  c.ramp_time = 1.0;
  return c;
}

TEST(StandController, RampsFromTheFirstMeasuredPoseToTheTarget) {
  StandController s(config());
  JointArray q{}, qd{};
  q.fill(1.0);
  StandCommand c0 = s.step(5.0, q, qd);
  EXPECT_DOUBLE_EQ(c0.q_des[3], 1.0);           // starts where the robot is
  StandCommand mid = s.step(5.5, q, qd);
  EXPECT_DOUBLE_EQ(mid.q_des[3], 1.0 + 0.5 * (0.3 - 1.0));  // smoothstep(0.5) = 0.5
  StandCommand end = s.step(7.0, q, qd);
  for (int i = 0; i < kNumJoints; ++i) EXPECT_DOUBLE_EQ(end.q_des[i], 0.1 * i);
  EXPECT_EQ(end.kp[0], 100);
  EXPECT_FALSE(end.damping);
}

TEST(StandController, NonFiniteInputAsksForDamping) {
  StandController s(config());
  JointArray q{}, qd{};
  qd[7] = std::nan("");
  EXPECT_TRUE(s.step(0.0, q, qd).damping);
  qd[7] = 0;
  EXPECT_FALSE(s.step(0.001, q, qd).damping);
}

TEST(StandController, BadGainsAreRefusedByName) {
  Config robot = Config::parse(
      "[nominal]\nbase_position=[0,0,0.4]\nbase_orientation_wxyz=[1,0,0,0]\n"
      "joint_positions=[0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0]\n", "robot.toml");
  Config stand = Config::parse(
      "[gains]\nkp=[1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1]\nkd=[1,1,1,1,1,1,1,1,1,1,1,1,1,1,-1,1,1,1]\n",
      "stand.toml");
  try {
    load_stand_config(stand, robot);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()), "stand.toml: gains.kd: negative gain for j2n6s300_joint_3");
  }
}

}  // namespace
}  // namespace qm::stand
