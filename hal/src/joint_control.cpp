#include "qm/hal/joint_control.hpp"

#include <algorithm>
#include <cmath>

namespace qm::hal {

TorqueResult compute_joint_torques(const JointCommand& c, const JointArray& q, const JointArray& qd,
                                   const JointArray& limit, const JointArray& default_damping) {
  TorqueResult r;
  for (int i = 0; i < kNumJoints; ++i) {
    double tau = 0;
    switch (c.mode) {
      case CommandMode::kTorque:
        tau = c.tau_ff[i] + c.kp[i] * (c.q_des[i] - q[i]) + c.kd[i] * (c.qd_des[i] - qd[i]);
        break;
      case CommandMode::kDamping: tau = -(c.kd[i] > 0 ? c.kd[i] : default_damping[i]) * qd[i]; break;
      case CommandMode::kOff: tau = 0; break;
    }
    if (tau > limit[i] || tau < -limit[i]) {
      r.clamped_mask |= 1u << i;
      tau = std::clamp(tau, -limit[i], limit[i]);
    }
    r.tau[i] = tau;
  }
  return r;
}

bool is_finite(const JointCommand& c) {
  for (int i = 0; i < kNumJoints; ++i) {
    if (!std::isfinite(c.tau_ff[i]) || !std::isfinite(c.q_des[i]) || !std::isfinite(c.qd_des[i]) ||
        !std::isfinite(c.kp[i]) || !std::isfinite(c.kd[i])) {
      return false;
    }
  }
  return true;
}

}  // namespace qm::hal
