#include "qm/gait/locomotion_planner.hpp"

namespace qm::gait {

LocomotionPlanner::LocomotionPlanner(const LocomotionConfig& config, double full_force)
    : config_(config), full_force_(full_force), stance_reference_(config.position_loop) {
  for (auto& p : lift_off_) p.setZero();
  for (auto& p : out_.touch_down) p.setZero();
}

const LocomotionOutput& LocomotionPlanner::update(int64_t utime, const MeasuredState& s) {
  out_.gait = plan_.at(utime);
  out_.commanded = trunk_reference(trunk_cmd_, utime);
  out_.trunk = stance_reference_.update(out_.commanded, out_.gait, s.trunk_position, utime);
  const double stance_duration = out_.gait.period * out_.gait.duty;
  // The velocity the placement steps for; trotting, out_.trunk moves at it too (StanceReference
  // computes it the same way, and keeps the command's reference for a non-finite measurement).
  const Eigen::Vector3d velocity_target =
      stepping_velocity(out_.commanded, s.trunk_position, out_.gait.period, config_.position_loop);
  // A stand keeps the last trot's ramp for the touch-downs that end it.
  if (out_.gait.gait == GaitType::kTrot) ramp_ = (out_.gait.duty - 0.5) * out_.gait.period / 2;
  for (int f = 0; f < kFeet; ++f) {
    const FootPhase& ph = out_.gait.feet[f];
    if (ph.stance) {
      out_.force_cap[f] = force_cap(ph, full_force_, ramp_);
      was_stance_[f] = true;
      continue;
    }
    out_.force_cap[f] = 0;
    if (was_stance_[f]) {  // lift-off on this tick
      lift_off_[f] = s.foot_position[f];
      was_stance_[f] = false;
    }
    if (ph.time_left > config_.freeze_fraction * ph.duration) {
      FootholdInputs in;
      in.trunk_position = s.trunk_position;
      in.trunk_yaw = s.trunk_yaw;
      in.com = s.com;
      in.velocity = s.trunk_velocity;
      in.velocity_command = velocity_target;
      in.yaw_rate_command = out_.trunk.rpy_rate.z();
      in.nominal_offset = config_.nominal_offset[f];
      in.time_to_touchdown = ph.time_left;
      in.stance_duration = stance_duration;
      in.ground_height = config_.ground_height;
      out_.touch_down[f] = foothold(in, config_.foothold);
    }
    out_.swing[f] = swing_point(lift_off_[f], out_.touch_down[f], config_.swing_height, ph.duration, ph.time_in);
  }
  return out_;
}

}  // namespace qm::gait
