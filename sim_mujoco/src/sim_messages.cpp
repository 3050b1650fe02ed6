#include "qm/sim/sim_messages.hpp"

#include <cmath>

namespace qm::sim {

void to_message(const TruthSample& t, int64_t seq, qm::sim_truth_t& m) {
  m.seq = seq;
  m.utime = std::llround(t.time * 1e6);
  for (int i = 0; i < 3; ++i) {
    m.base_position[i] = t.base_position[i];
    m.base_linear_velocity[i] = t.base_linear_velocity[i];
    m.base_angular_velocity[i] = t.base_angular_velocity[i];
    m.ee_position[i] = t.ee_position[i];
    m.disturbance_force[i] = t.disturbance_force[i];
    m.disturbance_torque[i] = t.disturbance_torque[i];
  }
  for (int i = 0; i < 4; ++i) {
    m.base_orientation_wxyz[i] = t.base_orientation_wxyz[i];
    m.ee_orientation_wxyz[i] = t.ee_orientation_wxyz[i];
  }
  for (int f = 0; f < kNumFeet; ++f) {
    for (int i = 0; i < 3; ++i) {
      m.foot_position[f][i] = t.foot_position[f][i];
      m.foot_velocity[f][i] = t.foot_velocity[f][i];
      m.foot_force[f][i] = t.foot_force[f][i];
    }
    m.foot_contact[f] = t.foot_contact[f] ? 1 : 0;
  }
  for (int i = 0; i < kNumJoints; ++i) m.joint_torque[i] = t.joint_torque[i];
  for (std::size_t i = 0; i < t.qpos.size() && i < 25; ++i) m.qpos[i] = t.qpos[i];
  for (std::size_t i = 0; i < t.qvel.size() && i < 24; ++i) m.qvel[i] = t.qvel[i];
}

Disturbance from_message(const qm::disturbance_t& m) {
  Disturbance d;
  d.id = m.id;
  d.body = m.body;
  d.site = m.site;
  for (int i = 0; i < 3; ++i) {
    d.force[i] = m.force[i];
    d.torque[i] = m.torque[i];
  }
  d.body_frame = m.frame == qm::disturbance_t::FRAME_BODY;
  d.start = m.start_time;
  d.duration = m.duration;
  return d;
}

}  // namespace qm::sim
