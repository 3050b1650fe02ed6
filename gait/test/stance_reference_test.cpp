#include "qm/gait/stance_reference.hpp"

#include <gtest/gtest.h>

namespace qm::gait {
namespace {

GaitState trot() {
  GaitState g;
  g.gait = GaitType::kTrot;
  g.period = 0.5;
  g.duty = 0.6;
  return g;
}

TEST(StanceReference, StandingIsTheCommandsAndTrottingTheSteppingReference) {
  StanceReference s;
  TrunkReference c;
  c.position = Eigen::Vector3d(0, 0, 0.375);
  const Eigen::Vector3d measured(-0.1, 0.02, 0.37);
  EXPECT_EQ(s.update(c, GaitState{}, measured, 0).position, c.position);
  const TrunkReference r = s.update(c, trot(), measured, 1000);
  EXPECT_EQ(r.position, Eigen::Vector3d(-0.1, 0.02, 0.375));
  EXPECT_NEAR(r.velocity.x(), 0.1, 1e-12);  // K = 0.25 / 0.25 s = 1 1/s
  EXPECT_NEAR(r.velocity.y(), -0.02, 1e-12);
}

// When a trot ends 0.1 m off its reference, the stand's reference starts where the trunk is and
// reaches the command's after 1 / K = 1 s, without a jump in position on any tick.
TEST(StanceReference, AStandAfterATrotBlendsBackWithoutAJump) {
  StanceReference s;
  TrunkReference c;
  c.position = Eigen::Vector3d(0, 0, 0.375);
  const Eigen::Vector3d measured(-0.1, 0, 0.37);
  TrunkReference last = s.update(c, trot(), measured, 0);
  double max_step = 0;
  for (int64_t t = 1000; t <= 1200000; t += 1000) {
    const TrunkReference r = s.update(c, GaitState{}, measured, t);
    max_step = std::max(max_step, (r.position - last.position).norm());
    if (t == 1000) {
      EXPECT_NEAR(r.position.x(), -0.1, 1e-12);
    }
    if (t == 501000) {
      EXPECT_NEAR(r.position.x(), -0.05, 1e-3);  // half way at half the time
    }
    last = r;
  }
  EXPECT_LT(max_step, 0.1 * 1.5 / 1000 + 1e-9);  // the smoothstep's steepest slope, 1.5 / s
  EXPECT_EQ(last.position, c.position);
  EXPECT_EQ(last.velocity, c.velocity);
}

TEST(StanceReference, ANonFiniteMeasurementLeavesTheCommandsReference) {
  StanceReference s;
  TrunkReference c;
  c.position = Eigen::Vector3d(1, 2, 0.375);
  const Eigen::Vector3d bad(NAN, 0, 0.37);
  EXPECT_EQ(s.update(c, trot(), bad, 0).position, c.position);
  EXPECT_EQ(s.update(c, GaitState{}, bad, 1000).position, c.position);  // and no blend
}

}  // namespace
}  // namespace qm::gait
