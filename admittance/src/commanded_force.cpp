#include "qm/admittance/commanded_force.hpp"

#include <Eigen/Dense>

namespace qm::admittance {

using model::RobotModel;
using model::Vector6;

Vector6 pose_error(const RobotModel& m, const EndEffectorTarget& target) {
  Vector6 e;
  e.head<3>() = m.ee_position() - target.position;
  // Rotation taking the target to the actual orientation, as a world-frame rotation vector.
  Eigen::AngleAxisd err(m.ee_rotation() * target.orientation.toRotationMatrix().transpose());
  e.tail<3>() = err.angle() * err.axis();
  return e;
}

Vector6 impedance_wrench(const RobotModel& m, const EndEffectorTarget& target, const std::array<double, 6>& stiffness,
                         const std::array<double, 6>& damping) {
  const Vector6 e = pose_error(m, target);
  const Vector6 de = m.ee_velocity() - target.velocity;
  Vector6 f = m.ee_lambda() * target.acceleration;
  // mu_c * xdot_d: the model gives mu(q, v) xdot at the current velocity; with xdot_d = 0 (a
  // constant target, the only case the experiments use) the term is zero.
  if (!target.velocity.isZero()) f += m.ee_coriolis();
  for (int i = 0; i < 6; ++i) f[i] -= damping[i] * de[i] + stiffness[i] * e[i];
  return f;
}

Vector12 to_admittance_force(const RobotModel& m, const model::VectorNv& tau_v) {
  Vector12 out;
  const Eigen::Vector3d rpy = m.admittance_position().segment<3>(3);
  const Eigen::Vector3d tau_rpy = RobotModel::body_rate_from_rpy_rate(rpy).transpose() * tau_v.segment<3>(3);
  for (int i = 0; i < 3; ++i) {
    out[i] = tau_v[i];
    out[3 + i] = tau_rpy[i];
  }
  for (int i = 0; i < 6; ++i) out[kFirstArmCoordinate + i] = tau_v[6 + kFirstArmJoint + i];
  return out;
}

Vector12 commanded_force(const RobotModel& m, const EndEffectorTarget& target, const std::array<double, 6>& stiffness,
                         const std::array<double, 6>& damping, Vector6* f_imp) {
  const Vector6 f = impedance_wrench(m, target, stiffness, damping);
  if (f_imp) *f_imp = f;
  const model::VectorNv tau_v = m.gravity() + m.ee_jacobian().transpose() * f;
  return to_admittance_force(m, tau_v);
}

bool solve_arm_ik(RobotModel& m, const model::GeneralizedState& s, const EndEffectorTarget& target,
                  Eigen::Matrix<double, 6, 1>& arm, int iterations) {
  model::GeneralizedState x = s;
  x.base_linear_velocity.setZero();
  x.base_angular_velocity.setZero();
  x.qd.setZero();
  constexpr double kDamping = 1e-4;
  for (int it = 0; it < iterations; ++it) {
    m.update_kinematics(x);
    const Vector6 e = pose_error(m, target);
    if (e.norm() < 1e-6) {
      arm = x.q.tail<6>();
      return true;
    }
    const Eigen::Matrix<double, 6, 6> J = m.ee_jacobian().rightCols<6>();
    const Eigen::Matrix<double, 6, 6> A = J * J.transpose() + kDamping * Eigen::Matrix<double, 6, 6>::Identity();
    const Vector6 step = J.transpose() * A.ldlt().solve(e);
    x.q.tail<6>() -= step;
  }
  arm = x.q.tail<6>();
  return false;
}

}  // namespace qm::admittance
