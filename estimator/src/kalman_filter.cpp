#include "qm/estimator/kalman_filter.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include <Eigen/Cholesky>

namespace qm::estimator {

namespace {

// [u]x: the matrix of u x (.).
Eigen::Matrix3d skew(const Eigen::Vector3d& u) {
  Eigen::Matrix3d m;
  m << 0, -u.z(), u.y(), u.z(), 0, -u.x(), -u.y(), u.x(), 0;
  return m;
}

// The columns of the state the prediction's F couples into p and v: v, theta, b.
constexpr int kCoupled = 9;
constexpr std::array<int, kCoupled> kCoupledColumns = {3, 4, 5, 18, 19, 20, 21, 22, 23};

}  // namespace

void LegKinematicsKF::reset() {
  x_.setZero();
  P_ = StateMatrix::Identity();
}

void LegKinematicsKF::initialize(const Eigen::Vector3d& p, const std::array<Eigen::Vector3d, 4>& r,
                                 double position_stddev, double velocity_stddev, double foot_stddev,
                                 const Eigen::Vector3d& v, const ImuErrorStddev& imu) {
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
  P_(kThetaIndex + 0, kThetaIndex + 0) = imu.tilt * imu.tilt;
  P_(kThetaIndex + 1, kThetaIndex + 1) = imu.tilt * imu.tilt;
  P_(kThetaIndex + 2, kThetaIndex + 2) = imu.yaw * imu.yaw;
  P_.block<3, 3>(kAccelBiasIndex, kAccelBiasIndex).diagonal().setConstant(imu.accel_bias * imu.accel_bias);
}

void LegKinematicsKF::predict(double dt, const Eigen::Vector3d& a_measured, const std::array<bool, 4>& stance,
                              const ImuSample* imu, const std::array<Eigen::Vector3d, 4>* foot_velocity) {
  if (!(dt > 0)) return;
  // x+ = F x + B a with F = I + E: E has rows only for p and v, and columns only for v, theta, b:
  //   p: T dv + T^2/2 da,   v: T da,   da = d(a)/d(theta, b) = [-[R f]x, -R] (zero without imu).
  Eigen::Matrix<double, 3, 6> da = Eigen::Matrix<double, 3, 6>::Zero();
  Eigen::Vector3d a = a_measured;
  if (imu != nullptr) {
    da.leftCols<3>() = -skew(imu->specific_force_world);
    da.rightCols<3>() = -imu->rotation;
    a += da * x_.segment<6>(kThetaIndex);
  }
  x_.segment<3>(0) += dt * x_.segment<3>(3) + 0.5 * dt * dt * a;
  x_.segment<3>(3) += dt * a;
  if (foot_velocity != nullptr) {
    for (int i = 0; i < 4; ++i) x_.segment<3>(6 + 3 * i) += dt * (*foot_velocity)[i];
  }
  // E restricted to its nonzero columns kCoupledColumns (v, theta, b), 6 x 9.
  Eigen::Matrix<double, 6, kCoupled> E = Eigen::Matrix<double, 6, kCoupled>::Zero();
  E.block<3, 3>(0, 0).diagonal().setConstant(dt);
  E.block<3, 6>(0, 3) = 0.5 * dt * dt * da;
  E.block<3, 6>(3, 3) = dt * da;
  // P+ = (I + E) P (I + E)^T + Q = P + M + M^T + E P E^T, M = E P (nonzero in rows p, v only).
  Eigen::Matrix<double, kCoupled, kStateDim> P_rows;
  for (int c = 0; c < kCoupled; ++c) P_rows.row(c) = P_.row(kCoupledColumns[c]);
  const Eigen::Matrix<double, 6, kStateDim> M = E.lazyProduct(P_rows);
  Eigen::Matrix<double, 6, kCoupled> M_cols;
  for (int c = 0; c < kCoupled; ++c) M_cols.col(c) = M.col(kCoupledColumns[c]);
  const Eigen::Matrix<double, 6, 6> EPE = M_cols.lazyProduct(E.transpose());
  P_.topRows<6>() += M;
  P_.leftCols<6>() += M.transpose();
  P_.topLeftCorner<6, 6>() += EPE;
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
  const double qt = noise_.process_tilt_error_noise_density, qy = noise_.process_yaw_error_noise_density;
  const double qb = noise_.process_accel_bias_noise_density;
  P_(kThetaIndex + 0, kThetaIndex + 0) += qt * qt * dt;
  P_(kThetaIndex + 1, kThetaIndex + 1) += qt * qt * dt;
  P_(kThetaIndex + 2, kThetaIndex + 2) += qy * qy * dt;
  P_.block<3, 3>(kAccelBiasIndex, kAccelBiasIndex).diagonal().array() += qb * qb * dt;
  P_ = 0.5 * (P_ + P_.transpose()).eval();
}

void LegKinematicsKF::inflate_velocity(double var) {
  if (var > 0) P_.block<3, 3>(3, 3).diagonal().array() += var;
}

namespace {

// One sequential Kalman update of (x, P) with the rows H, z, noise variances rdiag. With S = L L^T
// (Cholesky) and W = L^-1 H P, the optimal gain is K = (H P)^T S^-1 = W^T L^-1, and the Joseph form
// (I - K H) P (I - K H)^T + K R K^T is P - W^T W. With imu_errors_updated false, theta and b are
// "consider" states (Schmidt): their rows of K are zero, so the update leaves them as they are,
// while their uncertainty enters S. The Joseph form with that gain is P - W^T W too, except on the
// theta/b block, which it leaves unchanged (the expansion: P - PiA - APi + PiAPi with A = W^T W and
// Pi the kept rows). The lower triangle is computed and mirrored, so P stays exactly symmetric.
// Only H's nonzero columns (at most 12 of 24) enter the sums: dense products at these sizes went
// to Eigen's blocked GEMM and were most of the estimator's time (qm_bench_estimator under
// callgrind: 386 k instructions per step with dense products, 176 k now).
// False (and nothing changed) if the innovation covariance is not positive definite.
template <int Rows>
bool sequential_update(StateVector& x, StateMatrix& P, const Eigen::Matrix<double, Rows, kStateDim>& H,
                       const Eigen::Matrix<double, Rows, 1>& z, const Eigen::Matrix<double, Rows, 1>& rdiag,
                       bool imu_errors_updated) {
  std::array<int, kStateDim> cols{};
  int m = 0;
  for (int c = 0; c < kStateDim; ++c) {
    if (!H.col(c).isZero(0.0)) cols[m++] = c;
  }
  Eigen::Matrix<double, Rows, 1> innovation = z;
  Eigen::Matrix<double, Rows, kStateDim> HP = Eigen::Matrix<double, Rows, kStateDim>::Zero();
  for (int j = 0; j < m; ++j) {
    innovation -= H.col(cols[j]) * x[cols[j]];
    HP.noalias() += H.col(cols[j]) * P.row(cols[j]);
  }
  Eigen::Matrix<double, Rows, Rows> S = Eigen::Matrix<double, Rows, Rows>::Zero();
  for (int j = 0; j < m; ++j) S.noalias() += HP.col(cols[j]) * H.col(cols[j]).transpose();
  S.diagonal() += rdiag;
  Eigen::LLT<Eigen::Matrix<double, Rows, Rows>> llt(S);
  if (llt.info() != Eigen::Success) return false;
  // W = L^-1 HP, w = L^-1 innovation by forward substitution, row by row (Eigen's triangular
  // solver takes the general-matrix path at this size).
  const Eigen::Matrix<double, Rows, Rows> L = llt.matrixL();
  Eigen::Matrix<double, Rows, kStateDim> W;
  Eigen::Matrix<double, Rows, 1> w;
  for (int r = 0; r < Rows; ++r) {
    W.row(r) = HP.row(r);
    w[r] = innovation[r];
    for (int c = 0; c < r; ++c) {
      W.row(r) -= L(r, c) * W.row(c);
      w[r] -= L(r, c) * w[c];
    }
    W.row(r) /= L(r, r);
    w[r] /= L(r, r);
  }
  if (!W.allFinite() || !w.allFinite()) return false;
  const int updated = imu_errors_updated ? kStateDim : kThetaIndex;  // rows of K that are not zero
  x.head(updated).noalias() += W.leftCols(updated).transpose() * w;
  for (int j = 0; j < kStateDim; ++j) {
    for (int i = j; i < kStateDim; ++i) {
      if (i >= updated && j >= updated) break;  // the consider block: unchanged
      P(i, j) -= W.col(i).dot(W.col(j));
      P(j, i) = P(i, j);
    }
  }
  return true;
}

}  // namespace

bool LegKinematicsKF::update_foot(int foot, const Eigen::Vector3d& r, const Eigen::Vector3d& vf,
                                  double velocity_stddev) {
  if (foot < 0 || foot > 3 || !r.allFinite() || !vf.allFinite()) return false;
  constexpr int kRows = 6;
  const int k = 6 + 3 * foot;
  Eigen::Matrix<double, kRows, kStateDim> H = Eigen::Matrix<double, kRows, kStateDim>::Zero();
  Eigen::Matrix<double, kRows, 1> z = Eigen::Matrix<double, kRows, 1>::Zero();
  Eigen::Matrix<double, kRows, 1> rdiag = Eigen::Matrix<double, kRows, 1>::Ones();
  H.block<3, 3>(0, 0) = -Eigen::Matrix3d::Identity();
  H.block<3, 3>(0, k) = Eigen::Matrix3d::Identity();
  H.block<3, 3>(0, kThetaIndex) = skew(r);
  z.segment<3>(0) = r;
  rdiag.segment<3>(0).setConstant(noise_.measurement_kinematic_position_stddev *
                                  noise_.measurement_kinematic_position_stddev);
  const double sv = velocity_stddev > 0 ? velocity_stddev : noise_.measurement_kinematic_velocity_stddev;
  if (sv > 0) {
    H.block<3, 3>(3, 3) = Eigen::Matrix3d::Identity();
    H.block<3, 3>(3, kThetaIndex) = skew(vf);
    z.segment<3>(3) = vf;
    rdiag.segment<3>(3).setConstant(sv * sv);
  }
  // A disabled measurement keeps a zero row of H with noise 1: a decoupled dummy that changes nothing.
  return sequential_update<kRows>(x_, P_, H, z, rdiag, imu_errors_observed_);
}

double LegKinematicsKF::foot_height(double normal_force) const {
  return noise_.measurement_foot_height - noise_.measurement_foot_compliance * std::max(normal_force, 0.0);
}

bool LegKinematicsKF::update_ground_height(const std::array<bool, 4>& stance, const std::array<double, 4>& height) {
  if (!(noise_.measurement_foot_height_stddev > 0)) return false;
  const double sd = noise_.measurement_foot_height_stddev;
  Eigen::Matrix<double, 4, kStateDim> H = Eigen::Matrix<double, 4, kStateDim>::Zero();
  Eigen::Matrix<double, 4, 1> z = Eigen::Matrix<double, 4, 1>::Zero();
  Eigen::Matrix<double, 4, 1> rdiag = Eigen::Matrix<double, 4, 1>::Ones();
  bool any = false;
  for (int i = 0; i < 4; ++i) {
    if (!stance[i] || !std::isfinite(height[i])) continue;  // a zero row with noise 1: a decoupled dummy
    H(i, 6 + 3 * i + 2) = 1.0;
    z[i] = height[i];
    rdiag[i] = sd * sd;
    any = true;
  }
  return any && sequential_update<4>(x_, P_, H, z, rdiag, imu_errors_observed_);
}

}  // namespace qm::estimator
