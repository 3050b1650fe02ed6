// The WBC node over an in-process bus, on the shipped configuration: seq matching (each seq
// answered once, only when all its inputs are in), the QP-failure fallback and its latch, the
// operator-command check, and the node composed with the admittance node in one process.
#include "qm/wbc/wbc_node.hpp"

#include <cmath>

#include <gtest/gtest.h>

#include "qm/admittance/admittance_node.hpp"
#include "qm/common/channels.hpp"
#include "qm/testing/memq_bus.hpp"
#include "qm/testing/standing_messages.hpp"

namespace qm::wbc {
namespace {

const std::string kSource = QM_SOURCE_DIR;

WbcNodeOptions shipped(const std::string& mode) {
  WbcNodeOptions o;
  o.config_paths = {kSource + "/config/wbc.toml"};
  o.admittance_paths = {kSource + "/config/admittance.toml"};
  o.robot_paths = {kSource + "/config/robot.toml"};
  o.model_path = kSource + "/robots/scene.xml";
  o.mode = mode;
  return o;
}

class WbcNodeTest : public ::testing::Test {
 protected:
  testing::MemqBus bus{"wbc"};
  testing::Recorder<qm::joint_command_t> commands{bus.lcm(), channel::kJointCommand};
  testing::Recorder<qm::heartbeat_t> heartbeats{bus.lcm(), channel::kHeartbeat};
  NominalPose pose = testing::shipped_nominal_pose();

  void publish_tick(int64_t seq) {
    bus.publish(channel::kRobotState, testing::standing_state(pose, seq));
    bus.publish(channel::kBaseState, testing::standing_base(pose, seq));
    bus.drain();
  }
};

TEST_F(WbcNodeTest, CiAnswersEachSeqOnceWhenStateAndBaseAreIn) {
  WbcNode node(shipped("ci"), bus.context());
  bus.publish(channel::kRobotState, testing::standing_state(pose, 0));
  bus.drain();
  EXPECT_EQ(commands.size(), 0u) << "no answer before the BASE_STATE of the same seq";
  bus.publish(channel::kBaseState, testing::standing_base(pose, 1));
  bus.drain();
  EXPECT_EQ(commands.size(), 0u) << "a BASE_STATE of another seq does not complete seq 0";
  bus.publish(channel::kBaseState, testing::standing_base(pose, 0));
  bus.drain();
  ASSERT_EQ(commands.size(), 1u);
  EXPECT_EQ(commands.last().seq, 0);
  EXPECT_EQ(commands.last().mode, qm::joint_command_t::MODE_TORQUE);
  for (double t : commands.last().tau_ff) EXPECT_TRUE(std::isfinite(t));
  // The HAL repeats state 0 until answered: a repeat is not answered twice.
  publish_tick(0);
  EXPECT_EQ(commands.size(), 1u);
  publish_tick(1);  // its state completes seq 1 (the base of seq 1 is already in)
  ASSERT_EQ(commands.size(), 2u);
  EXPECT_EQ(commands.last().seq, 1);
}

TEST_F(WbcNodeTest, OursWaitsForTheProxyAndComposesWithTheAdmittanceInOneProcess) {
  WbcNode wbc(shipped("ours"), bus.context());
  publish_tick(0);
  EXPECT_EQ(commands.size(), 0u) << "mode ours answers only with the PROXY of the same seq";
  admittance::AdmittanceNodeOptions a;
  a.config_paths = {kSource + "/config/admittance.toml"};
  a.robot_paths = {kSource + "/config/robot.toml"};
  a.model_path = kSource + "/robots/scene.xml";
  const NodeContext actx = bus.context_named("admittance");
  admittance::AdmittanceNode adm(a, actx);
  for (int64_t seq = 1; seq <= 5; ++seq) publish_tick(seq);
  ASSERT_EQ(commands.size(), 5u);
  for (std::size_t k = 0; k < commands.size(); ++k) {
    EXPECT_EQ(commands.messages()[k].seq, int64_t(k + 1));
    EXPECT_EQ(commands.messages()[k].mode, qm::joint_command_t::MODE_TORQUE);
  }
}

TEST_F(WbcNodeTest, QpFailuresSendTheLastTorquesWithDampingThenLatchDamping) {
  WbcNodeOptions o = shipped("ci");
  o.inject_from = 3;
  o.inject_count = 10;
  WbcNode node(o, bus.context());
  for (int64_t seq = 0; seq < 20; ++seq) publish_tick(seq);
  ASSERT_EQ(commands.size(), 20u);
  const auto& c = commands.messages();
  const WbcConfig config = load_wbc_config(Config::load(o.config_paths[0]), Config::load(o.admittance_paths[0]),
                                           actuator_effort_limits(model::RobotModel(o.model_path)));
  const int latch_at = 3 + config.failure_max_in_a_row - 1;  // the failure that reaches the bound
  for (int k = 3; k < latch_at; ++k) {
    EXPECT_EQ(c[k].mode, qm::joint_command_t::MODE_TORQUE) << k;
    for (int j = 0; j < kNumJoints; ++j) {
      EXPECT_EQ(c[k].tau_ff[j], c[2].tau_ff[j]) << "tick " << k << ": the last valid torques";
      EXPECT_EQ(c[k].kd[j], config.failure_fallback_kd[j]) << "tick " << k << ": with damping added";
    }
  }
  for (int k = latch_at; k < 20; ++k) {
    EXPECT_EQ(c[k].mode, qm::joint_command_t::MODE_DAMPING) << "tick " << k << ": latched, also after the failures end";
  }
  bus.drain();
  ASSERT_GT(heartbeats.size(), 0u);
  EXPECT_EQ(heartbeats.last().state, qm::heartbeat_t::STATE_DEGRADED) << "a state change is published at once";
  EXPECT_EQ(node.heartbeat().counter("damping_requests"), 1);
  EXPECT_EQ(node.heartbeat().counter("qp_failures"), 10);
}

TEST_F(WbcNodeTest, OperatorCommandsWithNonFiniteTargetsAreIgnoredAndCounted) {
  WbcNode reference(shipped("ci"), bus.context());
  publish_tick(0);
  ASSERT_EQ(commands.size(), 1u);
  const qm::joint_command_t baseline = commands.last();

  testing::MemqBus bus2{"wbc"};
  testing::Recorder<qm::joint_command_t> commands2{bus2.lcm(), channel::kJointCommand};
  WbcNode node(shipped("ci"), bus2.context());
  qm::operator_command_t bad{};
  bad.ee_target_position[0] = NAN;
  bad.ee_target_orientation_wxyz[0] = 1;
  bus2.publish(channel::kOperatorCommand, bad);
  bus2.publish(channel::kRobotState, testing::standing_state(pose, 0));
  bus2.publish(channel::kBaseState, testing::standing_base(pose, 0));
  bus2.drain();
  ASSERT_EQ(commands2.size(), 1u);
  for (int j = 0; j < kNumJoints; ++j) EXPECT_EQ(commands2.last().tau_ff[j], baseline.tau_ff[j]) << j;

  // A valid command does move the output: the comparison above can fail.
  qm::operator_command_t moved{};
  for (int i = 0; i < 3; ++i) moved.base_target_position[i] = pose.base_position[i];
  moved.base_target_position[2] += 0.05;
  moved.ee_target_position[0] = 0.6;
  moved.ee_target_position[2] = 0.6;
  moved.ee_target_orientation_wxyz[0] = 1;
  bus2.publish(channel::kOperatorCommand, moved);
  bus2.publish(channel::kRobotState, testing::standing_state(pose, 1));
  bus2.publish(channel::kBaseState, testing::standing_base(pose, 1));
  bus2.drain();
  ASSERT_EQ(commands2.size(), 2u);
  bool differs = false;
  for (int j = 0; j < kNumJoints; ++j) differs = differs || commands2.last().tau_ff[j] != baseline.tau_ff[j];
  EXPECT_TRUE(differs);
  EXPECT_EQ(node.heartbeat().counter("rejected_operator_commands"), 1);
}

TEST_F(WbcNodeTest, ATrotCommandTakesEffectAtItsUtimeNotOnArrival) {
  WbcNode node(shipped("ci"), bus.context());
  testing::Recorder<qm::wbc_debug_t> debug{bus.lcm(), channel::kWbcDebug};
  // Sent at tick 0, due at 10 ms: the trot starts at seq 10, LF and RH lift off 50 ms later.
  bus.publish(channel::kOperatorCommand, testing::trot_command(pose, 10000));
  for (int64_t seq = 0; seq <= 61; ++seq) publish_tick(seq);
  ASSERT_EQ(debug.size(), 62u);
  const auto& at = [&](int64_t seq) { return debug.messages()[std::size_t(seq)]; };
  EXPECT_EQ(at(9).gait, qm::operator_command_t::GAIT_STAND);
  EXPECT_EQ(at(10).gait, qm::operator_command_t::GAIT_TROT);
  for (int f = 0; f < kNumFeet; ++f) EXPECT_EQ(at(59).contact[f], 1) << f;
  EXPECT_EQ(at(60).contact[0], 1);  // RF
  EXPECT_EQ(at(60).contact[1], 0);  // LF
  EXPECT_EQ(at(60).contact[2], 0);  // RH
  EXPECT_EQ(at(60).contact[3], 1);  // LH
  // The lifting feet's load was handed over: 1 ms before lift-off the cap is 0.5 % of its
  // full value (twice the weight, 537 N), and the solved force is under it.
  EXPECT_LT(at(59).normal_force_cap[1], 5.0);
  EXPECT_LE(at(59).foot_force[1][2], at(59).normal_force_cap[1] + 1e-6);
  EXPECT_GT(at(30).normal_force_cap[1], 500.0);
  EXPECT_EQ(node.heartbeat().counter("rejected_operator_commands"), 0);
}

TEST_F(WbcNodeTest, OutOfRangeCommandsAreRefusedOrClampedAndCounted) {
  WbcNode node(shipped("ci"), bus.context());
  qm::operator_command_t gallop = testing::trot_command(pose, 0);
  gallop.gait = 77;
  bus.publish(channel::kOperatorCommand, gallop);
  qm::operator_command_t fast = testing::trot_command(pose, 0);
  fast.base_velocity[0] = 1e6;
  bus.publish(channel::kOperatorCommand, fast);
  testing::Recorder<qm::wbc_debug_t> debug{bus.lcm(), channel::kWbcDebug};
  publish_tick(0);
  EXPECT_EQ(node.heartbeat().counter("rejected_operator_commands"), 1);
  EXPECT_EQ(node.heartbeat().counter("clamped_operator_commands"), 1);
  ASSERT_EQ(debug.size(), 1u);
  EXPECT_EQ(debug.last().trunk_reference_rate[0], gait::kLimits.max_forward);
}

}  // namespace
}  // namespace qm::wbc
