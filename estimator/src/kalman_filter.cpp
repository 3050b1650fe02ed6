#include "qm/estimator/kalman_filter.hpp"

#include <cmath>

#include <Eigen/Cholesky>

namespace qm::estimator {

void LegKinematicsKF::reset() {
  x_.setZero();
  P_ = StateMatrix::Identity();
}

void LegKinematicsKF::initialize(const Eigen::Vector3d& p, const std::array<Eigen::Vector3d, 4>& r,
                                 double position_stddev, double velocity_stddev, double foot_stddev,
                                 const Eigen::Vector3d& v) {
  x_.setZero();
  x_.segment<3>(0) = p;
  x_.segment<3>(3) = v;
  for (int i = 0; i < 4; ++i) x_.segment<3>(6 + 3 * i) = p + r[i];
  P_.setZero();
  P_.block<3, 3>(0, 0).diagonal().setConstant(position_stddev * position_stddev);
  P_.block<3, 3>(3, 3).diagonal().setConstant(velocity_stddev * velocity_stddev);
  // The feet are as uncertain as the trunk plus their own kinematic uncertainty, and correlated
  // with it (s_i = p + r_i).
  for (int i = 0; i < 4; ++i) {
    const int k = 6 + 3 * i;
    P_.block<3, 3>(k, k).diagonal().setConstant(position_stddev * position_stddev + foot_stddev * foot_stddev);
    P_.block<3, 3>(k, 0).diagonal().setConstant(position_stddev * position_stddev);
    P_.block<3, 3>(0, k).diagonal().setConstant(position_stddev * position_stddev);
    for (int j = 0; j < 4; ++j) {
      if (j == i) continue;
      P_.block<3, 3>(k, 6 + 3 * j).diagonal().setConstant(position_stddev * position_stddev);
    }
  }
}

void LegKinematicsKF::predict(double dt, const Eigen::Vector3d& a, const std::array<bool, 4>& stance) {
  if (!(dt > 0)) return;
  // x+ = F x + B a, F = [I T I 0; 0 I 0; 0 0 I].
  x_.segment<3>(0) += dt * x_.segment<3>(3) + 0.5 * dt * dt * a;
  x_.segment<3>(3) += dt * a;
  // P+ = F P F^T + Q, written on blocks (F is identity but for the p-v coupling).
  // Rows: p' = p + T v. First P F^T (columns), then F (P F^T) (rows).
  P_.block<3, kStateDim>(0, 0) += dt * P_.block<3, kStateDim>(3, 0);
  P_.block<kStateDim, 3>(0, 0) += dt * P_.block<kStateDim, 3>(0, 3);
  // Q: white acceleration of density q_a: [T^3/3 T^2/2; T^2/2 T] q_a^2 per axis.
  const double qa = noise_.process_accel_noise_density * noise_.process_accel_noise_density;
  P_.block<3, 3>(0, 0).diagonal().array() += qa * dt * dt * dt / 3.0;
  P_.block<3, 3>(0, 3).diagonal().array() += qa * dt * dt / 2.0;
  P_.block<3, 3>(3, 0).diagonal().array() += qa * dt * dt / 2.0;
  P_.block<3, 3>(3, 3).diagonal().array() += qa * dt;
  for (int i = 0; i < 4; ++i) {
    const double q = stance[i] ? noise_.process_stance_foot_noise_density : noise_.process_swing_foot_noise_density;
    P_.block<3, 3>(6 + 3 * i, 6 + 3 * i).diagonal().array() += q * q * dt;
  }
  P_ = 0.5 * (P_ + P_.transpose());
}

void LegKinematicsKF::inflate_velocity(double var) {
  if (var > 0) P_.block<3, 3>(3, 3).diagonal().array() += var;
}

bool LegKinematicsKF::update_foot(int foot, const Eigen::Vector3d& r, const Eigen::Vector3d& vf,
                                  double velocity_stddev) {
  if (foot < 0 || foot > 3 || !r.allFinite() || !vf.allFinite()) return false;
  constexpr int kMaxRows = 7;
  const bool height = noise_.measurement_foot_height_stddev > 0;
  const int k = 6 + 3 * foot;
  Eigen::Matrix<double, kMaxRows, kStateDim> H = Eigen::Matrix<double, kMaxRows, kStateDim>::Zero();
  Eigen::Matrix<double, kMaxRows, 1> z = Eigen::Matrix<double, kMaxRows, 1>::Zero();
  Eigen::Matrix<double, kMaxRows, 1> rdiag = Eigen::Matrix<double, kMaxRows, 1>::Ones();
  H.block<3, 3>(0, 0) = -Eigen::Matrix3d::Identity();
  H.block<3, 3>(0, k) = Eigen::Matrix3d::Identity();
  z.segment<3>(0) = r;
  rdiag.segment<3>(0).setConstant(noise_.measurement_kinematic_position_stddev *
                                  noise_.measurement_kinematic_position_stddev);
  const double sv = velocity_stddev > 0 ? velocity_stddev : noise_.measurement_kinematic_velocity_stddev;
  if (sv > 0) {
    H.block<3, 3>(3, 3) = Eigen::Matrix3d::Identity();
    z.segment<3>(3) = vf;
    rdiag.segment<3>(3).setConstant(sv * sv);
  }
  if (height) {
    H(6, k + 2) = 1.0;
    z[6] = noise_.measurement_foot_height;
    rdiag[6] = noise_.measurement_foot_height_stddev * noise_.measurement_foot_height_stddev;
  }
  // A disabled measurement keeps a zero row of H with noise 1: a decoupled dummy that changes nothing.
  const Eigen::Matrix<double, kMaxRows, 1> innovation = z - H * x_;
  const Eigen::Matrix<double, kMaxRows, kStateDim> HP = H * P_;
  Eigen::Matrix<double, kMaxRows, kMaxRows> S = HP * H.transpose();
  S.diagonal() += rdiag;
  Eigen::LLT<Eigen::Matrix<double, kMaxRows, kMaxRows>> llt(S);
  if (llt.info() != Eigen::Success) return false;
  // K = P H^T S^-1 = (S^-1 H P)^T.
  const Eigen::Matrix<double, kStateDim, kMaxRows> K = llt.solve(HP).transpose();
  if (!K.allFinite()) return false;
  x_ += K * innovation;
  // Joseph form: P = (I - K H) P (I - K H)^T + K R K^T.
  StateMatrix IKH = StateMatrix::Identity() - K * H;
  P_ = IKH * P_ * IKH.transpose() + K * rdiag.asDiagonal() * K.transpose();
  P_ = 0.5 * (P_ + P_.transpose());
  return true;
}

}  // namespace qm::estimator
