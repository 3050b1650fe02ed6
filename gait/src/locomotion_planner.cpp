#include "qm/gait/locomotion_planner.hpp"

namespace qm::gait {

LocomotionPlanner::LocomotionPlanner(const LocomotionConfig& config, double full_force)
    : config_(config), full_force_(full_force) {
  for (auto& p : lift_off_) p.setZero();
  for (auto& p : out_.touch_down) p.setZero();
}

const LocomotionOutput& LocomotionPlanner::update(int64_t utime, const MeasuredState& s) {
  out_.gait = plan_.at(utime);
  out_.trunk = trunk_reference(trunk_cmd_, utime);
  const double stance_duration = out_.gait.period * out_.gait.duty;
  const Eigen::Vector3d velocity_target = out_.trunk.velocity + position_correction(s);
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

// The velocity that brings the trunk back to its reference's horizontal position: the step pair
// of each half period corrects position_gain_per_step of the error. The velocity loop (the
// foot placement's one-stance gain) follows with a lag of about one step, so the error obeys
// e[n+1] = e[n] - g e[n-1], g the gain per step; g = 1/4 is its critically damped value.
Eigen::Vector3d LocomotionPlanner::position_correction(const MeasuredState& s) const {
  const double step = 0.5 * out_.gait.period;
  if (!(step > 0)) return Eigen::Vector3d::Zero();
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  v.head<2>() = config_.position_gain_per_step / step * (out_.trunk.position - s.trunk_position).head<2>();
  const double n = v.norm();
  if (n > config_.max_position_velocity) v *= config_.max_position_velocity / n;
  return v;
}

}  // namespace qm::gait
