// The loaders of config/hal_sim.toml (the loop settings here, [sim] in the simulator's backend),
// config/hal_can.toml and config/can_vcan.toml: shipped files load, unknown keys are refused
// naming file and key, overlays override and resolve their paths next to themselves.
#include <fstream>
#include <iterator>

#include <gtest/gtest.h>

#include "qm/can/layout.hpp"
#include "qm/common/robot_config.hpp"
#include "qm/hal/can_backend.hpp"
#include "qm/hal/hal_config.hpp"
#include "qm/sim/sim_backend.hpp"

namespace qm::hal {
namespace {

const std::string kSource = QM_SOURCE_DIR;

std::string read_text(const std::string& path) {
  std::ifstream f(path);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

// The shipped file `name` with `from` replaced by `to`, parsed under the shipped file's path (so
// its relative paths still resolve); the loader's ConfigError, or "" if it accepted the text.
template <class Load>
std::string refusal(const std::string& name, const std::string& from, const std::string& to, Load load) {
  const std::string path = kSource + "/config/" + name;
  std::string text = read_text(path);
  auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  try {
    load(Config::parse(text, path));
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(HalConfig, ShippedFilesLoad) {
  sim::SimHalConfig h = sim::load_sim_hal_config(Config::load(kSource + "/config/hal_sim.toml"));
  EXPECT_EQ(h.loop.mode, LoopMode::kLockstep);
  EXPECT_EQ(h.loop.watchdog_stale_ms, 20);
  EXPECT_EQ(h.backend.default_damping, h.loop.damping_kd);
  Config can = Config::load(kSource + "/config/hal_can.toml");
  CanBackendConfig b = load_can_backend_config(can, load_hal_loop_config(can));
  EXPECT_EQ(b.layout.interfaces[can::kArmBus], "vcan4");
  EXPECT_EQ(can::load_can_layout(Config::load(kSource + "/config/can_vcan.toml")).missed_replies_fault, 3);
}

TEST(HalConfig, UnknownKeysAreRefusedNamingFileAndKey) {
  const std::string sim = kSource + "/config/hal_sim.toml";
  auto hal_sim = [](const Config& c) { sim::load_sim_hal_config(c); };
  EXPECT_EQ(refusal("hal_sim.toml", "stale_ms = 20", "stlae_ms = 20", hal_sim),
            sim + ": watchdog.stlae_ms: unknown key (did you mean 'watchdog.stale_ms'?)");
  EXPECT_EQ(refusal("hal_sim.toml", "[watchdog]", "[watchdgo]", hal_sim),
            sim + ": watchdgo: unknown key (did you mean 'watchdog'?)");
  EXPECT_EQ(refusal("hal_sim.toml", "floor_friction = 1.0", "floor_friction = 1.0\nfloor_fiction = 2.0", hal_sim),
            sim + ": sim.floor_fiction: unknown key (did you mean 'sim.floor_friction'?)");

  const std::string can = kSource + "/config/hal_can.toml";
  auto hal_can = [](const Config& c) { load_can_backend_config(c, load_hal_loop_config(c)); };
  EXPECT_EQ(refusal("hal_can.toml", "timeout_ms = 100", "timeout_ms = 100\ntimeot_ms = 5", hal_can),
            can + ": lockstep.timeot_ms: unknown key (did you mean 'lockstep.timeout_ms'?)");
  EXPECT_EQ(refusal("hal_can.toml", "effort_limits =", "effort_limit = 1\neffort_limits =", hal_can),
            can + ": can.effort_limit: unknown key (did you mean 'can.effort_limits'?)");
  // [sim] is no setting of the CAN backend: the physics lives in the virtual robot.
  EXPECT_EQ(refusal("hal_can.toml", "[can]", "[sim]\nfloor_friction = 1.0\n[can]", hal_can),
            can + ": sim: unknown key");

  const std::string layout = kSource + "/config/can_vcan.toml";
  auto load_layout = [](const Config& c) { can::load_can_layout(c); };
  EXPECT_EQ(refusal("can_vcan.toml", "missed_replies_fault = 3", "missed_reply_fault = 3", load_layout),
            layout + ": exchange.missed_reply_fault: unknown key (did you mean 'exchange.missed_replies_fault'?)");
  EXPECT_EQ(refusal("can_vcan.toml", "kd = [0.0, 50.0]               # N m s/rad", "kd = [0.0, 50.0]\nkdd = [0.0, 1.0]",
                    load_layout),
            layout + ": motor_model.aliengo_hip.kdd: unknown key (did you mean 'motor_model.aliengo_hip.kd'?)");
  // A model no joint uses is still checked.
  EXPECT_EQ(
      refusal("can_vcan.toml", "[exchange]", "[motor_model.spare]\nposition = [1.0, -1.0]\n[exchange]", load_layout),
      layout + ": motor_model.spare.position: must be [low, high] with low < high");
}

TEST(HalConfig, AnOverlayOverridesKeysAndItsPathsAreRelativeToIt) {
  const std::string dir = ::testing::TempDir();
  const std::string overlay = dir + "qm_hal_overlay.toml";
  std::ofstream(overlay) << "[watchdog]\nstale_ms = 50\n[sim]\nscene = \"my_scene.xml\"\n";
  sim::SimHalConfig h = sim::load_sim_hal_config(Config::load_layers({kSource + "/config/hal_sim.toml", overlay}));
  EXPECT_EQ(h.loop.watchdog_stale_ms, 50);
  EXPECT_EQ(h.backend.sim.scene_path, dir + "my_scene.xml");
  EXPECT_DOUBLE_EQ(h.loop.control_period, 0.001);  // from the base
  EXPECT_EQ(h.backend.sim.joint_positions,
            load_nominal_pose(Config::load(kSource + "/config/robot.toml")).joint_positions);

  std::ofstream(overlay) << "[watchdog]\nstale_ms = -1\n";
  try {
    sim::load_sim_hal_config(Config::load_layers({kSource + "/config/hal_sim.toml", overlay}));
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()), overlay + ": watchdog.stale_ms: must be positive");
  }
  std::ofstream(overlay) << "[watchdog]\nstale = 30\n";
  try {
    sim::load_sim_hal_config(Config::load_layers({kSource + "/config/hal_sim.toml", overlay}));
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()), overlay + ": watchdog.stale: unknown key (did you mean 'watchdog.stale_ms'?)");
  }
}

TEST(HalConfig, AbsentOptionalKeysTakeTheStructsDefaults) {
  Config c = Config::parse("[damping]\nkd = [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]\n", "min.toml");
  HalConfig h = load_hal_loop_config(c);
  HalConfig d;
  EXPECT_EQ(h.mode, d.mode);
  EXPECT_EQ(h.control_period, d.control_period);
  EXPECT_EQ(h.lockstep_timeout_ms, d.lockstep_timeout_ms);
  EXPECT_EQ(h.lockstep_startup_timeout_s, d.lockstep_startup_timeout_s);
  EXPECT_EQ(h.watchdog_stale_ms, d.watchdog_stale_ms);
}

}  // namespace
}  // namespace qm::hal
