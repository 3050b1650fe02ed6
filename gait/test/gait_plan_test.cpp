#include "qm/gait/gait_plan.hpp"

#include <cmath>

#include <gtest/gtest.h>

namespace qm::gait {
namespace {

constexpr int64_t kSec = 1000000;
enum { RF, LF, RH, LH };

TEST(GaitPlan, StandsUntilAsked) {
  GaitPlan plan;
  const GaitState g = plan.at(5 * kSec);
  EXPECT_EQ(g.gait, GaitType::kStand);
  for (const FootPhase& f : g.feet) {
    EXPECT_TRUE(f.stance);
    EXPECT_EQ(f.time_left, kForever);
  }
}

TEST(GaitPlan, TrotStartsAtTheRequestWithRfLhInStance) {
  GaitPlan plan;
  EXPECT_EQ(plan.request(GaitType::kTrot, 0.5, 0.6, 2 * kSec), 2 * kSec);
  // 10 ms in: RF, LH stance (local 0.02); LF, RH stance until local 0.6 (their local is 0.52).
  GaitState g = plan.at(2 * kSec + 10000);
  EXPECT_EQ(g.gait, GaitType::kTrot);
  for (int f : {RF, LF, RH, LH}) EXPECT_TRUE(g.feet[f].stance) << f;
  EXPECT_NEAR(g.feet[LF].time_left, 0.04, 1e-9);
  EXPECT_NEAR(g.feet[RF].time_left, 0.29, 1e-9);
  // LF and RH had stood before the trot: their stance began long before.
  EXPECT_GT(g.feet[LF].time_in, 1.0);
  // 50 ms in (local 0.6): LF, RH lift off for a swing of 0.2 s.
  g = plan.at(2 * kSec + 50000);
  EXPECT_FALSE(g.feet[LF].stance);
  EXPECT_FALSE(g.feet[RH].stance);
  EXPECT_TRUE(g.feet[RF].stance);
  EXPECT_NEAR(g.feet[LF].duration, 0.2, 1e-9);
  EXPECT_NEAR(g.feet[LF].progress(), 0.0, 1e-9);
  // 250 ms in: LF, RH touch down (local 0); RF, LH stay in stance until 300 ms.
  g = plan.at(2 * kSec + 250000);
  EXPECT_TRUE(g.feet[LF].stance);
  EXPECT_NEAR(g.feet[LF].time_in, 0.0, 1e-9);
  EXPECT_NEAR(g.feet[RF].time_left, 0.05, 1e-9);
}

TEST(GaitPlan, AlwaysOneDiagonalPairOnTheGround) {
  GaitPlan plan;
  plan.request(GaitType::kTrot, 0.45, 0.6, 1 * kSec);
  for (int64_t t = kSec; t < 4 * kSec; t += 1000) {
    const GaitState g = plan.at(t);
    EXPECT_TRUE((g.feet[RF].stance && g.feet[LH].stance) || (g.feet[LF].stance && g.feet[RH].stance)) << t;
    EXPECT_EQ(g.feet[RF].stance, g.feet[LH].stance) << t;
    EXPECT_EQ(g.feet[LF].stance, g.feet[RH].stance) << t;
  }
}

TEST(GaitPlan, StandBeginsAtTheNextTouchDown) {
  GaitPlan plan;
  plan.request(GaitType::kTrot, 0.5, 0.6, 0);
  // Asked at 1.30 s (phase 0.6): the next touch-down is LF, RH at phase 1.0 -> 1.5 s... LF, RH's
  // local phase 0 is at cycle phase 0.5, i.e. 1.25 s and 1.75 s; RF, LH's at 1.5 s. So 1.5 s.
  const int64_t start = plan.request(GaitType::kStand, 0, 0, 1300000);
  EXPECT_EQ(start, 1500000);
  EXPECT_EQ(plan.gait_at(1499999), GaitType::kTrot);
  const GaitState g = plan.at(1500000);
  EXPECT_EQ(g.gait, GaitType::kStand);
  for (const FootPhase& f : g.feet) EXPECT_TRUE(f.stance);
  // RF just touched down; LF has been down since 1.25 s.
  EXPECT_NEAR(g.feet[RF].time_in, 0.0, 1e-9);
  EXPECT_NEAR(g.feet[LF].time_in, 0.25, 1e-9);
  // A stance that the stand keeps has no end.
  EXPECT_EQ(plan.at(1450000).feet[LF].time_left, kForever);
}

TEST(GaitPlan, ALaterRequestReplacesOneNotBegun) {
  GaitPlan plan;
  plan.request(GaitType::kTrot, 0.5, 0.6, 2 * kSec);
  plan.request(GaitType::kStand, 0, 0, 1 * kSec);  // before the trot began: no trot at all
  EXPECT_EQ(plan.gait_at(3 * kSec), GaitType::kStand);
  EXPECT_EQ(plan.at(3 * kSec).feet[LF].time_left, kForever);
}

TEST(GaitPlan, AStanceBeforeAPlannedTrotKnowsItsLiftOff) {
  GaitPlan plan;
  plan.request(GaitType::kTrot, 0.5, 0.6, 2 * kSec);
  // 10 ms before the trot: LF lifts off at 2.05 s, RF at 2.30 s.
  const GaitState g = plan.at(2 * kSec - 10000);
  EXPECT_NEAR(g.feet[LF].time_left, 0.06, 1e-9);
  EXPECT_NEAR(g.feet[RF].time_left, 0.31, 1e-9);
}

TEST(GaitPlan, RefusesBadDutyAndPeriod) {
  GaitPlan plan;
  EXPECT_THROW(plan.request(GaitType::kTrot, 0.5, 0.5, 0), std::invalid_argument);
  EXPECT_THROW(plan.request(GaitType::kTrot, 0.0, 0.6, 0), std::invalid_argument);
  EXPECT_THROW(plan.request(GaitType::kTrot, std::nan(""), 0.6, 0), std::invalid_argument);
}

TEST(ForceCap, RampsSmoothlyAtBothEnds) {
  FootPhase f;
  f.stance = true;
  f.time_in = 0.0;
  f.time_left = 1.0;
  EXPECT_DOUBLE_EQ(force_cap(f, 300, 0.02), 0.0);
  f.time_in = 0.01;
  EXPECT_NEAR(force_cap(f, 300, 0.02), 150.0, 1e-9);
  f.time_in = 0.5;
  EXPECT_DOUBLE_EQ(force_cap(f, 300, 0.02), 300.0);
  f.time_left = 0.001;
  EXPECT_LT(force_cap(f, 300, 0.02), 300.0 * 0.01);
  f.stance = false;
  EXPECT_DOUBLE_EQ(force_cap(f, 300, 0.02), 0.0);
  // No step: over a whole trot the cap changes by at most a bounded amount per tick.
  GaitPlan plan;
  plan.request(GaitType::kTrot, 0.5, 0.6, 0);
  double last = force_cap(plan.at(0).feet[LF], 300, 0.02);
  for (int64_t t = 1000; t < 2 * kSec; t += 1000) {
    const double now = force_cap(plan.at(t).feet[LF], 300, 0.02);
    EXPECT_LT(std::abs(now - last), 300 * 1.5 * 0.001 / 0.02 + 1e-9) << t;
    last = now;
  }
}

}  // namespace
}  // namespace qm::gait
