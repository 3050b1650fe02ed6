#include "qm/wbc/message_inputs.hpp"

#include <cmath>
#include <stdexcept>

namespace qm::wbc {

bool to_generalized_state(const qm::robot_state_t& s, const qm::base_state_t& b, model::GeneralizedState& g) {
  g.base_position = Eigen::Vector3d(b.position[0], b.position[1], b.position[2]);
  g.base_orientation =
      Eigen::Quaterniond(b.orientation_wxyz[0], b.orientation_wxyz[1], b.orientation_wxyz[2], b.orientation_wxyz[3]);
  g.base_linear_velocity = Eigen::Vector3d(b.linear_velocity[0], b.linear_velocity[1], b.linear_velocity[2]);
  g.base_angular_velocity = Eigen::Vector3d(b.angular_velocity[0], b.angular_velocity[1], b.angular_velocity[2]);
  for (int i = 0; i < kNumJoints; ++i) {
    g.q[i] = s.q[i];
    g.qd[i] = s.qd[i];
  }
  bool ft = true;
  for (int i = 0; i < 3; ++i) ft = ft && std::isfinite(s.wrist_force[i]) && std::isfinite(s.wrist_torque[i]);
  return ft && g.base_position.allFinite() && g.base_orientation.coeffs().allFinite() &&
         g.base_orientation.norm() > 0.5 && g.base_linear_velocity.allFinite() && g.base_angular_velocity.allFinite() &&
         g.q.allFinite() && g.qd.allFinite();
}

model::Vector6 end_effector_wrench(const model::RobotModel& m, const Eigen::Isometry3d& ft_in_ee,
                                   const qm::robot_state_t& s) {
  return model::end_effector_wrench(m, ft_in_ee, Eigen::Vector3d(s.wrist_force[0], s.wrist_force[1], s.wrist_force[2]),
                                    Eigen::Vector3d(s.wrist_torque[0], s.wrist_torque[1], s.wrist_torque[2]));
}

bool copy_proxy(const qm::proxy_state_t& p, WbcInputs& in) {
  if (p.status == qm::proxy_state_t::STATUS_INVALID) return false;  // nothing valid to track yet
  bool finite = true;
  for (int i = 0; i < admittance::kNumCoordinates; ++i) {
    in.p[i] = p.p[i];
    in.u[i] = p.u[i];
    in.u_dot[i] = p.u_dot[i];
    in.tau[i] = p.tau[i];
    // A held output's flags are of an older tick: they would pin a joint at its bound now.
    const bool fresh = p.status == qm::proxy_state_t::STATUS_OK || p.status == qm::proxy_state_t::STATUS_RESET;
    in.saturated[i] = fresh ? p.saturated[i] : 0;
    finite = finite && std::isfinite(p.p[i]) && std::isfinite(p.u[i]) && std::isfinite(p.u_dot[i]) &&
             std::isfinite(p.tau[i]);
  }
  return finite;
}

}  // namespace qm::wbc
