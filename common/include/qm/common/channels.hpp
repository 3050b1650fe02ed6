#pragma once
// LCM channel names (docs/architecture.md, "Processes and channels").
namespace qm::channel {
inline constexpr const char* kRobotState = "ROBOT_STATE";
inline constexpr const char* kJointCommand = "JOINT_CMD";
inline constexpr const char* kBaseState = "BASE_STATE";
inline constexpr const char* kProxy = "PROXY";
inline constexpr const char* kWbcDebug = "WBC_DEBUG";
inline constexpr const char* kOperatorCommand = "OPERATOR_CMD";
inline constexpr const char* kDisturbance = "DISTURBANCE";
inline constexpr const char* kSimTruth = "SIM_TRUTH";
inline constexpr const char* kHeartbeat = "HEARTBEAT";
}  // namespace qm::channel
