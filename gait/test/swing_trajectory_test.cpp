#include "qm/gait/swing_trajectory.hpp"

#include <gtest/gtest.h>

namespace qm::gait {
namespace {

const Eigen::Vector3d kP0(0.1, 0.2, 0.02), kP1(0.2, 0.15, 0.03);

TEST(SwingTrajectory, StartsAndEndsAtRest) {
  for (double t : {0.0, 0.2}) {
    const SwingPoint p = swing_point(kP0, kP1, 0.08, 0.2, t);
    EXPECT_NEAR((p.position - (t == 0 ? kP0 : kP1)).norm(), 0, 1e-12);
    EXPECT_NEAR(p.velocity.norm(), 0, 1e-12);
    EXPECT_NEAR(p.acceleration.norm(), 0, 1e-9);
  }
}

TEST(SwingTrajectory, ApexAtMidSwing) {
  const SwingPoint p = swing_point(kP0, kP1, 0.08, 0.2, 0.1);
  EXPECT_NEAR(p.position.z(), 0.5 * (kP0.z() + kP1.z()) + 0.08, 1e-12);
  EXPECT_NEAR(p.position.x(), 0.15, 1e-12);
}

TEST(SwingTrajectory, DerivativesMatchFiniteDifferences) {
  const double h = 1e-6;
  for (double t : {0.03, 0.07, 0.11, 0.17}) {
    const SwingPoint a = swing_point(kP0, kP1, 0.08, 0.2, t), b = swing_point(kP0, kP1, 0.08, 0.2, t + h);
    EXPECT_NEAR(((b.position - a.position) / h - a.velocity).norm(), 0, 1e-4) << t;
    EXPECT_NEAR(((b.velocity - a.velocity) / h - a.acceleration).norm(), 0, 1e-2) << t;
  }
}

}  // namespace
}  // namespace qm::gait
