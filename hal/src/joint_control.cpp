#include "qm/hal/joint_control.hpp"

#include <algorithm>
#include <cmath>

#include "qm/common/config.hpp"
#include "qm/common/fitted_params.hpp"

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

FrictionCompensation load_friction_compensation(const std::string& path, double velocity_epsilon) {
  if (!(velocity_epsilon > 0)) throw ConfigError(path + ": the velocity epsilon must be positive");
  FrictionCompensation f;
  f.enabled = true;
  f.source = path;
  f.velocity_epsilon = velocity_epsilon;
  f.gain.fill(1.0);
  const auto file = read_fitted_params(path);
  for (int j = 0; j < kNumJoints; ++j) {
    if (!file[j].present) continue;
    f.fitted[j] = true;
    f.gain[j] = file[j].gain;
    f.offset[j] = file[j].offset;
    f.coulomb[j] = file[j].coulomb;
    f.viscous[j] = file[j].viscous;
  }
  return f;
}

void compensate(const FrictionCompensation& f, const JointCommand& in, const JointArray& qd_measured,
                JointCommand& out) {
  out = in;
  if (!f.enabled || in.mode != CommandMode::kTorque) return;
  for (int i = 0; i < kNumJoints; ++i) {
    if (!f.fitted[i]) continue;
    const double v = f.use_measured_velocity ? qd_measured[i] : in.qd_des[i];
    const double friction = f.coulomb[i] * std::tanh(v / f.velocity_epsilon) + f.viscous[i] * v;
    out.tau_ff[i] = (in.tau_ff[i] + friction - f.offset[i]) / f.gain[i];
    out.kp[i] = in.kp[i] / f.gain[i];
    out.kd[i] = in.kd[i] / f.gain[i];
  }
}

}  // namespace qm::hal
