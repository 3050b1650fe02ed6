#pragma once
// The trunk reference under velocity commands (docs/gait.md, "Trunk reference"): a pure
// function of the command and robot time. At the command's utime the reference is its pose;
// from there the heading turns at yaw_rate and the trunk moves with (forward, lateral) in the
// heading frame, integrated in closed form (an arc), so that every process computes the same
// reference at the same tick.
#include <cstdint>

#include <Eigen/Core>

namespace qm::gait {

struct TrunkCommand {
  int64_t utime = 0;                                   // [us]
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // world, at utime [m] (z: trunk height)
  Eigen::Vector3d rpy = Eigen::Vector3d::Zero();       // ZYX Euler at utime [rad]
  Eigen::Vector2d velocity = Eigen::Vector2d::Zero();  // forward, lateral, heading frame [m/s]
  double yaw_rate = 0;                                 // [rad/s]
};

struct TrunkReference {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();      // world [m]
  Eigen::Vector3d rpy = Eigen::Vector3d::Zero();           // [rad]; yaw not wrapped
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();      // world [m/s]
  Eigen::Vector3d rpy_rate = Eigen::Vector3d::Zero();      // [rad/s]
  Eigen::Vector3d acceleration = Eigen::Vector3d::Zero();  // world [m/s^2] (the arc's centripetal part)
};

// The reference at `utime` (>= cmd.utime; earlier times give the command's pose, at rest).
TrunkReference trunk_reference(const TrunkCommand& cmd, int64_t utime);

// The command that continues `previous` from `utime` with a new velocity: its pose is where
// `previous` had brought the reference (a sender's rule for a continuous reference).
TrunkCommand continue_with(const TrunkCommand& previous, int64_t utime, const Eigen::Vector2d& velocity,
                           double yaw_rate);

}  // namespace qm::gait
