#include "qm/wbc/message_inputs.hpp"

#include <cmath>
#include <stdexcept>

#include <mujoco/mujoco.h>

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
  const Eigen::Vector3d f_s(s.wrist_force[0], s.wrist_force[1], s.wrist_force[2]);
  const Eigen::Vector3d t_s(s.wrist_torque[0], s.wrist_torque[1], s.wrist_torque[2]);
  const Eigen::Matrix3d R_ft = m.ee_rotation() * ft_in_ee.linear();
  const Eigen::Vector3d p_ft = m.ee_position() + m.ee_rotation() * ft_in_ee.translation();
  model::Vector6 w;
  w.head<3>() = R_ft * f_s;
  // Torque about the end-effector point = torque about the sensor + (sensor - point) x force.
  w.tail<3>() = R_ft * t_s + (p_ft - m.ee_position()).cross(w.head<3>());
  return w;
}

Eigen::Isometry3d relative_site_pose(const model::RobotModel& rm, const char* from, const char* to) {
  const mjModel* m = rm.mujoco_model();
  mjData* d = mj_makeData(m);
  mj_kinematics(m, d);
  auto pose = [&](const char* name) {
    int id = mj_name2id(m, mjOBJ_SITE, name);
    if (id < 0) {
      mj_deleteData(d);
      throw std::runtime_error(std::string("the robot model has no site '") + name + "'");
    }
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) T.linear()(r, c) = d->site_xmat[9 * id + 3 * r + c];
    T.translation() = Eigen::Vector3d(d->site_xpos[3 * id], d->site_xpos[3 * id + 1], d->site_xpos[3 * id + 2]);
    return T;
  };
  Eigen::Isometry3d out = pose(to).inverse() * pose(from);
  mj_deleteData(d);
  return out;
}

bool copy_proxy(const qm::proxy_state_t& p, WbcInputs& in) {
  if (p.status == qm::proxy_state_t::STATUS_INVALID) return false;  // nothing valid to track yet
  bool finite = true;
  for (int i = 0; i < admittance::kNumCoordinates; ++i) {
    in.p[i] = p.p[i];
    in.u[i] = p.u[i];
    in.u_dot[i] = p.u_dot[i];
    in.tau[i] = p.tau[i];
    finite = finite && std::isfinite(p.p[i]) && std::isfinite(p.u[i]) && std::isfinite(p.u_dot[i]) &&
             std::isfinite(p.tau[i]);
  }
  return finite;
}

}  // namespace qm::wbc
