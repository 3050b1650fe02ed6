// The admittance node over an in-process bus, on the shipped configuration: one PROXY per seq,
// only once the ROBOT_STATE and BASE_STATE of that seq are both in (in either order), and the
// operator-command check.
#include "qm/admittance/admittance_node.hpp"

#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include "qm/common/channels.hpp"
#include "qm/robot_model/wrist_wrench.hpp"
#include "qm/testing/memq_bus.hpp"
#include "qm/testing/standing_messages.hpp"

namespace qm::admittance {
namespace {

const std::string kSource = QM_SOURCE_DIR;

AdmittanceNodeOptions shipped() {
  AdmittanceNodeOptions o;
  o.config_paths = {kSource + "/config/admittance.toml"};
  o.robot_paths = {kSource + "/config/robot.toml"};
  o.model_path = kSource + "/robots/scene.xml";
  return o;
}

class AdmittanceNodeTest : public ::testing::Test {
 protected:
  testing::MemqBus bus{"admittance"};
  testing::Recorder<qm::proxy_state_t> proxies{bus.lcm(), channel::kProxy};
  NominalPose pose = testing::shipped_nominal_pose();
};

TEST_F(AdmittanceNodeTest, OneProxyPerSeqOnceStateAndBaseAreInEitherOrder) {
  AdmittanceNode node(shipped(), bus.context());
  bus.publish(channel::kRobotState, testing::standing_state(pose, 0));
  bus.drain();
  EXPECT_EQ(proxies.size(), 0u);
  bus.publish(channel::kBaseState, testing::standing_base(pose, 0));
  bus.drain();
  ASSERT_EQ(proxies.size(), 1u);
  EXPECT_EQ(proxies.last().seq, 0);
  // Base first this time; then a repeat of seq 1 that must not be answered again.
  bus.publish(channel::kBaseState, testing::standing_base(pose, 1));
  bus.drain();
  EXPECT_EQ(proxies.size(), 1u);
  bus.publish(channel::kRobotState, testing::standing_state(pose, 1));
  bus.publish(channel::kRobotState, testing::standing_state(pose, 1));
  bus.publish(channel::kBaseState, testing::standing_base(pose, 1));
  bus.drain();
  ASSERT_EQ(proxies.size(), 2u);
  EXPECT_EQ(proxies.last().seq, 1);
  EXPECT_EQ(proxies.last().status, qm::proxy_state_t::STATUS_OK);
  // Two ticks from the measured pose, the proxy is still next to it (the synthetic state measures
  // no arm torque, so the arm proxies start to move: by micro-radians, not more).
  for (int i = 0; i < kNumCoordinates; ++i) EXPECT_NEAR(proxies.last().p[i], proxies.last().q[i], 1e-4) << i;
  EXPECT_EQ(node.heartbeat().ticks(), 2);
}

TEST_F(AdmittanceNodeTest, NonFiniteStateIsHeldAndCounted) {
  AdmittanceNode node(shipped(), bus.context());
  bus.publish(channel::kRobotState, testing::standing_state(pose, 0));
  bus.publish(channel::kBaseState, testing::standing_base(pose, 0));
  qm::robot_state_t bad = testing::standing_state(pose, 1);
  bad.q[4] = NAN;
  bus.publish(channel::kRobotState, bad);
  bus.publish(channel::kBaseState, testing::standing_base(pose, 1));
  bus.drain();
  ASSERT_EQ(proxies.size(), 2u);
  EXPECT_NE(proxies.last().status, qm::proxy_state_t::STATUS_OK);
  for (double p : proxies.last().p) EXPECT_TRUE(std::isfinite(p));
  EXPECT_EQ(node.heartbeat().counter("held_ticks"), 1);
}

TEST_F(AdmittanceNodeTest, OperatorCommandsWithNonFiniteTargetsAreIgnoredAndCounted) {
  AdmittanceNode node(shipped(), bus.context());
  bus.publish(channel::kRobotState, testing::standing_state(pose, 0));
  bus.publish(channel::kBaseState, testing::standing_base(pose, 0));
  bus.drain();
  ASSERT_EQ(proxies.size(), 1u);
  const qm::proxy_state_t before = proxies.last();
  qm::operator_command_t bad{};
  for (int i = 0; i < 3; ++i) bad.base_target_position[i] = NAN;
  bad.ee_target_orientation_wxyz[0] = 1;
  bus.publish(channel::kOperatorCommand, bad);
  bus.publish(channel::kRobotState, testing::standing_state(pose, 1));
  bus.publish(channel::kBaseState, testing::standing_base(pose, 1));
  bus.drain();
  ASSERT_EQ(proxies.size(), 2u);
  for (int i = 0; i < kNumCoordinates; ++i) EXPECT_EQ(proxies.last().q0[i], before.q0[i]) << "reference " << i;
  EXPECT_EQ(node.heartbeat().counter("rejected_operator_commands"), 1);
}

TEST_F(AdmittanceNodeTest, AVelocityCommandMovesTheTrunkReferenceFromItsUtime) {
  AdmittanceNode node(shipped(), bus.context());
  qm::operator_command_t m = testing::trot_command(pose, 5000);
  m.base_velocity[0] = 0.3;
  bus.publish(channel::kOperatorCommand, m);
  for (int64_t seq = 0; seq <= 25; ++seq) {
    bus.publish(channel::kRobotState, testing::standing_state(pose, seq));
    qm::base_state_t base = testing::standing_base(pose, seq);
    if (seq == 25) base.position[1] += 0.05;  // measured 5 cm to the left
    bus.publish(channel::kBaseState, base);
  }
  bus.drain();
  ASSERT_EQ(proxies.size(), 26u);
  const auto& at = [&](std::size_t seq) { return proxies.messages()[seq]; };
  EXPECT_EQ(at(4).dq0[0], 0.0);  // not yet due
  EXPECT_EQ(at(4).q0[0], pose.base_position[0]);
  // The trunk's horizontal proxies are on velocity exactly while trotting (recorded in PROXY).
  EXPECT_EQ(at(4).trunk_xy_on_velocity, 0);
  EXPECT_EQ(at(25).trunk_xy_on_velocity, 1);
  // Trotting, the proxies' reference is the stepping reference (qm/gait/trunk_reference.hpp): the
  // measured position (the synthetic robot stands still), moving at the command plus
  // K (x_ref - x), K = 0.25 / (0.5 s / 2) = 1 1/s, x_ref 0.3 m/s x 20 ms ahead.
  EXPECT_NEAR(at(25).q0[0], pose.base_position[0], 1e-12);
  EXPECT_NEAR(at(25).dq0[0], 0.3 + 1.0 * 0.3 * 0.020, 1e-12);
  EXPECT_NEAR(at(25).q0[1], pose.base_position[1] + 0.05, 1e-12);  // the measured position
  EXPECT_NEAR(at(25).dq0[1], -1.0 * 0.05, 1e-12);                  // stepped back at K e
  EXPECT_EQ(at(25).q0[2], pose.base_position[2]);                  // the height stays the command's
  EXPECT_EQ(node.heartbeat().counter("resets"), 2);                // the start, and the switch to trot
}

// Trotting, a non-finite measured position does not reach the reference: PROXY stays finite.
TEST_F(AdmittanceNodeTest, ANonFiniteBaseWhileTrottingLeavesTheReferenceFinite) {
  AdmittanceNode node(shipped(), bus.context());
  bus.publish(channel::kOperatorCommand, testing::trot_command(pose, 0));
  for (int64_t seq = 0; seq <= 3; ++seq) {
    bus.publish(channel::kRobotState, testing::standing_state(pose, seq));
    qm::base_state_t base = testing::standing_base(pose, seq);
    if (seq == 3) base.position[0] = NAN;
    bus.publish(channel::kBaseState, base);
  }
  bus.drain();
  ASSERT_EQ(proxies.size(), 4u);
  for (int i = 0; i < kNumCoordinates; ++i) {
    EXPECT_TRUE(std::isfinite(proxies.last().q0[i])) << i;
    EXPECT_TRUE(std::isfinite(proxies.last().dq0[i])) << i;
  }
}

// "gravity_and_wrist": the trunk rows' measured force is the weight plus the wrist F/T's wrench
// through the end-effector Jacobian. Without a reading it is "gravity" exactly; with one, the
// trunk's translation rows move by the force itself (a force on the hand is, on the whole robot's
// position, that force), whatever the sensor's orientation.
TEST(AdmittanceNodeTrunkForce, GravityAndWristAddsTheWristForceToTheTrunkRows) {
  const std::string overlay = ::testing::TempDir() + "/trunk_gravity_and_wrist.toml";
  const std::string gravity_overlay = ::testing::TempDir() + "/trunk_gravity.toml";
  for (const auto& [path, estimate] :
       {std::pair{overlay, "gravity_and_wrist"}, std::pair{gravity_overlay, "gravity"}}) {
    std::FILE* f = std::fopen(path.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fprintf(f, "[admittance]\ntrunk_force_estimate = \"%s\"\n", estimate);
    std::fclose(f);
  }
  std::array<double, 4> bounds_xy{};  // the last run's PROXY lo, hi of trunk x, then of y
  auto tau_f_of = [&](bool with_wrist, double fy) {
    testing::MemqBus bus{"admittance"};
    testing::Recorder<qm::proxy_state_t> proxies{bus.lcm(), channel::kProxy};
    AdmittanceNodeOptions o = shipped();
    o.config_paths.push_back(with_wrist ? overlay : gravity_overlay);
    AdmittanceNode node(o, bus.context());
    const NominalPose pose = testing::shipped_nominal_pose();
    qm::robot_state_t s = testing::standing_state(pose, 0);
    s.wrist_force[1] = fy;
    bus.publish(channel::kRobotState, s);
    bus.publish(channel::kBaseState, testing::standing_base(pose, 0));
    bus.drain();
    EXPECT_EQ(proxies.size(), 1u);
    std::array<double, kNumCoordinates> out{};
    for (int i = 0; i < kNumCoordinates; ++i) out[i] = proxies.size() ? proxies.last().tau_f[i] : NAN;
    if (proxies.size())
      bounds_xy = {proxies.last().lo[0], proxies.last().hi[0], proxies.last().lo[1], proxies.last().hi[1]};
    return out;
  };
  const auto gravity = tau_f_of(false, 0.0), wrist_zero = tau_f_of(true, 0.0);
  const auto gravity_bounds = bounds_xy;
  const auto wrist_30 = tau_f_of(true, 30.0);
  for (int i = 0; i < kNumCoordinates; ++i) EXPECT_NEAR(wrist_zero[i], gravity[i], 1e-9) << i;
  const double moved = std::hypot(wrist_30[0] - gravity[0], wrist_30[1] - gravity[1], wrist_30[2] - gravity[2]);
  EXPECT_NEAR(moved, 30.0, 1e-6);
  // The sign: the trunk rows get g - J_e^T F_e, F_e the force the environment applies on the hand
  // (world frame, from the sensor's reading): they move by -F_e.
  model::RobotModel m(kSource + "/robots/scene.xml");
  m.update(model::standing_state(testing::shipped_nominal_pose()));
  const model::Vector6 fe = model::end_effector_wrench(m, model::relative_site_pose(m, "wrist_ft", "end_effector"),
                                                       Eigen::Vector3d(0, 30, 0), Eigen::Vector3d::Zero());
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(wrist_30[i] - gravity[i], -fe[i], 1e-6) << i;
  for (int i = 6; i < kNumCoordinates; ++i) EXPECT_EQ(wrist_30[i], gravity[i]) << i;  // the arm's own sensors
  // The trunk's x and y bounds are on the ground's force: the tracking force's bounds move by the
  // push (AdmittanceBank.TheTrunkFrictionBoundIsOnTheGroundForceWithTheMeasuredPush).
  for (int b = 0; b < 4; ++b) EXPECT_NEAR(bounds_xy[b] - gravity_bounds[b], fe[b / 2], 1e-6) << b;
}

}  // namespace
}  // namespace qm::admittance
