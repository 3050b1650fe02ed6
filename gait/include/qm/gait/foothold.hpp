#pragma once
// Touch-down targets (docs/gait.md, "Foot placement"), a Raibert-type rule with a capture-point
// correction, around the whole-body centre of mass rather than the trunk origin:
//   p_td = h_td + (c - b)_xy + (T_st / 2) v_h + k (v - v_cmd),   k = 1 / (w tanh(w T_st)),
//   w = sqrt(g / z_c)
// h_td: the foot's nominal point under its hip, carried to the touch-down time by the measured
// velocity; c - b: the centre of mass relative to the trunk origin (the arm moves it), so that the
// support line of two diagonal feet passes under it; v_h: the hip's commanded velocity (turning
// included); v - v_cmd: the trunk's velocity error, and k the step that stops it within one
// stance of a linear inverted pendulum.
// The whole step off the nominal point, (c - b) + Raibert + correction, is limited in the heading
// frame to the nearest point within the leg's horizontal `reach` (a disc: the step's length, in
// any direction) that goes inward only to the trunk's midline (|nominal y|), so that a left and a
// right foot cannot cross.
#include <Eigen/Core>

namespace qm::gait {

struct FootholdInputs {
  Eigen::Vector3d trunk_position = Eigen::Vector3d::Zero();    // measured, world [m]
  double trunk_yaw = 0;                                        // measured [rad]
  Eigen::Vector3d com = Eigen::Vector3d::Zero();               // whole-body centre of mass, world [m]
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();          // measured trunk velocity, world [m/s]
  Eigen::Vector3d velocity_command = Eigen::Vector3d::Zero();  // the reference's, world [m/s]
  double yaw_rate_command = 0;                                 // [rad/s]
  Eigen::Vector2d nominal_offset = Eigen::Vector2d::Zero();    // the foot's nominal point, heading frame [m]
  double time_to_touchdown = 0;                                // [s]
  double stance_duration = 0;                                  // T_st [s]
  double ground_height = 0;                                    // z of the target [m]
};

struct FootholdGains {
  double gravity = 9.81;
  double reach = 0.28;  // [m] the leg's horizontal reach at the nominal height (config/wbc.toml says why)
};

Eigen::Vector3d foothold(const FootholdInputs& in, const FootholdGains& gains = {});

}  // namespace qm::gait
