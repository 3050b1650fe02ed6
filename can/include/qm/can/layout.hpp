#pragma once
// Which device sits where on which bus, the motor models' field ranges, and the timing of the
// exchange: config/can_vcan.toml. Read by qm_hal --backend can and by the virtual robot, so the
// two sides of a bus always agree.
#include <array>
#include <string>

#include "qm/common/config.hpp"
#include "qm/common/joint_order.hpp"
#include "qm/can/protocol.hpp"

namespace qm::can {

inline constexpr int kNumLegBuses = 4;  // one per leg, leg order RF, LF, RH, LH
inline constexpr int kArmBus = 4;       // index of the arm bus
inline constexpr int kImuBus = 5;       // index of the IMU bus
inline constexpr int kNumBuses = 6;
inline constexpr std::array<const char*, kNumBuses> kBusNames = {"leg_rf", "leg_lf", "leg_rh", "leg_lh", "arm", "imu"};

struct CanLayout {
  std::array<std::string, kNumBuses> interfaces;     // [buses] logical name -> interface
  uint32_t leg_reply_id = 0;                         // [legs] reply_id
  std::array<uint32_t, 3> leg_motor_ids{1, 2, 3};    // HAA, HFE, KFE on every leg bus
  std::array<MotorModel, kNumLegJoints> leg_models;  // per leg joint
  std::array<std::string, kNumLegJoints> leg_model_names;
  bool zero_at_start = false;
  std::array<double, kNumLegJoints> zero_position{};  // joint angle of the pose the motors are zeroed in

  // [exchange] (the HAL)
  int lockstep_reply_timeout_ms = 200;  // lockstep: wait this long (wall) for the replies of one exchange
  int realtime_reply_timeout_us = 800;  // realtime: same, within the 1 ms period
  int missed_replies_fault = 3;         // consecutive missed replies that make a device dead
  int bringup_timeout_ms = 5000;        // per bring-up step
  int bus_retry_ms = 100;               // a bus that went down is reopened this often

  // [virtual_robot] (the emulated devices)
  double motor_command_timeout_ms = 20;  // simulated time without a command before a motor stops driving
  int lockstep_grace_ms = 500;           // lockstep: step with a partial cycle after this much wall time
  int idle_stream_ms = 10;               // lockstep: repeat sensor and status frames this often while idle
  int status_period_steps = 10;          // status/heartbeat frames every 10 physics steps (100 Hz)
};

CanLayout load_can_layout(const Config& c);  // throws ConfigError naming file and key

// Human names of devices: a leg joint "RF_KFE (motor 3 on leg_rf/vcan0)", an arm joint
// "j2n6s300_joint_3 (node 3 on arm/vcan4)", "wrist F/T (node 7 on arm/vcan4)", "IMU (imu/vcan5)".
std::string joint_device_name(const CanLayout& l, int joint);
std::string ft_device_name(const CanLayout& l);
std::string imu_device_name(const CanLayout& l);
inline int leg_bus_of(int joint) {
  return joint / 3;
}

}  // namespace qm::can
