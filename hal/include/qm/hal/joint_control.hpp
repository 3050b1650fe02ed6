#pragma once
// The per-joint control law every backend applies (a motor driver's job on real hardware):
//   torque:  tau = tau_ff + kp (q_des - q) + kd (qd_des - qd)
//   damping: tau = -kd qd   (the backend's default damping gain where the command's kd is 0)
//   off:     tau = 0
// then clamped to the effort limit.
#include <string>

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

// Feed-forward friction compensation and torque-gain correction from identified parameters
// (qm_fit's file, docs/identification.md "Use"). A joint with torque gain g, offset o, Coulomb
// Fc and viscous Fv friction turns a requested torque tau into g tau_sent + o - friction; so the
// torque to send is
//   tau_sent = (tau + Fc tanh(qd_des / eps) + Fv qd_des - o) / g
// with tau the command's whole law (tau_ff + kp (q_des - q) + kd (qd_des - qd)). Dividing tau_ff,
// kp and kd by g and adding the friction to tau_ff gives exactly that, on the HAL's law and on a
// drive's on-board PD alike. The friction is evaluated at the desired velocity (noise-free, zero
// for a joint told to hold, so no push at rest) and tanh with eps keeps it continuous through 0.
struct FrictionCompensation {
  bool enabled = false;
  std::string source;                     // the fitted file
  std::array<bool, kNumJoints> fitted{};  // joints the file has numbers for (the others unchanged)
  JointArray gain{}, offset{}, coulomb{}, viscous{};
  double velocity_epsilon = 0.02;  // [rad/s]
  // The velocity the friction is evaluated at: the command's qd_des (default), or the measured
  // qd, for controllers that send pure torques (qd_des = 0, as the WBC does), where the desired
  // velocity says nothing about the motion.
  bool use_measured_velocity = false;
};

// Reads the [joint.<name>] tables of a fitted file (the rest is metadata, accepted unread).
// Throws ConfigError naming the file: unknown joint, a gain that is not positive, negative friction.
FrictionCompensation load_friction_compensation(const std::string& path, double velocity_epsilon);

// The command with the compensation applied (torque mode only; damping and off pass unchanged).
// qd_measured: the latest measured joint velocities (used with use_measured_velocity).
void compensate(const FrictionCompensation& comp, const JointCommand& in, const JointArray& qd_measured,
                JointCommand& out);

}  // namespace qm::hal
