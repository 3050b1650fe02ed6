#pragma once
// The seam between the HAL loop and a robot: a backend is the robot (simulated, or on CAN
// buses), the loop above it never knows which. Lifecycle in the style of ros2_control:
//
//   activate()  bring devices up (sim: set the start pose; CAN: enable motors, zero)
//   loop:  read(state)       latest sensor sample
//          write(command)    the command to hold for the next control period; a simulated
//                            backend advances its physics by that period inside write()
//   deactivate() safe stop (damping, then off)
#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "qm/common/joint_order.hpp"

namespace qm::hal {

using JointArray = std::array<double, kNumJoints>;

// One sample of the robot's sensors, the content of a ROBOT_STATE (joint order of joint_order.hpp).
struct RobotSample {
  double time = 0;  // robot time [s] since activate()
  JointArray q{}, qd{}, tau{};
  std::array<double, 4> imu_orientation_wxyz{1, 0, 0, 0};
  std::array<double, 3> imu_angular_velocity{}, imu_linear_acceleration{};
  std::array<double, 3> wrist_force{}, wrist_torque{};
};

enum class CommandMode : int8_t { kTorque = 0, kDamping = 1, kOff = 2 };

// What the robot is told to do for one control period.
struct JointCommand {
  CommandMode mode = CommandMode::kDamping;
  JointArray tau_ff{}, q_des{}, qd_des{}, kp{}, kd{};
};

struct WriteResult {
  uint32_t clamped_mask = 0;  // bit i: joint i's torque hit its effort limit
  bool ok = true;
  std::string error;  // why not ok: the backend cannot go on (the HAL stops)
  // Non-empty: the backend latched its safe state (damping on what still answers) because of
  // this fault (a device that stopped answering, a bus down); the HAL keeps running, publishes
  // HAL_DAMPING and names the fault in its heartbeat. A view of the backend's latched text
  // (no copy at 1 kHz while faulted), valid until the next write() or deactivate().
  std::string_view fault;
};

}  // namespace qm::hal
namespace qm::sim {
class SimulationAccess;  // disturbances and ground truth, only where the robot is simulated (qm/sim/sim_backend.hpp)
}  // namespace qm::sim
namespace qm::hal {

class HardwareBackend {
 public:
  virtual ~HardwareBackend() = default;
  virtual std::string name() const = 0;
  virtual double control_period() const = 0;  // [s]
  virtual const JointArray& effort_limits() const = 0;

  virtual void activate() = 0;              // throws on failure, naming the device
  virtual bool read(RobotSample& out) = 0;  // false: no valid sample (fault)
  virtual WriteResult write(const JointCommand& command) = 0;
  virtual void deactivate() = 0;

  // Named counters for the heartbeat (malformed frames, missed replies...): the same names on
  // every call, values since activate().
  virtual std::vector<std::pair<std::string, int64_t>> counters() const { return {}; }
  // Run-wide figures of the backend as one JSON object ("" if none), for --stats.
  virtual std::string stats_json() { return ""; }

  // Non-null for a simulated robot.
  virtual sim::SimulationAccess* simulation() { return nullptr; }
};

}  // namespace qm::hal
