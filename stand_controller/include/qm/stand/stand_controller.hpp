#pragma once
// Joint PD to the nominal standing pose: the first closed loop of the stack, and the test
// fixture that holds the robot up until the whole-body controller exists. The target ramps from
// the first measured pose to the nominal one, so a real robot does not jump at start.
#include <array>

#include "qm/common/config.hpp"
#include "qm/common/joint_order.hpp"

namespace qm::stand {

using JointArray = std::array<double, kNumJoints>;

struct StandConfig {
  JointArray target{};     // nominal joint positions [rad]
  JointArray kp{}, kd{};   // [N m/rad], [N m s/rad]
  double ramp_time = 1.0;  // [s] from the first measured pose to the target
};

// Reads [gains] kp/kd of stand.toml and the target of robot.toml; refuses negative gains and a
// non-positive ramp, naming the value.
StandConfig load_stand_config(const Config& stand, const Config& robot);

struct StandCommand {
  bool damping = false;  // true: the input was not finite; ask the HAL for damping
  JointArray q_des{}, kp{}, kd{};
};

class StandController {
 public:
  explicit StandController(const StandConfig& config) : config_(config) {}
  // One tick: measured joint positions and velocities at robot time t [s].
  StandCommand step(double t, const JointArray& q, const JointArray& qd);

 private:
  StandConfig config_;
  bool started_ = false;
  double t0_ = 0;
  JointArray q_start_{};
};

}  // namespace qm::stand
