#pragma once
// The trunk reference the stance and the hand's target follow (docs/gait.md, "The stance follows
// the same velocity"): the command's while standing; while trotting the stepping reference (the
// measured horizontal position moving at the velocity the feet step for); and when a trot ends,
// a blend from where the trot left the trunk back to the command's, so that neither the reference
// nor the hand's target it carries jumps. The blend takes the position loop's time constant,
// 1 / K = (period / 2) / gain_per_step of the last trot (1 s by default), along a smoothstep (no
// jump in velocity at either end). qm_wbc's planner and qm_admittance each hold one and feed it
// the same ticks, so they compute the same reference.
#include <cstdint>

#include <Eigen/Core>

#include "qm/gait/gait_plan.hpp"
#include "qm/gait/trunk_reference.hpp"

namespace qm::gait {

class StanceReference {
 public:
  explicit StanceReference(const PositionLoop& loop = {}) : loop_(loop) {}

  // The reference at `utime` (non-decreasing), given the command's, the gait running and the
  // measured trunk position. A non-finite measurement leaves the command's reference (and starts
  // no blend).
  TrunkReference update(const TrunkReference& commanded, const GaitState& gait, const Eigen::Vector3d& measured,
                        int64_t utime);

 private:
  PositionLoop loop_;
  bool trotting_ = false;
  double last_period_ = 0;
  // The blend after a trot: the offset measured - commanded at its first tick, its start and length.
  bool blending_ = false;
  Eigen::Vector2d offset_ = Eigen::Vector2d::Zero();
  int64_t blend_start_ = 0;
  double blend_duration_ = 0;
};

}  // namespace qm::gait
