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
  EXPECT_DOUBLE_EQ(c0.q_des[3], 1.0);  // starts where the robot is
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
      "joint_positions=[0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0]\n",
      "robot.toml");
  Config stand = Config::parse(
      "[gains]\nkp=[1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1]\nkd=[1,1,1,1,1,1,1,1,1,1,1,1,1,1,-1,1,1,1]\n", "stand.toml");
  try {
    load_stand_config(stand, robot);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()), "stand.toml: gains.kd: negative gain for j2n6s300_joint_3");
  }
}

TEST(StandController, UnknownKeysAreRefusedByName) {
  const std::string pose =
      "base_position=[0,0,0.4]\nbase_orientation_wxyz=[1,0,0,0]\n"
      "joint_positions=[0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0]\n";
  const std::string gains =
      "[gains]\nkp=[1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1]\nkd=[1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1]\n";
  auto error = [&](const std::string& stand, const std::string& robot) {
    try {
      load_stand_config(Config::parse(stand, "stand.toml"), Config::parse(robot, "robot.toml"));
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(error(gains + "[stand]\nramp_time = 2\n", "[nominal]\n" + pose), "");
  EXPECT_EQ(error(gains + "[stand]\nramp_tme = 2\n", "[nominal]\n" + pose),
            "stand.toml: stand.ramp_tme: unknown key (did you mean 'stand.ramp_time'?)");
  EXPECT_EQ(error(gains, "[nominal]\n" + pose + "base_velocity = [0, 0, 0]\n"),
            "robot.toml: nominal.base_velocity: unknown key");
}

}  // namespace
}  // namespace qm::stand
