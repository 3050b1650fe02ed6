#pragma once
// The per-joint control law every backend applies (a motor driver's job on real hardware):
//   torque:  tau = tau_ff + kp (q_des - q) + kd (qd_des - qd)
//   damping: tau = -kd qd   (the backend's default damping gain where the command's kd is 0)
//   off:     tau = 0
// then clamped to the effort limit.
#include "qm/hal/hardware_interface.hpp"

namespace qm::hal {

struct TorqueResult {
  JointArray tau{};
  uint32_t clamped_mask = 0;
};

TorqueResult compute_joint_torques(const JointCommand& command, const JointArray& q, const JointArray& qd,
                                   const JointArray& effort_limit, const JointArray& default_damping);

// A command whose every number is finite.
bool is_finite(const JointCommand& command);

}  // namespace qm::hal
