#include "qm/operator/schedule.hpp"

#include <gtest/gtest.h>

#include "qm/gait/trunk_reference.hpp"

namespace qm::op {
namespace {

NominalPose3 nominal() {
  NominalPose3 n;
  n.trunk_position = Eigen::Vector3d(0, 0, 0.375);
  n.ee_in_trunk = Eigen::Vector3d(0.33, 0, 0.52);
  return n;
}

TEST(Schedule, ValuesCarryOverAndTheReferenceIsContinuous) {
  const auto s = load_schedule(Config::parse(R"(
[[command]]
t = 1.0
gait = "trot"
forward = 0.3
[[command]]
t = 9.0
forward = 0.0
[[command]]
t = 10.0
gait = "stand"
)"));
  ASSERT_EQ(s.size(), 3u);
  EXPECT_EQ(s[1].gait, "trot");
  EXPECT_EQ(s[2].forward, 0.0);
  const auto m = build_commands(s, nominal());
  ASSERT_EQ(m.size(), 3u);
  EXPECT_EQ(m[0].utime, 1000000);
  EXPECT_EQ(m[0].gait, qm::operator_command_t::GAIT_TROT);
  // The second command starts where 8 s at 0.3 m/s brought the reference.
  EXPECT_NEAR(m[1].base_target_position[0], 2.4, 1e-12);
  EXPECT_NEAR(m[1].base_target_position[2], 0.375, 1e-12);
  EXPECT_EQ(m[1].ee_frame, qm::operator_command_t::EE_FRAME_TRUNK_REFERENCE);
  EXPECT_NEAR(m[2].base_target_position[0], 2.4, 1e-12);
}

TEST(Schedule, RefusesWhatAReceiverWouldRefuse) {
  EXPECT_THROW(load_schedule(Config::parse("[[command]]\nt = 1.0\ngait = \"gallop\"\n")), ConfigError);
  EXPECT_THROW(load_schedule(Config::parse("[[command]]\nt = 2.0\n[[command]]\nt = 1.0\n")), ConfigError);
  EXPECT_THROW(load_schedule(Config::parse("[[command]]\nt = 1.0\nspeed = 1.0\n")), ConfigError);
  EXPECT_THROW(load_schedule(Config::parse("x = 1\n")), ConfigError);
  ScheduleEntry fast;
  fast.gait = "trot";
  fast.forward = 5.0;
  try {
    build_commands({fast}, nominal());
    FAIL() << "accepted 5 m/s";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("command 1"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("forward velocity"), std::string::npos) << e.what();
  }
  ScheduleEntry low;
  low.height = 0.1;
  EXPECT_THROW(build_commands({low}, nominal()), ConfigError);
}

}  // namespace
}  // namespace qm::op
