#include "qm/sim/mujoco_sim.hpp"

#include <gtest/gtest.h>

#include "qm/common/robot_config.hpp"

namespace qm::sim {
namespace {

const std::string kSource = QM_SOURCE_DIR;

SimConfig nominal_config() {
  SimConfig c;
  c.scene_path = kSource + "/robots/scene.xml";
  NominalPose p = load_nominal_pose(Config::load(kSource + "/config/robot.toml"));
  c.base_position = p.base_position;
  c.base_orientation_wxyz = p.base_orientation_wxyz;
  c.joint_positions = p.joint_positions;
  // Distinct values per joint, so a wrong joint mapping cannot pass.
  for (int i = 0; i < kNumJoints; ++i) c.joint_positions[i] += 0.01 * (i + 1);
  return c;
}

TEST(MujocoSim, StartPoseIsReadBackInTheStackJointOrder) {
  SimConfig c = nominal_config();
  MujocoSim sim(c);
  SensorSample s;
  sim.read_sensors(s);
  for (int i = 0; i < kNumJoints; ++i) {
    EXPECT_DOUBLE_EQ(s.q[i], c.joint_positions[i]) << kJointNames[i];
    int j = mj_name2id(sim.model(), mjOBJ_JOINT, std::string(kJointNames[i]).c_str());
    EXPECT_DOUBLE_EQ(sim.data()->qpos[sim.model()->jnt_qposadr[j]], c.joint_positions[i]);
  }
  TruthSample t;
  sim.read_truth(t);
  for (int i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(t.base_position[i], c.base_position[i]);
  EXPECT_EQ(t.qpos.size(), 25u);
  EXPECT_EQ(t.qvel.size(), 24u);
}

TEST(MujocoSim, EffortLimitsComeFromTheActuators) {
  MujocoSim sim(nominal_config());
  // URDF effort limits: legs 35.278 / 35.278 / 44.4, arm 40 80 40 20 20 20.
  EXPECT_DOUBLE_EQ(sim.effort_limits()[0], 35.278);
  EXPECT_DOUBLE_EQ(sim.effort_limits()[2], 44.4);
  EXPECT_DOUBLE_EQ(sim.effort_limits()[13], 80.0);
  EXPECT_DOUBLE_EQ(sim.effort_limits()[17], 20.0);
}

TEST(MujocoSim, FloorFrictionIsConfigurableAndValidated) {
  SimConfig c = nominal_config();
  c.floor_friction = 0.1;
  MujocoSim sim(c);
  int floor = mj_name2id(sim.model(), mjOBJ_GEOM, "floor");
  EXPECT_DOUBLE_EQ(sim.model()->geom_friction[3 * floor], 0.1);
  c.floor_friction = -1;
  EXPECT_THROW(MujocoSim bad(c), SimError);
  c.floor_friction = 1;
  c.physics_timestep = 0.002;  // above the 1 ms ceiling
  EXPECT_THROW(MujocoSim bad(c), SimError);
}

TEST(MujocoSim, ResetClearsTimeAndDisturbances) {
  MujocoSim sim(nominal_config());
  Disturbance d;
  d.body = "base";
  d.duration = 1;
  sim.add_disturbance(d);
  sim.step();
  EXPECT_GT(sim.time(), 0.0);
  sim.reset();
  EXPECT_EQ(sim.time(), 0.0);
  EXPECT_EQ(sim.num_disturbances(), 0u);
}

// A sender of new ids used to grow the list (visited every step) without bound: ended ones are
// dropped when another comes, and no more than kMaxDisturbances may be pending.
TEST(MujocoSim, PendingDisturbancesStayBounded) {
  MujocoSim sim(nominal_config());
  Disturbance d;
  d.body = "base";
  d.duration = 0.0005;  // ends within the first step
  for (int id = 0; id < 10; ++id) {
    d.id = id;
    sim.add_disturbance(d);
  }
  sim.step();
  d.start = 100;  // from now on, pending for a long time
  d.duration = 1;
  for (int id = 10; id < 10 + int(MujocoSim::kMaxDisturbances); ++id) {
    d.id = id;
    sim.add_disturbance(d);
  }
  EXPECT_EQ(sim.num_disturbances(), MujocoSim::kMaxDisturbances);  // the 10 ended ones are gone
  d.id = 1000;
  EXPECT_THROW(sim.add_disturbance(d), SimError);
  d.id = 10;  // the same id replaces, whatever the count
  EXPECT_NO_THROW(sim.add_disturbance(d));
}

}  // namespace
}  // namespace qm::sim
