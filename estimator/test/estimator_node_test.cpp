// The estimator node over an in-process bus: one BASE_STATE per ROBOT_STATE seq, repeats not
// answered again, lost states counted, truth mode forwarding SIM_TRUTH.
#include "qm/estimator/estimator_node.hpp"

#include <gtest/gtest.h>

#include "qm/common/channels.hpp"
#include "qm/testing/memq_bus.hpp"
#include "qm/testing/standing_messages.hpp"

namespace qm::estimator {
namespace {

EstimatorNodeOptions shipped(bool truth) {
  EstimatorNodeOptions o;
  o.config_paths = {std::string(QM_SOURCE_DIR) + "/config/estimator.toml"};
  o.truth = truth;
  return o;
}

TEST(EstimatorNode, AnswersEachSeqOnceAndCountsTheLostOnes) {
  testing::MemqBus bus("estimator");
  testing::Recorder<qm::base_state_t> bases(bus.lcm(), channel::kBaseState);
  EstimatorNode node(shipped(false), bus.context());
  const NominalPose pose = testing::shipped_nominal_pose();
  for (int64_t seq : {0, 0, 1, 2, 5, 4, 6}) bus.publish(channel::kRobotState, testing::standing_state(pose, seq));
  bus.drain();
  ASSERT_EQ(bases.size(), 5u);  // 0, 1, 2, 5, 6: the repeat of 0 and the late 4 are not answered
  const int64_t want[] = {0, 1, 2, 5, 6};
  for (std::size_t k = 0; k < bases.size(); ++k) {
    EXPECT_EQ(bases.messages()[k].seq, want[k]);
    EXPECT_EQ(bases.messages()[k].source, qm::base_state_t::SOURCE_ESTIMATE);
  }
  EXPECT_EQ(node.heartbeat().counter("missed_states"), 2);  // 3 and 4 never reached it in order
}

// Issue 13: one ROBOT_STATE at seq + 10^6 made every real state after it look old and froze the
// stack. It is refused and counted, the real sequence is answered on, and none of it counts as lost.
TEST(EstimatorNode, RefusesAStateWhoseSeqJumpsAndGoesOnWithTheRealSequence) {
  testing::MemqBus bus("estimator");
  testing::Recorder<qm::base_state_t> bases(bus.lcm(), channel::kBaseState);
  EstimatorNode node(shipped(false), bus.context());
  const NominalPose pose = testing::shipped_nominal_pose();
  for (int64_t seq : {0, 1, 2, 1'000'002, 3, 4}) bus.publish(channel::kRobotState, testing::standing_state(pose, seq));
  bus.drain();
  ASSERT_EQ(bases.size(), 5u);
  EXPECT_EQ(bases.last().seq, 4);
  EXPECT_EQ(node.heartbeat().counter("seq_jumps"), 1);
  EXPECT_EQ(node.heartbeat().counter("missed_states"), 0);
}

TEST(EstimatorNode, TruthModeForwardsSimTruth) {
  testing::MemqBus bus("estimator");
  testing::Recorder<qm::base_state_t> bases(bus.lcm(), channel::kBaseState);
  EstimatorNode node(shipped(true), bus.context());
  qm::robot_state_t s{};
  bus.publish(channel::kRobotState, s);  // ignored in truth mode
  qm::sim_truth_t t{};
  t.seq = 0;
  t.base_position[2] = 0.42;
  t.base_orientation_wxyz[0] = 1;
  bus.publish(channel::kSimTruth, t);
  bus.drain();
  ASSERT_EQ(bases.size(), 1u);
  EXPECT_EQ(bases.last().source, qm::base_state_t::SOURCE_TRUTH);
  EXPECT_EQ(bases.last().position[2], 0.42);
}

TEST(EstimatorNode, StanceFollowsTheSharedScheduleFromTheCommandsUtime) {
  testing::MemqBus bus("estimator");
  testing::Recorder<qm::base_state_t> bases(bus.lcm(), channel::kBaseState);
  EstimatorNode node(shipped(false), bus.context());
  const NominalPose pose = testing::shipped_nominal_pose();
  qm::operator_command_t m{};
  m.utime = 10000;  // the trot starts at 10 ms; LF and RH lift off at 60 ms
  m.base_target_position[2] = pose.base_position[2];
  m.ee_target_orientation_wxyz[0] = 1;
  m.gait = qm::operator_command_t::GAIT_TROT;
  m.gait_period = 0.5;
  m.gait_duty = 0.6;
  bus.publish(channel::kOperatorCommand, m);
  for (int64_t seq = 0; seq <= 60; ++seq) bus.publish(channel::kRobotState, testing::standing_state(pose, seq));
  bus.drain();
  ASSERT_EQ(bases.size(), 61u);
  const qm::base_state_t& lifted = bases.messages()[60];
  EXPECT_EQ(lifted.contact[0], 1);
  EXPECT_EQ(lifted.contact[1], 0);
  EXPECT_EQ(lifted.contact[2], 0);
  EXPECT_EQ(lifted.contact[3], 1);
  for (int f = 0; f < 4; ++f) EXPECT_EQ(bases.messages()[59].contact[f], 1) << f;
  EXPECT_EQ(node.heartbeat().counter("rejected_operator_commands"), 0);
}

}  // namespace
}  // namespace qm::estimator
