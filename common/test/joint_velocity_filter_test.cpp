#include "qm/common/joint_velocity_filter.hpp"

#include <array>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace qm {
namespace {

TEST(JointVelocityFilter, StartsOnTheFirstSampleAndFollowsAStepWithItsTimeConstant) {
  JointVelocityFilter<2> f(50.0, 0.001);
  EXPECT_NEAR(f.gain(), 1.0 - std::exp(-2.0 * M_PI * 50.0 * 0.001), 1e-15);
  std::array<double, 2> v{0.5, -1.0};
  f.apply(v);
  EXPECT_EQ(v[0], 0.5);  // no start-up transient from zero
  EXPECT_EQ(v[1], -1.0);
  // A step of 1 from 0.5: after one time constant 1 / (2 pi 50) = 3.18 ms, 63 % of the way.
  const int ticks = 1000;
  std::array<double, 2> y{};
  for (int k = 0; k < ticks; ++k) {
    y = {1.5, -1.0};
    f.apply(y);
    if (k + 1 == 3) {
      EXPECT_NEAR(y[0], 0.5 + (1 - std::exp(-3.0 * 0.001 * 2 * M_PI * 50)), 1e-12);
    }
  }
  EXPECT_NEAR(y[0], 1.5, 1e-12);
  EXPECT_EQ(y[1], -1.0);
}

TEST(JointVelocityFilter, DividesWhiteNoiseAsTheFirstOrderFormulaSays) {
  // Variance ratio of y = y + a (x - y) on white noise: a / (2 - a).
  JointVelocityFilter<1> f(50.0, 0.001);
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  double sum2 = 0;
  const int count = 200000;
  for (int k = 0; k < count; ++k) {
    std::array<double, 1> v{n(rng)};
    f.apply(v);
    sum2 += v[0] * v[0];
  }
  const double a = f.gain();
  EXPECT_NEAR(sum2 / count, a / (2 - a), 0.01);
}

TEST(JointVelocityFilter, ANonFiniteSamplePassesAndLeavesTheStateAlone) {
  JointVelocityFilter<1> f(50.0, 0.001);
  std::array<double, 1> v{1.0};
  f.apply(v);
  v = {NAN};
  f.apply(v);
  EXPECT_TRUE(std::isnan(v[0]));  // the caller's finiteness check must see it
  v = {2.0};
  f.apply(v);
  EXPECT_NEAR(v[0], 1.0 + f.gain(), 1e-15);  // it went on from 1.0: neither NaN nor a restart
}

TEST(JointVelocityFilter, FiltersOnlyItsNJointsFromFirst) {
  JointVelocityFilter<2> f(50.0, 0.001);
  std::array<double, 4> v{1.0, 1.0, 1.0, 1.0};
  f.apply(v, 1);
  v = {2.0, 2.0, 2.0, 2.0};
  f.apply(v, 1);
  EXPECT_EQ(v[0], 2.0);
  EXPECT_NEAR(v[1], 1.0 + f.gain(), 1e-15);
  EXPECT_NEAR(v[2], 1.0 + f.gain(), 1e-15);
  EXPECT_EQ(v[3], 2.0);
}

TEST(JointVelocityFilter, CutoffZeroPassesEverySampleUnchanged) {
  JointVelocityFilter<1> f(0.0, 0.001);
  for (double x : {0.1, 0.7, 0.3, -2.0 / 3.0, 1e-300}) {
    std::array<double, 1> v{x};
    f.apply(v);
    EXPECT_EQ(v[0], x);
  }
}

}  // namespace
}  // namespace qm
