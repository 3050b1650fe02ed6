// The composed controller over in-process buses: it answers every state once with exactly the
// commands the three separate nodes give, keeps the telemetry off the control bus, and shows a
// node's fault in its own heartbeat.
#include "qm/controller/controller_node.hpp"

#include <cmath>
#include <cstring>

#include <gtest/gtest.h>

#include "qm/common/channels.hpp"
#include "qm/testing/memq_bus.hpp"
#include "qm/testing/standing_messages.hpp"

namespace qm::controller {
namespace {

const std::string kSource = QM_SOURCE_DIR;

ControllerNodeOptions shipped(const std::string& mode) {
  ControllerNodeOptions o;
  o.estimator.config_paths = {kSource + "/config/estimator.toml"};
  o.admittance.config_paths = {kSource + "/config/admittance.toml"};
  o.admittance.robot_paths = {kSource + "/config/robot.toml"};
  o.admittance.model_path = kSource + "/robots/scene.xml";
  o.wbc.config_paths = {kSource + "/config/wbc.toml"};
  o.wbc.admittance_paths = o.admittance.config_paths;
  o.wbc.robot_paths = o.admittance.robot_paths;
  o.wbc.model_path = o.admittance.model_path;
  o.wbc.mode = mode;
  return o;
}

// A standing state with joint angles that move a little from tick to tick, so that every
// command differs from the one before.
qm::robot_state_t moving_state(const NominalPose& pose, int64_t seq) {
  qm::robot_state_t s = testing::standing_state(pose, seq);
  for (int i = 0; i < kNumJoints; ++i) {
    s.q[i] += 0.002 * std::sin(0.3 * double(seq) + i);
    s.qd[i] = 0.05 * std::cos(0.3 * double(seq) + i);
  }
  return s;
}

class ControllerNodeTest : public ::testing::Test {
 protected:
  testing::MemqBus control{"controller"};
  testing::MemqBus telemetry{"telemetry"};
  testing::Recorder<qm::joint_command_t> commands{control.lcm(), channel::kJointCommand};
  testing::Recorder<qm::base_state_t> base_on_control{control.lcm(), channel::kBaseState};
  testing::Recorder<qm::proxy_state_t> proxy_on_control{control.lcm(), channel::kProxy};
  testing::Recorder<qm::base_state_t> base{telemetry.lcm(), channel::kBaseState};
  testing::Recorder<qm::proxy_state_t> proxy{telemetry.lcm(), channel::kProxy};
  testing::Recorder<qm::wbc_debug_t> debug{telemetry.lcm(), channel::kWbcDebug};
  testing::Recorder<qm::heartbeat_t> heartbeats{control.lcm(), channel::kHeartbeat};
  NominalPose pose = testing::shipped_nominal_pose();

  void tick(ControllerNode& node, int64_t seq) {
    control.publish(channel::kRobotState, moving_state(pose, seq));
    node.handle_pending();
    control.drain();
    telemetry.drain();
  }
};

TEST_F(ControllerNodeTest, AnswersLikeTheSeparateNodesBitForBit) {
  ControllerNode node(shipped("ours"), control.context(), telemetry.lcm());
  // The reference: the three nodes as three processes would run them, on one bus.
  testing::MemqBus separate{"reference"};
  testing::Recorder<qm::joint_command_t> reference{separate.lcm(), channel::kJointCommand};
  const ControllerNodeOptions o = shipped("ours");
  const NodeContext ectx = separate.context_named("estimator"), actx = separate.context_named("admittance"),
                    wctx = separate.context_named("wbc");
  estimator::EstimatorNode est(o.estimator, ectx);
  admittance::AdmittanceNode adm(o.admittance, actx);
  wbc::WbcNode wbc(o.wbc, wctx);

  const int kTicks = 40;
  const int64_t shared_before = node.heartbeat().counter("model_updates_shared");
  for (int64_t seq = 0; seq < kTicks; ++seq) {
    tick(node, seq);
    separate.publish(channel::kRobotState, moving_state(pose, seq));
    separate.drain();
  }
  ASSERT_EQ(commands.size(), std::size_t(kTicks));
  ASSERT_EQ(reference.size(), std::size_t(kTicks));
  for (int k = 0; k < kTicks; ++k) {
    const auto& a = commands.messages()[k];
    const auto& b = reference.messages()[k];
    EXPECT_EQ(a.seq, k);
    EXPECT_EQ(a.mode, qm::joint_command_t::MODE_TORQUE);
    EXPECT_EQ(a.source, "controller");  // the process's name, which the launch gives the HAL
    EXPECT_EQ(std::memcmp(a.tau_ff, b.tau_ff, sizeof a.tau_ff), 0) << "tick " << k;
  }
  EXPECT_NE(commands.messages()[kTicks - 1].tau_ff[0], commands.messages()[kTicks - 2].tau_ff[0])
      << "the states move, so the torques must";
  // The node's other messages are telemetry: on the telemetry bus, once per tick, not on the control bus.
  EXPECT_EQ(base.size(), std::size_t(kTicks));
  EXPECT_EQ(proxy.size(), std::size_t(kTicks));
  EXPECT_EQ(debug.size(), std::size_t(kTicks));
  EXPECT_EQ(base_on_control.size(), 0u);
  EXPECT_EQ(proxy_on_control.size(), 0u);
  EXPECT_EQ(node.heartbeat().ticks(), kTicks);
  // The admittance and the WBC share one model: the WBC's update at the tick's state is the
  // admittance's, once per tick (and the torques above are still the separate nodes').
  EXPECT_EQ(node.heartbeat().counter("model_updates_shared") - shared_before, kTicks);
}

TEST_F(ControllerNodeTest, ARepeatedStateIsAnsweredOnce) {
  ControllerNode node(shipped("ours"), control.context(), telemetry.lcm());
  tick(node, 0);
  tick(node, 0);  // the HAL repeats state 0 until it is answered
  tick(node, 1);
  ASSERT_EQ(commands.size(), 2u);
  EXPECT_EQ(commands.messages()[0].seq, 0);
  EXPECT_EQ(commands.messages()[1].seq, 1);
}

TEST_F(ControllerNodeTest, BehindItsScheduleItAnswersTheNewestStateAndCountsTheSkippedOnes) {
  ControllerNode node(shipped("ours"), control.context(), telemetry.lcm());
  tick(node, 0);
  // Three states arrive while the controller is busy (descheduled, a slow solve).
  for (int64_t seq = 1; seq <= 3; ++seq) control.publish(channel::kRobotState, moving_state(pose, seq));
  node.handle_pending();
  control.drain();
  ASSERT_EQ(commands.size(), 2u);
  EXPECT_EQ(commands.messages()[1].seq, 3) << "the newest state, not the oldest waiting one";
  EXPECT_EQ(node.heartbeat().counter("skipped_states"), 2);
}

TEST_F(ControllerNodeTest, AFailingWbcShowsInTheControllersHeartbeat) {
  ControllerNodeOptions o = shipped("ci");
  o.wbc.inject_from = 2;
  o.wbc.inject_count = 100;
  ControllerNode node(o, control.context(), telemetry.lcm());
  for (int64_t seq = 0; seq < 5; ++seq) tick(node, seq);
  ASSERT_EQ(commands.size(), 5u);
  bool seen = false;
  for (const auto& h : heartbeats.messages()) {
    if (h.process == "controller" && h.state == qm::heartbeat_t::STATE_DEGRADED) {
      seen = true;
      EXPECT_EQ(h.status.rfind("wbc: ", 0), 0u) << h.status;
    }
  }
  EXPECT_TRUE(seen) << "the WBC's degraded state must reach the controller's heartbeat";
}

}  // namespace
}  // namespace qm::controller
