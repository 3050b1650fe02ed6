#include "qm/gait/trunk_reference.hpp"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

namespace qm::gait {
namespace {

TEST(TrunkReference, StraightLineInTheHeadingFrame) {
  TrunkCommand c;
  c.utime = 1000000;
  c.position = Eigen::Vector3d(1, 2, 0.37);
  c.rpy = Eigen::Vector3d(0, 0, M_PI / 2);
  c.velocity = Eigen::Vector2d(0.3, 0.1);
  const TrunkReference r = trunk_reference(c, 3000000);
  // Heading +y: forward is +y, lateral (left) is -x.
  EXPECT_NEAR(r.position.x(), 1 - 0.2, 1e-12);
  EXPECT_NEAR(r.position.y(), 2 + 0.6, 1e-12);
  EXPECT_NEAR(r.position.z(), 0.37, 1e-12);
  EXPECT_NEAR(r.velocity.y(), 0.3, 1e-12);
  EXPECT_NEAR(r.acceleration.norm(), 0.0, 1e-12);
  // Before its utime: the pose at rest.
  const TrunkReference before = trunk_reference(c, 0);
  EXPECT_EQ(before.position, c.position);
  EXPECT_EQ(before.velocity, Eigen::Vector3d::Zero());
}

TEST(TrunkReference, ArcMatchesNumericalIntegration) {
  TrunkCommand c;
  c.rpy.z() = 0.3;
  c.velocity = Eigen::Vector2d(0.4, -0.1);
  c.yaw_rate = 0.5;
  Eigen::Vector2d p = Eigen::Vector2d::Zero();
  const int n = 200000;
  const double T = 2.0, dt = T / n;
  for (int i = 0; i < n; ++i) {
    const double th = 0.3 + 0.5 * (i + 0.5) * dt;
    p += dt * Eigen::Vector2d(0.4 * std::cos(th) + 0.1 * std::sin(th), 0.4 * std::sin(th) - 0.1 * std::cos(th));
  }
  const TrunkReference r = trunk_reference(c, 2000000);
  EXPECT_NEAR(r.position.x(), p.x(), 1e-8);
  EXPECT_NEAR(r.position.y(), p.y(), 1e-8);
  EXPECT_NEAR(r.rpy.z(), 0.3 + 1.0, 1e-12);
  // The velocity is the derivative of the position.
  const TrunkReference r2 = trunk_reference(c, 2000001);
  EXPECT_NEAR((r2.position.x() - r.position.x()) / 1e-6, r.velocity.x(), 1e-5);
  EXPECT_NEAR((r2.velocity.y() - r.velocity.y()) / 1e-6, r.acceleration.y(), 1e-5);
}

// Utimes far apart (a sender's garbage that got this far) give a far reference, not signed
// overflow: the elapsed time is taken in double (UndefinedBehaviorSanitizer found the int64 one).
TEST(TrunkReference, FarApartUtimesDoNotOverflow) {
  TrunkCommand c;
  c.utime = std::numeric_limits<int64_t>::min() + 1;
  c.velocity = Eigen::Vector2d(0.1, 0);
  const TrunkReference r = trunk_reference(c, std::numeric_limits<int64_t>::max());
  EXPECT_TRUE(std::isfinite(r.position.x()));
  EXPECT_GT(r.position.x(), 1e11);  // 0.1 m/s for ~2^64 us
}

TEST(TrunkReference, ContinueWithIsContinuous) {
  TrunkCommand c;
  c.velocity = Eigen::Vector2d(0.3, 0);
  c.yaw_rate = 0.2;
  const TrunkCommand next = continue_with(c, 4000000, Eigen::Vector2d::Zero(), 0.0);
  const TrunkReference a = trunk_reference(c, 4000000), b = trunk_reference(next, 4000000);
  EXPECT_NEAR((a.position - b.position).norm(), 0, 1e-12);
  EXPECT_NEAR(a.rpy.z(), b.rpy.z(), 1e-12);
  EXPECT_EQ(trunk_reference(next, 9000000).position, b.position);  // stopped
}

// The position loop: K (x_ref - x), K = gain / (period / 2), its size clamped along the error.
TEST(TrunkReference, SteppingVelocityCorrectsThePositionWithinItsClamp) {
  TrunkReference r;
  r.velocity = Eigen::Vector3d(0.1, 0, 0);
  const PositionLoop loop;  // 0.25 per step, 0.3 m/s
  const Eigen::Vector3d v = stepping_velocity(r, Eigen::Vector3d(-0.02, 0.01, 0.37), 0.5, loop);
  EXPECT_NEAR(v.x(), 0.1 + 0.02, 1e-12);  // K = 0.25 / 0.25 = 1 1/s
  EXPECT_NEAR(v.y(), -0.01, 1e-12);
  const Eigen::Vector3d far = stepping_velocity(r, Eigen::Vector3d(-3.0, -4.0, 0.37), 0.5, loop);
  EXPECT_NEAR(far.x(), 0.1 + 0.3 * 0.6, 1e-12);
  EXPECT_NEAR(far.y(), 0.3 * 0.8, 1e-12);
  // Standing (period 0): the reference's own velocity.
  EXPECT_NEAR(stepping_velocity(r, Eigen::Vector3d(-3.0, -4.0, 0.37), 0.0, loop).x(), 0.1, 1e-12);
}

TEST(TrunkReference, SteppingReferenceIsTheMeasuredPositionMovingAtTheSteppingVelocity) {
  TrunkReference r;
  r.position = Eigen::Vector3d(1.0, 2.0, 0.375);
  r.rpy = Eigen::Vector3d(0, 0, 0.5);
  r.acceleration = Eigen::Vector3d(0.1, 0.2, 0.3);
  const TrunkReference s = stepping_reference(r, Eigen::Vector3d(0.9, 2.1, 0.3), Eigen::Vector3d(0.2, -0.1, 9.0));
  EXPECT_EQ(s.position, Eigen::Vector3d(0.9, 2.1, 0.375));  // the height stays the reference's
  EXPECT_EQ(s.velocity, Eigen::Vector3d(0.2, -0.1, 0.0));
  EXPECT_EQ(s.acceleration, Eigen::Vector3d(0, 0, 0.3));
  EXPECT_EQ(s.rpy, r.rpy);
}

}  // namespace
}  // namespace qm::gait
