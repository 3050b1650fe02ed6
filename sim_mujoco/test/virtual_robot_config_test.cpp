#include "qm/sim/virtual_robot_config.hpp"

#include <fstream>
#include <iterator>

#include <gtest/gtest.h>

namespace qm::sim {
namespace {

const std::string kSource = QM_SOURCE_DIR;

std::string error_of(const Config& c) {
  try {
    load_virtual_robot_config(c);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(VirtualRobotConfig, TheShippedFileLoads) {
  VirtualRobotConfig vc = load_virtual_robot_config(Config::load(kSource + "/config/virtual_robot.toml"));
  EXPECT_TRUE(vc.lockstep);
  EXPECT_EQ(vc.layout.interfaces[can::kImuBus], "vcan5");
  EXPECT_EQ(vc.sim.scene_path, kSource + "/config/../robots/scene.xml");
  EXPECT_DOUBLE_EQ(vc.sim.floor_friction, 1.0);
}

TEST(VirtualRobotConfig, UnknownKeysAreRefusedNamingFileAndKey) {
  const std::string path = kSource + "/config/virtual_robot.toml";
  std::ifstream f(path);
  const std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  std::string bad = text;
  bad.replace(bad.find("floor_friction"), 14, "floor_frction");
  EXPECT_EQ(error_of(Config::parse(bad, path)),
            path + ": sim.floor_frction: unknown key (did you mean 'sim.floor_friction'?)");
  bad = text;
  bad.replace(bad.find("[robot]"), 7, "[robto]\nmode = \"realtime\"\n[robot]");
  EXPECT_EQ(error_of(Config::parse(bad, path)), path + ": robto: unknown key (did you mean 'robot'?)");
}

TEST(VirtualRobotConfig, AnOverlayOverridesAndNamesItselfInErrors) {
  const std::string overlay = ::testing::TempDir() + "qm_virtual_robot_overlay.toml";
  std::ofstream(overlay) << "[robot]\nmode = \"realtime\"\n[sim]\nfloor_friction = 0.3\n";
  VirtualRobotConfig vc =
      load_virtual_robot_config(Config::load_layers({kSource + "/config/virtual_robot.toml", overlay}));
  EXPECT_FALSE(vc.lockstep);
  EXPECT_DOUBLE_EQ(vc.sim.floor_friction, 0.3);
  std::ofstream(overlay) << "[robot]\nmode = \"fast\"\n";
  EXPECT_EQ(error_of(Config::load_layers({kSource + "/config/virtual_robot.toml", overlay})),
            overlay + ": robot.mode: 'fast' is neither 'lockstep' nor 'realtime'");
}

}  // namespace
}  // namespace qm::sim
