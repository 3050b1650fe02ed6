#pragma once
// The virtual robot: the MuJoCo physics of the sim backend behind the CAN buses, with every device
// emulated frame for frame (can/CAN_PROTOCOL.md): leg motors that run the packed PD themselves,
// arm actuators that take torques, the wrist F/T sensor and the trunk IMU streaming their
// samples, status frames, a command timeout in every motor. What the HAL sees is only frames:
// quantized commands in, quantized state out.
#include <array>
#include <memory>
#include <string>
#include <vector>

#include "qm/can/can_bus.hpp"
#include "qm/can/layout.hpp"
#include "qm/sim/mujoco_sim.hpp"

namespace qm::sim {

struct DeviceKill {    // the device goes silent (no frames, no torque) from this simulated time
  std::string device;  // a joint name (RF_KFE, j2n6s300_joint_3), "ft" or "imu"
  double at = 0;       // [s]
};
DeviceKill parse_device_kill(const std::string& spec);  // "RF_KFE@1.5"; throws SimError

struct VirtualRobotConfig {
  SimConfig sim;
  can::CanLayout layout;
  bool lockstep = true;  // step when every motor has its command (else: on a 1 kHz wall clock)
  std::vector<Disturbance> disturbances;
  std::vector<DeviceKill> kills;
};

using VirtualBuses = std::array<std::unique_ptr<can::CanBus>, can::kNumBuses>;

class VirtualRobot {
 public:
  // Throws SimError (model, a kill naming no device).
  VirtualRobot(const VirtualRobotConfig& config, VirtualBuses buses);
  ~VirtualRobot();

  // Receive filters of the robot's side of each bus (the ids addressed to its devices).
  static std::vector<can::Filter> receive_filters(int bus, const can::CanLayout& layout);

  // One turn of the loop: waits for frames until `deadline_ns` (CLOCK_MONOTONIC; earlier when a
  // step is due), handles them, steps the physics when due, streams while idle. `extra_fd` is
  // polled too (an LCM socket); *extra_ready tells whether it is readable. True if it stepped.
  bool service(int64_t deadline_ns, int extra_fd = -1, bool* extra_ready = nullptr);

  MujocoSim& physics() { return sim_; }
  int64_t steps() const { return steps_; }
  // Counters for the heartbeat: name, value.
  std::vector<std::pair<std::string, int64_t>> counters() const;
  // Newest notable event ("RF_KFE killed at 1.500 s"), "" if none.
  const std::string& event() const { return event_; }

 private:
  struct Motor {
    bool enabled = false, dead = false, commanded = false, timed_out = false;
    double offset = 0;  // zero position (true joint angle of the motor's 0)
    can::MotorCommand cmd;
    bool drive = true;          // arm: drive flag of the last command
    double torque_cmd = 0;      // arm: commanded torque
    double last_command_t = 0;  // simulated time of the last command (or of enable)
    int pending_replies = 0;
  };

  void drain(int bus);
  void handle(int bus, const can::Frame& f);
  void handle_leg_frame(int bus, const can::Frame& f);
  void handle_arm_control(const can::ArmControlFrame& c);
  void handle_arm_torque(const can::ArmTorqueCommand& c);
  bool step_due(int64_t now_ns) const;
  void step();
  void send(int bus, const can::Frame& f);
  void reply_leg(int joint);
  void reply_arm(int joint);
  void send_status(int node);
  void send_sensors();
  void apply_kills();

  VirtualRobotConfig config_;
  MujocoSim sim_;
  VirtualBuses buses_;
  SensorSample s_;
  std::array<Motor, kNumJoints> motors_;
  std::array<double, kNumJoints> applied_{};
  bool ft_dead_ = false, imu_dead_ = false;
  std::vector<bool> kill_done_;
  std::vector<int> kill_device_;  // joint index, kNumJoints = ft, kNumJoints + 1 = imu
  int64_t steps_ = 0;
  int64_t cycle_first_ns_ = 0;  // lockstep: when the first command of this cycle came
  int64_t next_step_ns_ = 0;    // realtime
  int64_t last_stream_ns_ = 0;
  uint8_t status_counter_ = 0;
  std::string event_;
  int64_t c_commands_ = 0, c_replies_ = 0, c_malformed_ = 0, c_timeouts_ = 0, c_send_fail_ = 0, c_partial_cycles_ = 0;
};

}  // namespace qm::sim
