#pragma once
// The wire protocols of the robot's CAN buses (can/CAN_PROTOCOL.md is the reference). Pure
// functions: a value in, a frame out, and back. Out-of-range values saturate at the end of their
// range (never wrap); NaN encodes as the middle of the range and is flagged like a saturation.
#include <cstdint>
#include <optional>

#include "qm/can/frame.hpp"

namespace qm::can {

// ---- fixed-point helpers -------------------------------------------------------------------
// Maps x in [lo, hi] to 0 .. 2^bits-1, rounding to nearest. Saturates outside; sets *saturated.
uint32_t float_to_uint(double x, double lo, double hi, int bits, bool* saturated = nullptr);
double uint_to_float(uint32_t u, double lo, double hi, int bits);
// Largest error of a value inside [lo, hi] after a round trip: half a step.
inline double quantization_error(double lo, double hi, int bits) {
  return (hi - lo) / (double((1u << bits) - 1)) / 2.0;
}
int16_t to_int16(double x, double scale, bool* saturated = nullptr);  // round(x / scale), saturated
int32_t to_int32(double x, double scale, bool* saturated = nullptr);

// ---- leg motors (one bus per leg, 3 motors, 8-byte command / 6-byte reply) -------------------
struct Range {
  double lo = 0, hi = 0;
};
struct MotorModel {  // ranges of the fields of a motor model's frames
  Range p{-12.5, 12.5}, v{-30, 30}, kp{0, 500}, kd{0, 5}, t{-45, 45};
};
struct MotorCommand {
  double p = 0, v = 0, kp = 0, kd = 0, t = 0;  // rad, rad/s, N m/rad, N m s/rad, N m
};
// Bits of MotorCommand fields that saturated while encoding.
enum : uint8_t { kSatP = 1, kSatV = 2, kSatKp = 4, kSatKd = 8, kSatT = 16 };
struct MotorReply {
  uint8_t motor_id = 0;
  double p = 0, v = 0, t = 0;
};
enum class MotorSpecial : uint8_t { kNone = 0, kEnterMotorMode = 0xFC, kExitMotorMode = 0xFD, kZero = 0xFE };

// Command frame, id = motor id. Returns the saturated fields in *saturated.
Frame encode_motor_command(uint32_t motor_id, const MotorCommand& c, const MotorModel& m, uint8_t* saturated = nullptr);
// nullopt: not an 8-byte frame, or a special frame.
std::optional<MotorCommand> decode_motor_command(const Frame& f, const MotorModel& m);
Frame encode_motor_special(uint32_t motor_id, MotorSpecial s);
MotorSpecial motor_special(const Frame& f);  // kNone for anything else
// Reply frame, id = reply_id (the host's id), data[0] = motor id.
Frame encode_motor_reply(uint32_t reply_id, const MotorReply& r, const MotorModel& m);
// nullopt: not a 6-byte frame.
std::optional<MotorReply> decode_motor_reply(const Frame& f, const MotorModel& m);

// ---- arm bus: 6 actuators (nodes 1..6) and the wrist F/T sensor (node 7) -------------------
inline constexpr uint32_t kArmControlId = 0x080;     // host -> nodes: enable/disable/clear
inline constexpr uint32_t kArmTorqueBase = 0x100;    // + node: torque command
inline constexpr uint32_t kArmFeedbackBase = 0x180;  // + node: position/velocity/torque
inline constexpr uint32_t kFtForceId = 0x1A1;
inline constexpr uint32_t kFtTorqueId = 0x1A2;
inline constexpr uint32_t kStatusBase = 0x700;  // + node: status / heartbeat
inline constexpr int kArmNodes = 6;
inline constexpr int kFtNode = 7;
inline constexpr double kArmTorqueScale = 0.01;    // N m / LSB
inline constexpr double kArmPositionScale = 1e-5;  // rad / LSB (int32)
inline constexpr double kArmVelocityScale = 1e-3;  // rad/s / LSB (int16)
inline constexpr double kFtForceScale = 0.02;      // N / LSB
inline constexpr double kFtTorqueScale = 0.001;    // N m / LSB

enum class ArmControl : uint8_t { kEnable = 1, kDisable = 2, kClearFaults = 3 };
struct ArmControlFrame {
  ArmControl command = ArmControl::kEnable;
  uint8_t node = 0;  // 0: every node
};
Frame encode_arm_control(const ArmControlFrame& c);
std::optional<ArmControlFrame> decode_arm_control(const Frame& f);

struct ArmTorqueCommand {
  uint8_t node = 1;
  double torque = 0;    // N m
  uint8_t counter = 0;  // rolling, echoed in the feedback
  bool drive = true;    // false: the actuator applies no torque (brake released, free)
};
Frame encode_arm_torque(const ArmTorqueCommand& c, bool* saturated = nullptr);
std::optional<ArmTorqueCommand> decode_arm_torque(const Frame& f);

struct ArmFeedback {
  uint8_t node = 1;
  double position = 0, velocity = 0, torque = 0;
};
Frame encode_arm_feedback(const ArmFeedback& fb);
std::optional<ArmFeedback> decode_arm_feedback(const Frame& f);

struct FtHalf {  // one of the two F/T frames
  double xyz[3] = {0, 0, 0};
  uint8_t counter = 0;  // sample counter, the same in the force and torque frame of a sample
  uint8_t status = 0;   // kFtSaturated...
};
enum : uint8_t { kFtSaturated = 1 };
Frame encode_ft_force(const FtHalf& h);
Frame encode_ft_torque(const FtHalf& h);
std::optional<FtHalf> decode_ft(const Frame& f);  // either frame (by id)

enum class NodeState : uint8_t { kBoot = 0, kDisabled = 1, kOperational = 2, kFault = 3 };
enum : uint8_t {
  kFaultOvercurrent = 1,
  kFaultOvertemperature = 2,
  kFaultCommandTimeout = 4,
  kFaultJointLimit = 8,
  kFaultSensor = 16,
  kFaultInternal = 32
};
struct NodeStatus {
  uint8_t node = 1;
  NodeState state = NodeState::kBoot;
  uint8_t faults = 0;
  int8_t temperature_c = 25;
  uint8_t counter = 0;
};
Frame encode_status(const NodeStatus& s);
std::optional<NodeStatus> decode_status(const Frame& f);

// ---- IMU bus ------------------------------------------------------------------------------
inline constexpr uint32_t kImuQuatId = 0x200;
inline constexpr uint32_t kImuGyroId = 0x201;
inline constexpr uint32_t kImuAccId = 0x202;
inline constexpr double kImuQuatScale = 1.0 / 32000;  // per LSB
inline constexpr double kImuGyroScale = 1e-3;         // rad/s / LSB
inline constexpr double kImuAccScale = 2e-3;          // m/s^2 / LSB
struct ImuQuat {
  double wxyz[4] = {1, 0, 0, 0};
};
struct ImuVector {
  double xyz[3] = {0, 0, 0};
  uint8_t counter = 0;
  uint8_t status = 0;  // bit 0: saturated
};
Frame encode_imu_quat(const ImuQuat& q);
std::optional<ImuQuat> decode_imu_quat(const Frame& f);
Frame encode_imu_gyro(const ImuVector& v);
Frame encode_imu_acc(const ImuVector& v);
std::optional<ImuVector> decode_imu_vector(const Frame& f);  // gyro or acc (by id)

}  // namespace qm::can
