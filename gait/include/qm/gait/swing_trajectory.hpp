#pragma once
// A swing foot's trajectory (docs/gait.md, "Swing"): from the lift-off point to the touch-down
// target in the swing's duration, horizontal and vertical travel by the quintic
// s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 and a lift of height h * 64 (tau (1 - tau))^3 on top:
// zero velocity and acceleration at lift-off and touch-down, apex h above the straight line at
// mid-swing.
#include <Eigen/Core>

namespace qm::gait {

struct SwingPoint {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d acceleration = Eigen::Vector3d::Zero();
};

// At `time_in` [s] of a swing of `duration` [s] (clamped to [0, duration]).
SwingPoint swing_point(const Eigen::Vector3d& lift_off, const Eigen::Vector3d& touch_down, double height,
                       double duration, double time_in);

}  // namespace qm::gait
