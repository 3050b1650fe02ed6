// LegKinematicsKF on synthetic data: a trunk moving on a known trajectory above four fixed
// feet, measured with Gaussian noise of the configured size.
#include <cmath>
#include <random>
#include <vector>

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

// Symmetric, positive definite on the states in use, and exactly zero on the IMU-error states a
// test leaves off (initial stddev and noise 0: they stay 0 for good): theta and b unless said.
bool is_spd(const StateMatrix& P, bool theta_on = false, bool bias_on = false) {
  if ((P - P.transpose()).cwiseAbs().maxCoeff() > 1e-12 * P.cwiseAbs().maxCoeff()) return false;
  std::vector<int> used;
  for (int i = 0; i < kStateDim; ++i) {
    const bool theta = i >= kThetaIndex && i < kThetaIndex + 3, bias = i >= kAccelBiasIndex;
    if ((theta && !theta_on) || (bias && !bias_on)) {
      if (P.row(i).cwiseAbs().maxCoeff() != 0.0) return false;
    } else {
      used.push_back(i);
    }
  }
  Eigen::MatrixXd Pu(used.size(), used.size());
  for (std::size_t i = 0; i < used.size(); ++i)
    for (std::size_t j = 0; j < used.size(); ++j) Pu(i, j) = P(used[i], used[j]);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(Pu);
  return eig.eigenvalues().minCoeff() > 0;
}

// Every stance foot at the synthetic ground height (FilterNoise's default, no compliance).
void ground(LegKinematicsKF& kf, const std::array<bool, 4>& stance) {
  const double h = kf.foot_height(0.0);
  kf.update_ground_height(stance, {h, h, h, h});
}

Eigen::Matrix3d rotation(const Eigen::Vector3d& theta) {
  const double a = theta.norm();
  return a > 0 ? Eigen::AngleAxisd(a, theta / a).toRotationMatrix() : Eigen::Matrix3d::Identity();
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
    ground(kf, all);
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
    ground(kf, all);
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
    ground(kf, stance);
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
  std::array<Eigen::Vector3d, 4> r;
  r.fill(Eigen::Vector3d::Zero());
  kf.initialize(Eigen::Vector3d::Zero(), r, 0.01, 0.1, 0.005);
  const std::array<bool, 4> none{};
  for (int k = 0; k < 1000; ++k) kf.predict(0.001, Eigen::Vector3d(1, -2, 0.5), none);
  // Constant acceleration for 1 s: p = a/2, v = a (exact for the discretization used).
  EXPECT_LT((kf.position() - Eigen::Vector3d(0.5, -1, 0.25)).norm(), 1e-9);
  EXPECT_LT((kf.velocity() - Eigen::Vector3d(1, -2, 0.5)).norm(), 1e-9);
}

TEST(LegKinematicsKF, AFootVelocityTheCallerKnowsMovesTheFootState) {
  LegKinematicsKF kf;
  std::array<Eigen::Vector3d, 4> r;
  r.fill(Eigen::Vector3d::Zero());
  kf.initialize(Eigen::Vector3d::Zero(), r, 0.01, 0.1, 0.005);
  const std::array<bool, 4> all{true, true, true, true};
  std::array<Eigen::Vector3d, 4> u{Eigen::Vector3d(0.01, 0, 0), Eigen::Vector3d::Zero(),
                                   Eigen::Vector3d(0, -0.02, 0.001), Eigen::Vector3d::Zero()};
  for (int k = 0; k < 1000; ++k) kf.predict(0.001, Eigen::Vector3d::Zero(), all, nullptr, &u);
  EXPECT_LT((kf.foot(0) - Eigen::Vector3d(0.01, 0, 0)).norm(), 1e-12);
  EXPECT_LT((kf.foot(2) - Eigen::Vector3d(0, -0.02, 0.001)).norm(), 1e-12);
  EXPECT_EQ(kf.foot(1), Eigen::Vector3d::Zero());
}

TEST(LegKinematicsKF, GroundHeightFollowsTheFootsLoad) {
  FilterNoise noise;
  noise.measurement_foot_height = 0.0265;
  noise.measurement_foot_compliance = 5e-5;
  LegKinematicsKF kf(noise);
  EXPECT_DOUBLE_EQ(kf.foot_height(100.0), 0.0265 - 0.005);
  EXPECT_DOUBLE_EQ(kf.foot_height(-30.0), 0.0265);  // a pulling foot does not rise out of the ground
  Synthetic s;
  std::array<Eigen::Vector3d, 4> r;
  for (int i = 0; i < 4; ++i) r[i] = s.feet[i] - s.p0;
  kf.initialize(s.p0, r, 0.01, 0.1, 0.005);
  const std::array<bool, 4> two{true, false, false, true};
  for (int k = 0; k < 2000; ++k) {
    kf.predict(0.001, Eigen::Vector3d::Zero(), two);
    kf.update_ground_height(two, {0.020, 1.0, 1.0, 0.024});  // the swing feet's values are ignored
  }
  EXPECT_NEAR(kf.foot(0).z(), 0.020, 1e-4);
  EXPECT_NEAR(kf.foot(3).z(), 0.024, 1e-4);
  EXPECT_LT(kf.foot(1).z(), 0.5);
  const std::array<bool, 4> none{};
  EXPECT_FALSE(kf.update_ground_height(none, {0, 0, 0, 0}));
}

// The IMU reports its heading with a drift (a gyro offset integrated): after the start the feet,
// which do not move, turn in the trunk frame. The filter's theta recovers the drift, and the
// trunk position stays put; with the IMU's errors not observed (BaseEstimator: fewer than four
// feet in stance) theta is held.
TEST(LegKinematicsKF, TheStanceFeetRecoverAHeadingDrift) {
  for (bool observed : {true, false}) {
    FilterNoise noise;
    noise.process_accel_noise_density = 0.002;
    noise.process_stance_foot_noise_density = 0.0015;
    noise.process_yaw_error_noise_density = 8.2e-3;
    noise.process_tilt_error_noise_density = 4.5e-3;
    LegKinematicsKF kf(noise);
    kf.set_imu_errors_observed(observed);
    Synthetic s;
    std::array<Eigen::Vector3d, 4> r;
    for (int i = 0; i < 4; ++i) r[i] = s.feet[i] - s.p0;
    ImuErrorStddev imu;
    imu.tilt = 0.02;
    imu.yaw = 0.001;
    kf.initialize(s.p0, r, 0.005, 0.05, 0.005, Eigen::Vector3d::Zero(), imu);
    const std::array<bool, 4> all{true, true, true, true};
    const double rate = 0.003;  // rad/s, the data sheet's residual gyro offset
    for (int k = 1; k <= 10000; ++k) {
      const double t = k * 0.001;
      // True rotation = Exp(theta) R_imu with R_true = I: R_imu = Exp(-theta).
      const Eigen::Vector3d theta(0, 0, rate * t);
      const Eigen::Matrix3d R_imu = rotation(-theta);
      ImuSample sample;
      sample.rotation = R_imu;
      sample.specific_force_world = R_imu * Eigen::Vector3d(0, 0, 9.81);  // R_imu f, f = R_true^T g_up
      kf.predict(0.001, sample.specific_force_world + Eigen::Vector3d(0, 0, -9.81), all, &sample);
      for (int i = 0; i < 4; ++i) kf.update_foot(i, R_imu * (s.feet[i] - s.p0), Eigen::Vector3d::Zero());
      ground(kf, all);
    }
    ASSERT_TRUE(is_spd(kf.covariance(), true));
    if (observed) {
      EXPECT_NEAR(kf.orientation_error().z(), rate * 10.0, 0.004);
      EXPECT_LT(kf.orientation_error().head<2>().norm(), 1e-3);
      EXPECT_LT((kf.position() - s.p0).norm(), 0.002);
    } else {
      EXPECT_EQ(kf.orientation_error().z(), 0.0);
    }
  }
}

// An accelerometer offset (trunk frame) with the trunk at rest: integrated, it would carry the
// trunk away at 0.1 m/s^2; the filter's b takes it up and the position stays.
TEST(LegKinematicsKF, AnAccelerometerOffsetIsEstimated) {
  FilterNoise noise;
  noise.process_accel_noise_density = 0.002;
  noise.process_stance_foot_noise_density = 0.0015;
  noise.process_accel_bias_noise_density = 0.044;
  LegKinematicsKF kf(noise);
  Synthetic s;
  std::array<Eigen::Vector3d, 4> r;
  for (int i = 0; i < 4; ++i) r[i] = s.feet[i] - s.p0;
  ImuErrorStddev imu;
  imu.accel_bias = 0.098;
  kf.initialize(s.p0, r, 0.005, 0.05, 0.005, Eigen::Vector3d::Zero(), imu);
  const std::array<bool, 4> all{true, true, true, true};
  const Eigen::Vector3d b(0.1, -0.05, 0.08);
  const Eigen::Matrix3d R = rotation(Eigen::Vector3d(0, 0, 0.7));  // the trunk turned 0.7 rad
  for (int k = 1; k <= 10000; ++k) {
    ImuSample sample;
    sample.rotation = R;
    sample.specific_force_world = R * (R.transpose() * Eigen::Vector3d(0, 0, 9.81) + b);
    kf.predict(0.001, sample.specific_force_world + Eigen::Vector3d(0, 0, -9.81), all, &sample);
    for (int i = 0; i < 4; ++i) kf.update_foot(i, s.feet[i] - s.p0, Eigen::Vector3d::Zero());
    ground(kf, all);
  }
  ASSERT_TRUE(is_spd(kf.covariance(), false, true));
  EXPECT_LT((kf.accel_bias() - b).norm(), 0.01) << kf.accel_bias().transpose();
  EXPECT_LT((kf.position() - s.p0).norm(), 0.002);
  EXPECT_LT(kf.velocity().norm(), 0.002);
}

}  // namespace
