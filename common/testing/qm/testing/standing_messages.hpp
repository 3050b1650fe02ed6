#pragma once
// ROBOT_STATE and BASE_STATE of the robot standing still at its nominal pose (config/robot.toml),
// for node tests that need states a controller can answer.
#include <cstdint>
#include <string>

#include <qm/base_state_t.hpp>
#include <qm/operator_command_t.hpp>
#include <qm/robot_state_t.hpp>

#include "qm/common/config.hpp"
#include "qm/common/robot_config.hpp"

namespace qm::testing {

inline NominalPose shipped_nominal_pose() {
  return load_nominal_pose(Config::load(std::string(QM_SOURCE_DIR) + "/config/robot.toml"));
}

inline qm::robot_state_t standing_state(const NominalPose& pose, int64_t seq) {
  qm::robot_state_t s{};
  s.seq = seq;
  s.utime = seq * 1000;
  for (int i = 0; i < kNumJoints; ++i) s.q[i] = pose.joint_positions[i];
  for (int i = 0; i < 4; ++i) s.imu_orientation_wxyz[i] = pose.base_orientation_wxyz[i];
  s.imu_linear_acceleration[2] = 9.81;
  return s;
}

inline qm::base_state_t standing_base(const NominalPose& pose, int64_t seq) {
  qm::base_state_t b{};
  b.seq = seq;
  b.utime = seq * 1000;
  for (int i = 0; i < 3; ++i) b.position[i] = pose.base_position[i];
  for (int i = 0; i < 4; ++i) b.orientation_wxyz[i] = pose.base_orientation_wxyz[i];
  for (int f = 0; f < kNumFeet; ++f) b.contact[f] = 1;
  return b;
}

// A trot in place from `utime` (the operator's default schedule: 0.5 s period, duty 0.6) with
// the trunk at the nominal pose and the hand's target carried by the trunk reference.
inline qm::operator_command_t trot_command(const NominalPose& pose, int64_t utime) {
  qm::operator_command_t m{};
  m.utime = utime;
  for (int i = 0; i < 3; ++i) m.base_target_position[i] = pose.base_position[i];
  m.ee_target_orientation_wxyz[0] = 1;
  m.ee_frame = qm::operator_command_t::EE_FRAME_TRUNK_REFERENCE;
  m.ee_target_position[0] = 0.33;
  m.ee_target_position[2] = 0.52;
  m.gait = qm::operator_command_t::GAIT_TROT;
  m.gait_period = 0.5;
  m.gait_duty = 0.6;
  return m;
}

}  // namespace qm::testing
