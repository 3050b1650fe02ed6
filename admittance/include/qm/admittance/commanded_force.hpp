#pragma once
// The commanded generalized force tau_d (docs/algorithm.md, "Commanded force"; paper eq. 4-6):
//   F_imp = Lambda xddot_d + mu_c xdot_d - D_d (xdot - xdot_d) - K_d e
//   tau_d = rows_{trunk, arm}( g(q) + J_e^T F_imp )
// expressed on the 12 admittance coordinates. Pose error e = x - x_d with the orientation error
// as a rotation vector, all in the world frame like the Jacobian rows (robot_model.hpp).
#include <Eigen/Core>
#include <Eigen/Geometry>

#include "qm/admittance/admittance_bank.hpp"
#include "qm/robot_model/robot_model.hpp"

namespace qm::admittance {

struct EndEffectorTarget {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();               // world [m]
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  // w.r.t. world
  model::Vector6 velocity = model::Vector6::Zero();                 // xdot_d [linear; angular], world
  model::Vector6 acceleration = model::Vector6::Zero();             // xddot_d
};

// Pose error [position; rotation vector] of the end-effector w.r.t. the target, world frame.
model::Vector6 pose_error(const model::RobotModel& m, const EndEffectorTarget& target);

// F_imp, the end-effector impedance wrench [force; torque], world frame. `m` must be updated.
model::Vector6 impedance_wrench(const model::RobotModel& m, const EndEffectorTarget& target,
                                const std::array<double, 6>& stiffness, const std::array<double, 6>& damping);

// A generalized force in v order (24) -> the admittance coordinates: with v = P [ydot; legs],
// forces map by P^T: trunk linear as is, trunk angular by E(rpy)^T, arm as is.
Vector12 to_admittance_force(const model::RobotModel& m, const model::VectorNv& tau_v);

// tau_d on the admittance coordinates, and F_imp for diagnostics.
Vector12 commanded_force(const model::RobotModel& m, const EndEffectorTarget& target,
                         const std::array<double, 6>& stiffness, const std::array<double, 6>& damping,
                         model::Vector6* f_imp = nullptr);

// Arm joint angles that put the end-effector at `target` with the trunk and legs as in `s`
// (damped least squares on the 6 arm joints, from s.q as the initial guess). Returns false if
// it did not converge to 1e-6 in `iterations`; the best angles found are in `arm` either way.
bool solve_arm_ik(model::RobotModel& m, const model::GeneralizedState& s, const EndEffectorTarget& target,
                  Eigen::Matrix<double, 6, 1>& arm, int iterations = 100);

}  // namespace qm::admittance
