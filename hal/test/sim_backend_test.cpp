#include "qm/hal/sim_backend.hpp"

#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <gtest/gtest.h>

#include "qm/common/robot_config.hpp"
#include "qm/hal/can/layout.hpp"
#include "qm/hal/hal_config.hpp"

namespace qm::hal {
namespace {

const std::string kSource = QM_SOURCE_DIR;

SimBackendConfig default_config() {
  return load_hal_config(Config::load(kSource + "/config/hal_sim.toml")).sim;
}

// Joint PD to the nominal pose: the simplest controller that holds the robot up. The wrist
// gains are small because a PD evaluated once per 1 ms step is only stable for kd < 2 I / T,
// and joint 6 has I = 0.0006 kg m^2.
JointCommand hold_pose(const SimBackendConfig& c) {
  JointCommand cmd;
  cmd.mode = CommandMode::kTorque;
  cmd.q_des = c.sim.joint_positions;
  const double arm_kp[6] = {100, 150, 100, 20, 10, 5}, arm_kd[6] = {4, 6, 4, 0.8, 0.4, 0.1};
  for (int i = 0; i < kNumJoints; ++i) {
    bool arm = i >= kFirstArmJoint;
    cmd.kp[i] = arm ? arm_kp[i - kFirstArmJoint] : 200.0;
    cmd.kd[i] = arm ? arm_kd[i - kFirstArmJoint] : 8.0;
  }
  return cmd;
}

std::string load_error(const std::string& scene) {
  SimBackendConfig c = default_config();
  c.sim.scene_path = scene;
  try {
    SimBackend b(c);
  } catch (const sim::SimError& e) {
    return e.what();
  }
  return "";
}

TEST(SimBackend, MissingBrokenOrWrongModelIsAClearError) {
  EXPECT_NE(load_error("/no/such/scene.xml").find("/no/such/scene.xml"), std::string::npos);
  std::string broken = load_error(kSource + "/hal/test/data/broken_scene.xml");
  EXPECT_NE(broken.find("cannot load MuJoCo scene"), std::string::npos) << broken;
  std::string wrong = load_error(kSource + "/hal/test/data/not_the_robot.xml");
  EXPECT_NE(wrong.find("nq = 25"), std::string::npos) << wrong;
}

TEST(SimBackend, HoldsTheStandingPoseAndFeetCarryTheWeight) {
  SimBackendConfig c = default_config();
  SimBackend b(c);
  b.activate();
  JointCommand cmd = hold_pose(c);
  RobotSample s;
  for (int k = 0; k < 2000; ++k) {
    ASSERT_TRUE(b.read(s));
    b.write(cmd);
  }
  sim::TruthSample t;
  b.read_truth(t);
  EXPECT_NEAR(t.time, 2.0, 1e-9);
  // A PD hold sags a little under the weight; 2 cm is the stack's standing tolerance.
  EXPECT_NEAR(t.base_position[2], c.sim.base_position[2], 0.02);
  double total_mass = 0;
  for (int i = 0; i < b.physics().model()->nbody; ++i) total_mass += b.physics().model()->body_mass[i];
  double fz = 0;
  for (int f = 0; f < kNumFeet; ++f) {
    EXPECT_TRUE(t.foot_contact[f]) << "foot " << f;
    fz += t.foot_force[f][2];
  }
  // At rest the ground carries the whole weight (1 % for residual motion).
  EXPECT_NEAR(fz, total_mass * 9.81, 0.01 * total_mass * 9.81);
  // The IMU sees gravity as +z specific force and a level trunk.
  EXPECT_NEAR(s.imu_linear_acceleration[2], 9.81, 0.2);
  EXPECT_NEAR(s.imu_orientation_wxyz[0], 1.0, 1e-3);
}

TEST(SimBackend, ClampsTorquesAtTheEffortLimit) {
  SimBackendConfig c = default_config();
  SimBackend b(c);
  b.activate();
  JointCommand cmd;
  cmd.mode = CommandMode::kTorque;
  cmd.tau_ff.fill(0.0);
  cmd.tau_ff[13] = 1e4;
  RobotSample s;
  b.read(s);
  WriteResult w = b.write(cmd);
  EXPECT_EQ(w.clamped_mask, 1u << 13);
  b.read(s);
  EXPECT_DOUBLE_EQ(s.tau[13], b.effort_limits()[13]);
}

TEST(SimBackend, DisturbanceActsOnlyInItsWindowAtTheGivenPoint) {
  SimBackendConfig c = default_config();
  SimBackend b(c);
  b.activate();
  sim::Disturbance d;
  d.id = 1;
  d.body = "base";
  d.force = {50, 0, 0};
  d.start = 0.002;
  d.duration = 0.003;
  b.add_disturbance(d);
  const mjModel* m = b.physics().model();
  const mjData* data = b.physics().data();
  int base = mj_name2id(m, mjOBJ_BODY, "base");
  JointCommand cmd = hold_pose(c);
  RobotSample s;
  sim::TruthSample t;
  std::vector<double> fx;
  for (int k = 0; k < 8; ++k) {
    b.read(s);
    b.write(cmd);
    b.read_truth(t);
    fx.push_back(t.disturbance_force[0]);
    if (t.disturbance_force[0] != 0) {
      // The force acts at the body origin; xfrc_applied holds it moved to the centre of mass.
      const double* x = data->xfrc_applied + 6 * base;
      double r[3], expected_torque[3];
      for (int i = 0; i < 3; ++i) r[i] = data->xpos[3 * base + i] - data->xipos[3 * base + i];
      mju_cross(expected_torque, r, d.force.data());
      EXPECT_DOUBLE_EQ(x[0], 50.0);
      for (int i = 0; i < 3; ++i) EXPECT_NEAR(x[3 + i], expected_torque[i], 1e-12);
    }
  }
  // Reported after step k (time (k+1) ms, wrench of the forward pass at that time).
  EXPECT_EQ(fx, (std::vector<double>{0, 50, 50, 50, 0, 0, 0, 0}));
}

TEST(SimBackend, ScheduledDisturbancesSurviveActivationAndAreCheckedAtConstruction) {
  SimBackendConfig c = default_config();
  sim::Disturbance d;
  d.body = "base";
  d.force = {0, 0, 10};
  d.start = 0.0;
  d.duration = 1.0;
  c.scheduled_disturbances = {d};
  SimBackend b(c);
  b.activate();
  EXPECT_EQ(b.physics().num_disturbances(), 1u);
  RobotSample s;
  b.read(s);
  b.write(hold_pose(c));
  sim::TruthSample t;
  b.read_truth(t);
  EXPECT_EQ(t.disturbance_force[2], 10.0);
  c.scheduled_disturbances[0].body = "nonexistent";
  EXPECT_THROW(SimBackend bad(c), sim::SimError);
}

TEST(SimBackend, UnknownBodyOrSiteIsRejectedWithItsName) {
  SimBackend b(default_config());
  sim::Disturbance d;
  d.body = "no_such_body";
  try {
    b.add_disturbance(d);
    FAIL() << "accepted an unknown body";
  } catch (const sim::SimError& e) {
    EXPECT_NE(std::string(e.what()).find("no_such_body"), std::string::npos);
  }
  d.body = "base";
  d.site = "end_effector";  // a site, but not on the trunk
  EXPECT_THROW(b.add_disturbance(d), sim::SimError);
  d.site = "";
  d.force[1] = std::nan("");
  EXPECT_THROW(b.add_disturbance(d), sim::SimError);
  EXPECT_EQ(b.physics().num_disturbances(), 0u);
}

TEST(SimBackend, WristSensorReadsTheWrenchOnTheEndEffector) {
  SimBackendConfig c = default_config();
  SimBackend b(c);
  b.activate();
  sim::Disturbance d;
  d.id = 2;
  d.body = "j2n6s300_end_effector";
  d.site = "end_effector";
  d.force = {20, -5, 10};
  d.start = 0;
  d.duration = 1;
  b.add_disturbance(d);
  JointCommand cmd = hold_pose(c);
  RobotSample s;
  for (int k = 0; k < 50; ++k) {
    b.read(s);
    b.write(cmd);
  }
  b.read(s);
  const mjModel* m = b.physics().model();
  const mjData* data = b.physics().data();
  int site = mj_name2id(m, mjOBJ_SITE, "wrist_ft");
  int ee = mj_name2id(m, mjOBJ_SITE, "end_effector");
  // Reading expressed in the F/T frame -> world.
  double f_world[3], t_world[3];
  mju_mulMatVec(f_world, data->site_xmat + 9 * site, s.wrist_force.data(), 3, 3);
  mju_mulMatVec(t_world, data->site_xmat + 9 * site, s.wrist_torque.data(), 3, 3);
  // Beyond the sensor the tool is massless, so the reading is the applied wrench exactly,
  // its torque taken about the sensor origin.
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(f_world[i], d.force[i], 1e-6) << i;
  double r[3], expected_torque[3];
  mju_sub3(r, data->site_xpos + 3 * ee, data->site_xpos + 3 * site);
  mju_cross(expected_torque, r, d.force.data());
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(t_world[i], expected_torque[i], 1e-6) << i;
}

TEST(SimBackend, SameCommandsGiveBitIdenticalStates) {
  SimBackendConfig c = default_config();
  SimBackend a(c), b(c);
  a.activate();
  b.activate();
  JointCommand cmd = hold_pose(c);
  RobotSample sa, sb;
  for (int k = 0; k < 300; ++k) {
    a.read(sa);
    b.read(sb);
    cmd.tau_ff[0] = std::sin(0.01 * k);
    a.write(cmd);
    b.write(cmd);
  }
  a.read(sa);
  b.read(sb);
  EXPECT_EQ(std::memcmp(sa.q.data(), sb.q.data(), sizeof(double) * kNumJoints), 0);
  EXPECT_EQ(std::memcmp(sa.qd.data(), sb.qd.data(), sizeof(double) * kNumJoints), 0);
}


// --- the loaders of config/hal_sim.toml, config/hal_can.toml and config/can_vcan.toml ---------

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
  HalConfig h = load_hal_config(Config::load(kSource + "/config/hal_sim.toml"));
  EXPECT_EQ(h.mode, LoopMode::kLockstep);
  EXPECT_EQ(h.watchdog_ms, 20);
  Config can = Config::load(kSource + "/config/hal_can.toml");
  CanBackendConfig b = load_can_backend_config(can, load_hal_loop_config(can));
  EXPECT_EQ(b.layout.interfaces[can::kArmBus], "vcan4");
  EXPECT_EQ(can::load_can_layout(Config::load(kSource + "/config/can_vcan.toml")).missed_replies_fault, 3);
}

TEST(HalConfig, UnknownKeysAreRefusedNamingFileAndKey) {
  const std::string sim = kSource + "/config/hal_sim.toml";
  auto hal_sim = [](const Config& c) { load_hal_config(c); };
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
  EXPECT_EQ(refusal("can_vcan.toml", "kd = [0.0, 50.0]               # N m s/rad",
                    "kd = [0.0, 50.0]\nkdd = [0.0, 1.0]", load_layout),
            layout + ": motor_model.aliengo_hip.kdd: unknown key (did you mean 'motor_model.aliengo_hip.kd'?)");
  // A model no joint uses is still checked.
  EXPECT_EQ(refusal("can_vcan.toml", "[exchange]", "[motor_model.spare]\nposition = [1.0, -1.0]\n[exchange]", load_layout),
            layout + ": motor_model.spare.position: must be [low, high] with low < high");
}

TEST(HalConfig, AnOverlayOverridesKeysAndItsPathsAreRelativeToIt) {
  const std::string dir = ::testing::TempDir();
  const std::string overlay = dir + "qm_hal_overlay.toml";
  std::ofstream(overlay) << "[watchdog]\nstale_ms = 50\n[sim]\nscene = \"my_scene.xml\"\n";
  HalConfig h = load_hal_config(Config::load_layers({kSource + "/config/hal_sim.toml", overlay}));
  EXPECT_EQ(h.watchdog_ms, 50);
  EXPECT_EQ(h.sim.sim.scene_path, dir + "my_scene.xml");
  EXPECT_DOUBLE_EQ(h.control_period, 0.001);  // from the base
  EXPECT_EQ(h.sim.sim.joint_positions, load_nominal_pose(Config::load(kSource + "/config/robot.toml")).joint_positions);

  std::ofstream(overlay) << "[watchdog]\nstale_ms = -1\n";
  try {
    load_hal_config(Config::load_layers({kSource + "/config/hal_sim.toml", overlay}));
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()), overlay + ": watchdog.stale_ms: must be positive");
  }
  std::ofstream(overlay) << "[watchdog]\nstale = 30\n";
  try {
    load_hal_config(Config::load_layers({kSource + "/config/hal_sim.toml", overlay}));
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
  EXPECT_EQ(h.startup_timeout_s, d.startup_timeout_s);
  EXPECT_EQ(h.watchdog_ms, d.watchdog_ms);
}

}  // namespace
}  // namespace qm::hal
