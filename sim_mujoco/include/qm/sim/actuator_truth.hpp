#pragma once
// Known joint friction and actuator non-idealities of the simulated robot: the "true" values an
// identification run must recover (docs/identification.md). Off unless a file sets them
// (`sim.actuator_truth` in the HAL's config, `actuator_truth` in the virtual robot's).
//
// Per joint i (joint order of joint_order.hpp), with tau_cmd the torque the drive was asked for
// (after the HAL's control law and clamp):
//   applied to the physics:  tau_applied = gain_i * tau_cmd + offset_i
//   friction (passive):      coulomb_i * sign(qd) + viscous_i * qd   (MuJoCo's frictionloss and
//                            damping of the joint's dof, which replace the MJCF's small values;
//                            both are integrated stably by MuJoCo's solver, unlike an explicit
//                            friction torque that would chatter at rest on the light wrist joints)
//   reported in ROBOT_STATE: tau_measured = tau_cmd + N(0, torque_noise_sigma_i^2)
// i.e. the drive reports the torque it believes it produces (what a current sensor times the
// nominal torque constant gives), and the real joint gets less (gain < 1) plus a bias.
#include <array>
#include <cstdint>
#include <string>

#include "qm/common/config.hpp"
#include "qm/common/joint_order.hpp"

namespace qm::sim {

struct ActuatorTruth {
  bool enabled = false;
  std::array<double, kNumJoints> coulomb{};             // [N m]
  std::array<double, kNumJoints> viscous{};             // [N m s/rad]
  std::array<double, kNumJoints> gain{};                // [-], 1 = ideal
  std::array<double, kNumJoints> offset{};              // [N m]
  std::array<double, kNumJoints> torque_noise_sigma{};  // [N m], of the reported torque
  // The leg drives' on-board MIT-style PD (virtual CAN robot only; the sim HAL evaluates its own
  // law): the drive applies kp_scale * kp and kd_scale * kd of the gains it is sent.
  std::array<double, kNumJoints> drive_kp_scale{}, drive_kd_scale{};
  uint64_t noise_seed = 1;  // the noise is reproducible run to run
  std::string source;       // the file it came from ("" if off)
};

// The ideal actuators (gain 1, no offset, no noise) and the MJCF's own friction.
ActuatorTruth ideal_actuators();

// Reads a truth file ([actuators] coulomb, viscous, gain, offset, torque_noise_sigma,
// drive_kp_scale, drive_kd_scale: 18 numbers
// each in joint order, or one number for every joint; noise_seed). Refuses unknown keys,
// negative friction or noise, a gain outside (0, 2]. Throws ConfigError naming the file.
ActuatorTruth load_actuator_truth(const std::string& path);

}  // namespace qm::sim
