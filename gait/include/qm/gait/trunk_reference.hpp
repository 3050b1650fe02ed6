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

// Trotting, the trunk's horizontal position is regulated through where the feet land, not by the
// stance (docs/gait.md, "The position, through the velocity"): two feet cannot push the trunk
// across the line between them. The placement steps for the reference's velocity plus
// K (x_ref - x), K = gain_per_step / (period / 2), its size clamped to max_velocity.
struct PositionLoop {
  double gain_per_step = 0.25;  // share of the position error each diagonal pair's step corrects
  double max_velocity = 0.3;    // [m/s]
};

// The velocity the foot placement steps for (world; z is the reference's).
Eigen::Vector3d stepping_velocity(const TrunkReference& r, const Eigen::Vector3d& measured_position, double period,
                                  const PositionLoop& loop);

// The reference a trot's stance and the hand's target follow: horizontally the measured position,
// moving at `stepping_velocity`, so that the stance asks for the velocity the feet step for and no
// position error of its own (every process computes it from the same measured state).
TrunkReference stepping_reference(TrunkReference r, const Eigen::Vector3d& measured_position,
                                  const Eigen::Vector3d& stepping_velocity);

}  // namespace qm::gait
