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

TEST(Foothold, CapturePointStepsIntoTheError) {
  FootholdInputs in = standing_still();
  in.velocity = Eigen::Vector3d(0.2, 0, 0);  // pushed forward, commanded to stand
  const double k = std::sqrt((0.37 - 0.02) / 9.81);
  EXPECT_NEAR(foothold(in).x(), 1.24 + k * 0.2, 1e-12);
  in.velocity.x() = 5.0;  // clamped
  EXPECT_NEAR(foothold(in).x(), 1.24 + 0.12, 1e-12);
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
