#pragma once
// OPERATOR_CMD in the gait's terms, checked once for every node that takes it (the WBC, the
// admittance, the estimator), so that all refuse and clamp the same commands; and the queue that
// applies each command at its utime (operator_command_t.lcm: every process on the same tick).
//
// Refused (a named reason, the command never reaches the controller): a non-finite number, an
// unusable orientation, an unknown gait or end-effector frame, a trot period or duty outside
// kLimits, a trunk height outside kLimits, an end-effector target beyond the arm's reach.
// Clamped (counted by the caller, the rest applies): forward, lateral and yaw-rate commands
// beyond kLimits. Where the trunk target may go depends on the command before it: OperatorInbox
// checks that step (trunk_step_refusal).
#include <array>
#include <cstdint>
#include <string>

#include <Eigen/Geometry>
#include <qm/operator_command_t.hpp>

#include "qm/gait/gait_plan.hpp"
#include "qm/gait/trunk_reference.hpp"

namespace qm::gait {

struct CommandLimits {
  double max_forward = 0.8;                     // [m/s]
  double max_lateral = 0.4;                     // [m/s]
  double max_yaw_rate = 1.0;                    // [rad/s]
  double min_period = 0.3, max_period = 1.2;    // trot cycle [s]
  double max_duty = 0.8;                        // (0.5, max_duty]
  double min_height = 0.25, max_height = 0.45;  // trunk reference z [m] (nominal 0.375)
  // The end-effector target, in the trunk reference's frame, at most max_ee_reach from the arm's
  // shoulder (the point of joint 1's axis at joint 2's height): the sum of the link offsets from
  // there to the end-effector (0.0016 + 0.41 + 0.2076 + 0.0741 + 0.0741 + 0.16 m,
  // robots/aliengo_kinova.xml), so every pose the arm reaches lies inside. A necessary condition
  // only; operator_command_test checks it against the model at random arm poses.
  double shoulder_in_trunk[3] = {0.0, 0.0, 0.2855};  // [m]
  double max_ee_reach = 0.928;                       // [m]
  // A new trunk target may move the reference by at most the standing support polygon's
  // half-width (the feet's lateral offset at the nominal pose, 0.051 + 0.0868 m): a bigger step
  // puts the trunk origin beyond its feet at once. Velocity commands move it further, smoothly.
  // The same displacement of a hip (0.276 m from the trunk origin) bounds a yaw step.
  double max_trunk_step = 0.1378;  // [m], horizontal
  double max_yaw_step = 0.52;      // [rad], asin(0.1378 / 0.276)
};
inline constexpr CommandLimits kLimits{};

struct OperatorCommand {
  int64_t utime = 0;
  GaitType gait = GaitType::kStand;
  double period = 0, duty = 0;
  TrunkCommand trunk;
  Eigen::Vector3d ee_position = Eigen::Vector3d::Zero();
  Eigen::Quaterniond ee_orientation = Eigen::Quaterniond::Identity();
  bool ee_in_trunk_reference = false;  // else world
};

struct CommandCheck {
  const char* refused = nullptr;  // why, or null: usable
  const char* clamped = nullptr;  // which value was clamped, or null
};

CommandCheck from_message(const qm::operator_command_t& m, OperatorCommand& out);

// Why the trunk target of `next` is too far from where `in_force` has brought the reference at
// next's utime ("" when it is not). The command in force before any OPERATOR_CMD is the nominal
// pose, whose trunk is at the world origin (config/robot.toml; the estimator starts there too).
std::string trunk_step_refusal(const TrunkCommand& in_force, const OperatorCommand& next);

// The end-effector target at a tick: in the world, or carried by the trunk reference (position,
// orientation, and the velocity of that rigid motion [linear; angular], world).
struct WorldTarget {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
  Eigen::Matrix<double, 6, 1> velocity = Eigen::Matrix<double, 6, 1>::Zero();
};
WorldTarget end_effector_target(const OperatorCommand& c, const TrunkReference& r);

// Commands wait here for their utime. Bounded: when full, the one due last is dropped (and
// counted by the caller via push's result).
class CommandQueue {
 public:
  static constexpr int kCapacity = 16;
  bool push(const OperatorCommand& c);  // false: the queue was full and a command was dropped
  // Hands every command due at `utime` to `apply`, oldest first.
  template <class F>
  void pop_due(int64_t utime, F&& apply) {
    while (size_ > 0 && items_[0].utime <= utime) {
      const OperatorCommand c = items_[0];
      for (int i = 1; i < size_; ++i) items_[i - 1] = items_[i];
      --size_;
      apply(c);
    }
  }
  int size() const { return size_; }

 private:
  std::array<OperatorCommand, kCapacity> items_{};
  int size_ = 0;
};

}  // namespace qm::gait
