#include "qm/gait/foothold.hpp"

#include <cmath>

#include <gtest/gtest.h>

namespace qm::gait {
namespace {

FootholdInputs standing_still() {
  FootholdInputs in;
  in.trunk_position = Eigen::Vector3d(1.0, 2.0, 0.37);
  in.com = in.trunk_position;
  in.nominal_offset = Eigen::Vector2d(0.24, -0.13);
  in.time_to_touchdown = 0.1;
  in.stance_duration = 0.3;
  in.ground_height = 0.02;
  return in;
}

TEST(Foothold, AtRestUnderTheHip) {
  const Eigen::Vector3d p = foothold(standing_still());
  EXPECT_NEAR(p.x(), 1.24, 1e-12);
  EXPECT_NEAR(p.y(), 1.87, 1e-12);
  EXPECT_NEAR(p.z(), 0.02, 1e-12);
}

TEST(Foothold, ShiftsWithTheCentreOfMass) {
  FootholdInputs in = standing_still();
  in.com.x() += 0.04;  // the arm ahead
  EXPECT_NEAR(foothold(in).x(), 1.28, 1e-12);
}

TEST(Foothold, CommandedVelocityPlacesAheadByHalfTheStance) {
  FootholdInputs in = standing_still();
  in.velocity_command = Eigen::Vector3d(0.3, 0, 0);
  in.velocity = in.velocity_command;  // no error: no correction
  // Trunk travel to touch-down 0.03, plus T_st / 2 * v = 0.045.
  EXPECT_NEAR(foothold(in).x(), 1.24 + 0.03 + 0.045, 1e-12);
}

// The step k e that stops a velocity error e within one stance of the linear inverted pendulum
// x'' = w^2 (x - p): simulated here by its closed form, not by the formula under test.
TEST(Foothold, CapturePointStepStopsTheErrorWithinOneStance) {
  FootholdInputs in = standing_still();
  in.time_to_touchdown = 0.0;
  in.velocity = Eigen::Vector3d(0.2, 0, 0);  // pushed forward, commanded to stand
  const double step = foothold(in).x() - 1.24;
  const double w = std::sqrt(9.81 / (0.37 - 0.02)), T = in.stance_duration;
  // x(0) - p = -step, x'(0) = 0.2: the velocity at lift-off.
  const double v_liftoff = -step * w * std::sinh(w * T) + 0.2 * std::cosh(w * T);
  EXPECT_NEAR(v_liftoff, 0.0, 1e-12);
  EXPECT_GT(step, 0.2 / w);  // further than the instantaneous capture point: a finite stance
}

// The whole step off the nominal point stays within the leg's reach, and a foot goes inward no
// further than the trunk's midline, so that a left and a right foot cannot cross.
TEST(Foothold, TheStepStaysWithinTheLegsReach) {
  FootholdInputs in = standing_still();  // a right foot: nominal y -0.13
  in.time_to_touchdown = 0.0;
  in.velocity = Eigen::Vector3d(5.0, 0, 0);
  EXPECT_NEAR(foothold(in).x(), 1.24 + 0.28, 1e-12);
  in.velocity = Eigen::Vector3d(-5.0, 0, 0);
  EXPECT_NEAR(foothold(in).x(), 1.24 - 0.28, 1e-12);
  in.velocity = Eigen::Vector3d(0, -5.0, 0);  // outward
  EXPECT_NEAR(foothold(in).y(), 1.87 - 0.28, 1e-12);
  in.velocity = Eigen::Vector3d(0, 5.0, 0);  // inward: to the midline, y = 2.0
  EXPECT_NEAR(foothold(in).y(), 2.0, 1e-12);
  in.com.y() -= 0.05;  // the centre of mass's share is inside the same limit
  EXPECT_NEAR(foothold(in).y(), 2.0, 1e-12);
  // A left foot: inward is -y, to the midline; outward +y by the reach.
  in = standing_still();
  in.time_to_touchdown = 0.0;
  in.nominal_offset = Eigen::Vector2d(0.24, 0.13);
  in.velocity = Eigen::Vector3d(0, -5.0, 0);
  EXPECT_NEAR(foothold(in).y(), 2.0, 1e-12);
  in.velocity = Eigen::Vector3d(0, 5.0, 0);
  EXPECT_NEAR(foothold(in).y(), 2.13 + 0.28, 1e-12);
  // Turned a quarter: the limits are the heading frame's. Trunk x is world y; the right foot's
  // nominal point is at world (+0.13, +0.24); inward is world -x, to the midline x = 1.0.
  in = standing_still();
  in.time_to_touchdown = 0.0;
  in.trunk_yaw = M_PI / 2;
  in.velocity = Eigen::Vector3d(-5.0, 5.0, 0);
  const Eigen::Vector3d p = foothold(in);
  EXPECT_NEAR(p.x(), 1.0, 1e-12);  // on the midline, and along it within the disc
  EXPECT_NEAR(p.y(), 2.24 + std::sqrt(0.28 * 0.28 - 0.13 * 0.13), 1e-12);
}

// The reach is a length, not a box: a diagonal step is no longer than a straight one.
TEST(Foothold, ADiagonalStepIsNoLongerThanTheReach) {
  FootholdInputs in = standing_still();  // a right foot: nominal point (1.24, 1.87)
  in.time_to_touchdown = 0.0;
  in.velocity = Eigen::Vector3d(5.0, -5.0, 0);  // forward and outward
  const Eigen::Vector3d p = foothold(in);
  EXPECT_NEAR(std::hypot(p.x() - 1.24, p.y() - 1.87), 0.28, 1e-12);
  EXPECT_GT(p.x() - 1.24, 0.15);   // in the direction asked for,
  EXPECT_LT(p.y() - 1.87, -0.15);  // not clamped per axis to (0.28, -0.28)
  // Inward, the disc's nearest point where it is on this side of the midline (not the chord):
  // a step mostly forward and a little inward keeps its direction.
  in.velocity = Eigen::Vector3d(5.0, 1.0, 0);
  const Eigen::Vector3d r = foothold(in);
  EXPECT_NEAR(std::hypot(r.x() - 1.24, r.y() - 1.87), 0.28, 1e-12);
  EXPECT_LT(r.y(), 2.0 - 1e-3);  // short of the midline
  // A left foot (nominal point (1.24, 2.13)), the mirror: inward is -y.
  FootholdInputs left = standing_still();
  left.time_to_touchdown = 0.0;
  left.nominal_offset = Eigen::Vector2d(0.24, 0.13);
  left.velocity = Eigen::Vector3d(5.0, -1.0, 0);
  const Eigen::Vector3d l = foothold(left);
  EXPECT_NEAR(std::hypot(l.x() - 1.24, l.y() - 2.13), 0.28, 1e-12);
  EXPECT_NEAR(l.y() - 2.13, -(r.y() - 1.87), 1e-12);
  in.velocity = Eigen::Vector3d(0.1, -0.1, 0);  // a short step stays short
  const Eigen::Vector3d q = foothold(in);
  EXPECT_LT(std::hypot(q.x() - 1.24, q.y() - 1.87), 0.28);
}

TEST(Foothold, AMovingTrunkIsCaughtWhereItWillBeAtTouchDown) {
  FootholdInputs in = standing_still();
  in.velocity = Eigen::Vector3d(0.0, -0.4, 0);  // drifting sideways, commanded to stand
  const double at_now = foothold(in).y();
  in.time_to_touchdown = 0.15;
  EXPECT_NEAR(foothold(in).y() - at_now, -0.4 * (0.15 - 0.1), 1e-12);
}

TEST(Foothold, TurningCarriesTheHipAround) {
  FootholdInputs in = standing_still();
  in.yaw_rate_command = 0.5;
  in.time_to_touchdown = 0.0;
  in.stance_duration = 0.0;
  // No time to touch-down and no stance: the hip point itself.
  EXPECT_NEAR(foothold(in).x(), 1.24, 1e-12);
  in.stance_duration = 0.3;
  // v_hip = w x r = 0.5 * (0.13, 0.24): ahead along it by 0.15 s.
  const Eigen::Vector3d p = foothold(in);
  EXPECT_NEAR(p.x(), 1.24 + 0.15 * 0.5 * 0.13, 1e-12);
  EXPECT_NEAR(p.y(), 1.87 + 0.15 * 0.5 * 0.24, 1e-12);
}

}  // namespace
}  // namespace qm::gait
