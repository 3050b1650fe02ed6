// LegKinematicsKF on synthetic data: a trunk moving on a known trajectory above four fixed
// feet, measured with Gaussian noise of the configured size.
#include <cmath>
#include <random>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "qm/estimator/kalman_filter.hpp"

namespace {

using namespace qm::estimator;

struct Synthetic {
  // Trunk: p(t) = p0 + A sin(w t), feet fixed at the corners below it.
  Eigen::Vector3d p0{0.1, -0.2, 0.37}, A{0.05, 0.03, 0.02};
  double w = 3.0;
  std::array<Eigen::Vector3d, 4> feet{Eigen::Vector3d(0.24, -0.14, 0.0265), Eigen::Vector3d(0.24, 0.14, 0.0265),
                                      Eigen::Vector3d(-0.24, -0.14, 0.0265), Eigen::Vector3d(-0.24, 0.14, 0.0265)};
  Eigen::Vector3d p(double t) const { return p0 + A * std::sin(w * t); }
  Eigen::Vector3d v(double t) const { return A * w * std::cos(w * t); }
  Eigen::Vector3d a(double t) const { return -A * w * w * std::sin(w * t); }
};

bool is_spd(const StateMatrix& P) {
  if ((P - P.transpose()).cwiseAbs().maxCoeff() > 1e-12 * P.cwiseAbs().maxCoeff()) return false;
  Eigen::SelfAdjointEigenSolver<StateMatrix> eig(P);
  return eig.eigenvalues().minCoeff() > 0;
}

TEST(LegKinematicsKF, ConvergesFromAWrongStartAndStaysConsistent) {
  FilterNoise noise;
  LegKinematicsKF kf(noise);
  Synthetic s;
  std::mt19937 rng(7);
  std::normal_distribution<double> n01(0, 1);
  auto gauss3 = [&](double sd) { return Eigen::Vector3d(sd * n01(rng), sd * n01(rng), sd * n01(rng)); };
  std::array<Eigen::Vector3d, 4> r;
  for (int i = 0; i < 4; ++i) r[i] = s.feet[i] - s.p(0);
  // Start 5 cm off in every axis, with a covariance that says so.
  kf.initialize(s.p(0) + Eigen::Vector3d(0.05, -0.05, 0.05), r, 0.05, 0.2, 0.005);
  const double dt = 0.001;
  const std::array<bool, 4> all{true, true, true, true};
  double worst_late = 0, sum_v2 = 0, sum_pvv = 0;
  int late = 0, outside_3sigma = 0;
  for (int k = 1; k <= 5000; ++k) {
    const double t = k * dt;
    kf.predict(dt, s.a(t - dt) + gauss3(noise.process_accel_noise_density / std::sqrt(dt)), all);
    for (int i = 0; i < 4; ++i) {
      kf.update_foot(i, s.feet[i] - s.p(t) + gauss3(noise.measurement_kinematic_position_stddev),
                     s.v(t) + gauss3(noise.measurement_kinematic_velocity_stddev));
    }
    ASSERT_TRUE(kf.state().allFinite());
    if (t > 1.0) {
      const Eigen::Vector3d ep = kf.position() - s.p(t);
      worst_late = std::max(worst_late, ep.cwiseAbs().maxCoeff());
      sum_v2 += (kf.velocity() - s.v(t)).squaredNorm();
      sum_pvv += kf.covariance().block<3, 3>(3, 3).trace();
      ++late;
      for (int j = 0; j < 3; ++j) {
        if (std::abs(ep[j]) > 3 * std::sqrt(kf.covariance()(j, j))) ++outside_3sigma;
      }
    }
  }
  ASSERT_TRUE(is_spd(kf.covariance()));
  // The flat-ground measurement pins z absolutely; x, y are pinned by the feet, whose start
  // error equals the trunk's (s = p + r) -- the horizontal offset is unobservable and remains.
  EXPECT_LT(std::abs(kf.position().z() - s.p(5.0).z()), 0.003);
  // Velocity: the error is what the filter's covariance predicts (within 30%), and small in
  // absolute terms (~0.02 m/s for these noise levels: sqrt(accel_noise * velocity noise density)).
  const double v_rms = std::sqrt(sum_v2 / late), v_pred = std::sqrt(sum_pvv / late);
  EXPECT_LT(v_rms, 0.03);
  EXPECT_NEAR(v_rms / v_pred, 1.0, 0.3) << "predicted " << v_pred;
  // Consistency: the error is inside 3 sigma nearly always.
  EXPECT_LT(outside_3sigma, late * 3 / 100) << "of " << 3 * late;
  std::printf("late worst position error %.4f m, velocity RMS %.4f m/s\n", worst_late, v_rms);
}

TEST(LegKinematicsKF, HorizontalStartErrorIsUnobservableButHeightIsCorrected) {
  // Documents the observability the estimator relies on: with fixed feet, an initial horizontal
  // offset moves trunk and feet together; the ground measurement removes a height offset.
  LegKinematicsKF kf;
  Synthetic s;
  std::array<Eigen::Vector3d, 4> r;
  for (int i = 0; i < 4; ++i) r[i] = s.feet[i] - s.p0;
  kf.initialize(s.p0 + Eigen::Vector3d(0.02, 0, 0.02), r, 0.05, 0.1, 0.005);
  const std::array<bool, 4> all{true, true, true, true};
  for (int k = 0; k < 3000; ++k) {
    kf.predict(0.001, Eigen::Vector3d::Zero(), all);
    for (int i = 0; i < 4; ++i) kf.update_foot(i, r[i], Eigen::Vector3d::Zero());
  }
  EXPECT_NEAR(kf.position().x() - s.p0.x(), 0.02, 1e-3);
  EXPECT_NEAR(kf.position().z(), s.p0.z(), 1e-3);
}

TEST(LegKinematicsKF, CovarianceStaysSpdUnderAnyStancePattern) {
  LegKinematicsKF kf;
  Synthetic s;
  std::array<Eigen::Vector3d, 4> r;
  for (int i = 0; i < 4; ++i) r[i] = s.feet[i] - s.p0;
  kf.initialize(s.p0, r, 0.01, 0.1, 0.005);
  std::mt19937 rng(11);
  for (int k = 0; k < 20000; ++k) {
    std::array<bool, 4> stance;
    const int pattern = (k / 137) % 16;  // every subset of feet, zero and all included
    for (int i = 0; i < 4; ++i) stance[i] = (pattern >> i) & 1;
    kf.predict(0.001, Eigen::Vector3d(0, 0, 0.1), stance);
    for (int i = 0; i < 4; ++i) {
      if (stance[i]) {
        ASSERT_TRUE(kf.update_foot(i, r[i], Eigen::Vector3d::Zero()));
      }
    }
    if (k % 1000 == 999) {
      ASSERT_TRUE(is_spd(kf.covariance())) << "step " << k;
    }
  }
  ASSERT_TRUE(is_spd(kf.covariance()));
}

TEST(LegKinematicsKF, SwingFootUncertaintyGrowsAndStanceFootStaysTight) {
  LegKinematicsKF kf;
  Synthetic s;
  std::array<Eigen::Vector3d, 4> r;
  for (int i = 0; i < 4; ++i) r[i] = s.feet[i] - s.p0;
  kf.initialize(s.p0, r, 0.01, 0.1, 0.005);
  const std::array<bool, 4> three{true, true, true, false};
  for (int k = 0; k < 500; ++k) {
    kf.predict(0.001, Eigen::Vector3d::Zero(), three);
    for (int i = 0; i < 3; ++i) kf.update_foot(i, r[i], Eigen::Vector3d::Zero());
  }
  // Relative to the trunk (what the kinematics observe): var(s_i - p) = P_ss - 2 P_sp + P_pp.
  auto rel_sd = [&](int foot) {
    const StateMatrix& P = kf.covariance();
    const int k = 6 + 3 * foot;
    return std::sqrt(P(k, k) - 2 * P(k, 0) + P(0, 0));
  };
  EXPECT_GT(rel_sd(3), 0.5 * kf.noise().process_swing_foot_noise_density * std::sqrt(0.5));
  EXPECT_LT(rel_sd(0), 0.003);
}

TEST(LegKinematicsKF, NonFiniteMeasurementIsRefusedAndChangesNothing) {
  LegKinematicsKF kf;
  Synthetic s;
  std::array<Eigen::Vector3d, 4> r;
  for (int i = 0; i < 4; ++i) r[i] = s.feet[i] - s.p0;
  kf.initialize(s.p0, r, 0.01, 0.1, 0.005);
  const StateVector x = kf.state();
  const StateMatrix P = kf.covariance();
  EXPECT_FALSE(kf.update_foot(0, Eigen::Vector3d(NAN, 0, 0), Eigen::Vector3d::Zero()));
  EXPECT_FALSE(kf.update_foot(1, r[1], Eigen::Vector3d(0, INFINITY, 0)));
  EXPECT_FALSE(kf.update_foot(7, r[1], Eigen::Vector3d::Zero()));
  EXPECT_EQ(kf.state(), x);
  EXPECT_EQ(kf.covariance(), P);
}

TEST(LegKinematicsKF, PredictionIntegratesTheAccelerationExactly) {
  FilterNoise noise;
  LegKinematicsKF kf(noise);
  std::array<Eigen::Vector3d, 4> r{};
  kf.initialize(Eigen::Vector3d::Zero(), r, 0.01, 0.1, 0.005);
  const std::array<bool, 4> none{};
  for (int k = 0; k < 1000; ++k) kf.predict(0.001, Eigen::Vector3d(1, -2, 0.5), none);
  // Constant acceleration for 1 s: p = a/2, v = a (exact for the discretization used).
  EXPECT_LT((kf.position() - Eigen::Vector3d(0.5, -1, 0.25)).norm(), 1e-9);
  EXPECT_LT((kf.velocity() - Eigen::Vector3d(1, -2, 0.5)).norm(), 1e-9);
}

}  // namespace
