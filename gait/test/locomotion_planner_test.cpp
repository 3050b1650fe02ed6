#include "qm/gait/locomotion_planner.hpp"

#include <algorithm>

#include <gtest/gtest.h>

namespace qm::gait {
namespace {

LocomotionConfig config() {
  LocomotionConfig c;
  c.ground_height = 0.02;
  c.nominal_offset = {Eigen::Vector2d(0.24, -0.13), Eigen::Vector2d(0.24, 0.13), Eigen::Vector2d(-0.24, -0.13),
                      Eigen::Vector2d(-0.24, 0.13)};
  return c;
}

MeasuredState at_rest() {
  MeasuredState s;
  s.trunk_position = Eigen::Vector3d(0, 0, 0.37);
  s.com = s.trunk_position;
  const auto c = config();
  for (int f = 0; f < kFeet; ++f)
    s.foot_position[f] = Eigen::Vector3d(c.nominal_offset[f].x(), c.nominal_offset[f].y(), 0.02);
  return s;
}

TEST(LocomotionPlanner, SwingFootLiftsFromWhereItWasAndLandsOnTheTarget) {
  LocomotionPlanner p(config(), 300);
  p.request_gait(GaitType::kTrot, 0.5, 0.6, 0);
  MeasuredState s = at_rest();
  double max_z = 0;
  for (int64_t t = 0; t <= 300000; t += 1000) {
    const LocomotionOutput& o = p.update(t, s);
    if (!o.gait.feet[1].stance) {
      max_z = std::max(max_z, o.swing[1].position.z());
      s.foot_position[1] = o.swing[1].position;  // a perfect swing
    }
    if (t == 50000) {
      EXPECT_NEAR((o.swing[1].position - at_rest().foot_position[1]).norm(), 0, 1e-12);
    }
  }
  EXPECT_NEAR(max_z, 0.02 + 0.08, 1e-3);
  // Landed at rest under the hip.
  EXPECT_NEAR((s.foot_position[1] - at_rest().foot_position[1]).norm(), 0, 1e-5);
}

TEST(LocomotionPlanner, TargetFrozenBeforeTouchDown) {
  LocomotionPlanner p(config(), 300);
  p.request_gait(GaitType::kTrot, 0.5, 0.6, 0);
  MeasuredState s = at_rest();
  Eigen::Vector3d frozen;
  for (int64_t t = 0; t <= 299000; t += 1000) {
    // LF swings from 50 to 250 ms; its target is frozen for the last 20 %, from 210 ms on.
    if (t > 215000) s.trunk_velocity.x() = 0.5;  // a late push moves the target no more
    const LocomotionOutput& o = p.update(t, s);
    if (t == 215000) frozen = o.touch_down[1];
    if (t > 215000 && t < 250000) {
      EXPECT_EQ(o.touch_down[1], frozen) << t;
    }
    if (t == 150000) {
      const double before = o.touch_down[1].x();
      s.trunk_velocity.x() = 0.5;  // mid-swing the target still follows the error
      EXPECT_GT(p.update(t, s).touch_down[1].x(), before + 0.05);
      s.trunk_velocity.x() = 0.0;
    }
  }
}

// A trunk off its reference's position is stepped back to it: the placement steps for the
// velocity K e, K = position_loop.gain_per_step / (period / 2) = 1 1/s here, at most
// position_loop.max_velocity; and the trunk reference is the stepping reference: the measured
// position, moving at that velocity.
TEST(LocomotionPlanner, ATrunkOffItsReferenceIsSteppedBack) {
  for (const double behind : {0.1, 1.0}) {
    LocomotionPlanner p(config(), 300);
    p.request_gait(GaitType::kTrot, 0.5, 0.6, 0);
    MeasuredState s = at_rest();
    s.trunk_position.x() -= behind;  // the reference stays at the origin
    s.com = s.trunk_position;
    for (int64_t t = 0; t <= 150000; t += 1000) p.update(t, s);  // LF mid-swing
    const LocomotionOutput& o = p.output();
    ASSERT_FALSE(o.gait.feet[1].stance);
    FootholdInputs in;
    in.trunk_position = s.trunk_position;
    in.com = s.com;
    in.velocity_command = Eigen::Vector3d(std::min(1.0 * behind, 0.3), 0, 0);
    in.nominal_offset = config().nominal_offset[1];
    in.time_to_touchdown = o.gait.feet[1].time_left;
    in.stance_duration = 0.3;
    in.ground_height = 0.02;
    EXPECT_NEAR((o.touch_down[1] - foothold(in, config().foothold)).norm(), 0, 1e-12) << behind;
    // Stepping for a velocity towards the reference puts the foot behind the centre of mass,
    // which then falls forward over it.
    EXPECT_LT(o.touch_down[1].x(), s.trunk_position.x() + 0.24) << behind;
    EXPECT_NEAR(o.trunk.position.x(), s.trunk_position.x(), 1e-12) << behind;
    EXPECT_NEAR(o.trunk.velocity.x(), std::min(1.0 * behind, 0.3), 1e-12) << behind;
    EXPECT_NEAR(o.commanded.position.x(), 0.0, 1e-12) << behind;  // the command's stays
  }
}

// Standing, the trunk reference is the command's: the stance holds the position itself.
TEST(LocomotionPlanner, StandingKeepsTheCommandedReference) {
  LocomotionPlanner p(config(), 300);
  MeasuredState s = at_rest();
  s.trunk_position.x() -= 0.1;
  const LocomotionOutput& o = p.update(0, s);
  EXPECT_NEAR(o.trunk.position.x(), 0.0, 1e-12);
  EXPECT_NEAR(o.trunk.velocity.x(), 0.0, 1e-12);
}

TEST(LocomotionPlanner, StanceForceCapsHandTheLoadOver) {
  LocomotionPlanner p(config(), 300);
  p.request_gait(GaitType::kTrot, 0.5, 0.6, 0);
  const MeasuredState s = at_rest();
  // At 50 ms LF, RH lift off: their cap is 0, RF and LH's full.
  const LocomotionOutput& o = p.update(50000, s);
  EXPECT_NEAR(o.force_cap[0], 300, 1e-9);
  EXPECT_NEAR(o.force_cap[1], 0, 1e-9);
}

}  // namespace
}  // namespace qm::gait
