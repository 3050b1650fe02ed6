#include "qm/stand/stand_controller.hpp"

#include <algorithm>
#include <cmath>

#include "qm/common/robot_config.hpp"

namespace qm::stand {

StandConfig load_stand_config(const Config& stand, const Config& robot) {
  StandConfig c;
  c.target = load_nominal_pose(robot).joint_positions;
  c.kp = stand.get_array<kNumJoints>("gains.kp");
  c.kd = stand.get_array<kNumJoints>("gains.kd");
  for (int i = 0; i < kNumJoints; ++i) {
    if (c.kp[i] < 0) stand.fail("gains.kp", "negative gain for " + std::string(kJointNames[i]));
    if (c.kd[i] < 0) stand.fail("gains.kd", "negative gain for " + std::string(kJointNames[i]));
  }
  c.ramp_time = stand.get_double("stand.ramp_time", c.ramp_time);
  if (!(c.ramp_time > 0)) stand.fail("stand.ramp_time", "must be positive");
  stand.reject_unknown_keys();  // robot.toml: load_nominal_pose checks it
  return c;
}

StandCommand StandController::step(double t, const JointArray& q, const JointArray& qd) {
  StandCommand out;
  bool finite = std::isfinite(t);
  for (int i = 0; i < kNumJoints; ++i) finite = finite && std::isfinite(q[i]) && std::isfinite(qd[i]);
  if (!finite) {
    out.damping = true;
    return out;
  }
  if (!started_) {
    started_ = true;
    t0_ = t;
    q_start_ = q;
  }
  const double s = std::clamp((t - t0_) / config_.ramp_time, 0.0, 1.0);
  // Smoothstep: zero velocity at both ends of the ramp.
  const double w = s * s * (3 - 2 * s);
  for (int i = 0; i < kNumJoints; ++i) {
    out.q_des[i] = q_start_[i] + w * (config_.target[i] - q_start_[i]);
  }
  out.kp = config_.kp;
  out.kd = config_.kd;
  return out;
}

}  // namespace qm::stand
