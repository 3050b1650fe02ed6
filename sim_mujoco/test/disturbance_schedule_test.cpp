#include "qm/sim/disturbance_schedule.hpp"

#include <gtest/gtest.h>

namespace qm::sim {
namespace {

TEST(DisturbanceSchedule, ReadsEveryFieldWithDefaults) {
  auto d = load_disturbances(Config::load(std::string(QM_SOURCE_DIR) + "/sim_mujoco/test/data/two_pushes.toml"));
  ASSERT_EQ(d.size(), 2u);
  EXPECT_EQ(d[0].id, 1);
  EXPECT_EQ(d[0].body, "base");
  EXPECT_EQ(d[0].site, "");
  EXPECT_EQ(d[0].force, (std::array<double, 3>{50, 0, 0}));
  EXPECT_EQ(d[0].torque, (std::array<double, 3>{0, 0, 0}));
  EXPECT_FALSE(d[0].body_frame);
  EXPECT_DOUBLE_EQ(d[0].start, 3.0);
  EXPECT_DOUBLE_EQ(d[0].duration, 2.0);
  EXPECT_EQ(d[1].id, 9);
  EXPECT_EQ(d[1].site, "end_effector");
  EXPECT_TRUE(d[1].body_frame);
  EXPECT_EQ(d[1].torque, (std::array<double, 3>{0, 1, 0}));
}

TEST(DisturbanceSchedule, BadValuesAreNamed) {
  auto error = [](const char* text) {
    try {
      load_disturbances(Config::parse(text, "s.toml"));
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(error("[[disturbance]]\nbody='base'\nforce=[1,0,0]\nframe='site'\nstart=0\nduration=1\n"),
            "s.toml [[disturbance]] #1: frame: must be \"world\" or \"body\", got \"site\"");
  EXPECT_EQ(error("[[disturbance]]\nbody='base'\nforce=[1,0]\nstart=0\nduration=1\n"),
            "s.toml [[disturbance]] #1: force: expected 3 numbers, got 2");
  EXPECT_EQ(error("[[disturbance]]\nbody='base'\nforce=[1,0,0]\nstart=0\nduration=-1\n"),
            "s.toml [[disturbance]] #1: duration: must not be negative");
  EXPECT_TRUE(load_disturbances(Config::parse("", "empty.toml")).empty());
}

TEST(DisturbanceSchedule, TheScenariosLoadAndTheirOtherTablesAreTheToolsBusiness) {
  for (const char* name : {"ee_push", "ee_push_short", "trunk_push_stance", "trunk_push_stance_short"}) {
    auto d = load_disturbances(Config::load(std::string(QM_SOURCE_DIR) + "/config/scenarios/" + name + ".toml"));
    EXPECT_EQ(d.size(), 1u) << name;
  }
  EXPECT_EQ(load_disturbances(Config::parse("[scenario]\nanything = 1\n[metrics]\nband = 0.02\n", "s.toml")).size(),
            0u);
}

TEST(DisturbanceSchedule, UnknownKeysOfADisturbanceAreRefused) {
  try {
    load_disturbances(
        Config::parse("[scenario]\nduration = 1\n[[disturbance]]\nbody='base'\nforce=[1,0,0]\n"
                      "start=0\nduration=1\n[[disturbance]]\nbody='base'\nforce=[1,0,0]\n"
                      "start=0\ndurration=1\nduration=1\n",
                      "s.toml"));
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()), "s.toml [[disturbance]] #2: durration: unknown key (did you mean 'duration'?)");
  }
}

}  // namespace
}  // namespace qm::sim
