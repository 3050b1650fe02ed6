#pragma once
// What a tick of the controller needs of the gait (docs/gait.md): which feet are in stance, the
// swing feet's trajectory points, the cap on each stance foot's normal force, and the trunk
// reference. Holds the gait plan, the trunk command and, per foot, the lift-off point and the
// touch-down target (recomputed during the swing, frozen for its last `freeze_fraction`).
// A pure function of the commands and of the measured states it has been given, tick by tick.
#include <array>
#include <cstdint>

#include <Eigen/Core>

#include "qm/gait/foothold.hpp"
#include "qm/gait/gait_plan.hpp"
#include "qm/gait/stance_reference.hpp"
#include "qm/gait/swing_trajectory.hpp"
#include "qm/gait/trunk_reference.hpp"

namespace qm::gait {

struct LocomotionConfig {
  double swing_height = 0.08;    // apex above the line lift-off -> touch-down [m]
  double freeze_fraction = 0.2;  // the touch-down target is frozen for this last share of a swing
  // The normal-force hand-over (force_cap) takes half of each double support, (duty - 0.5) *
  // period / 2: the landing pair's ramp up and the lifting pair's ramp down never overlap.
  double ground_height = 0;  // z of a loaded foot's centre on flat ground [m]
  // The trunk's horizontal position through the foot placement (stepping_velocity); trotting,
  // the trunk reference is the stepping_reference (docs/gait.md, "Foot placement").
  PositionLoop position_loop;
  FootholdGains foothold;
  // Each foot's nominal point (under its hip at the nominal pose), trunk heading frame [m].
  std::array<Eigen::Vector2d, kFeet> nominal_offset{};
};

struct MeasuredState {
  Eigen::Vector3d trunk_position = Eigen::Vector3d::Zero();  // world
  double trunk_yaw = 0;
  Eigen::Vector3d trunk_velocity = Eigen::Vector3d::Zero();  // world
  Eigen::Vector3d com = Eigen::Vector3d::Zero();             // world
  std::array<Eigen::Vector3d, kFeet> foot_position{};        // world
};

struct LocomotionOutput {
  GaitState gait;
  TrunkReference trunk;                             // what the stance and the hand's target follow (StanceReference)
  TrunkReference commanded;                         // the commands' own reference (WBC_DEBUG, the walking metrics)
  std::array<SwingPoint, kFeet> swing{};            // swing feet only
  std::array<Eigen::Vector3d, kFeet> touch_down{};  // swing feet's current target
  std::array<double, kFeet> force_cap{};            // stance feet's normal-force cap [N]
};

class LocomotionPlanner {
 public:
  // `full_force`: the cap of a foot well inside its stance [N] (the robot's weight: any one
  // foot may carry all of it).
  LocomotionPlanner(const LocomotionConfig& config, double full_force);

  void set_trunk_command(const TrunkCommand& c) { trunk_cmd_ = c; }
  const TrunkCommand& trunk_command() const { return trunk_cmd_; }
  // GaitPlan::request; returns when the gait begins.
  int64_t request_gait(GaitType gait, double period, double duty, int64_t utime) {
    return plan_.request(gait, period, duty, utime);
  }
  const GaitPlan& plan() const { return plan_; }

  // The tick at `utime` (non-decreasing from call to call).
  const LocomotionOutput& update(int64_t utime, const MeasuredState& s);
  const LocomotionOutput& output() const { return out_; }
  const LocomotionConfig& config() const { return config_; }

 private:
  LocomotionConfig config_;
  double full_force_;
  GaitPlan plan_;
  TrunkCommand trunk_cmd_;
  LocomotionOutput out_;
  std::array<bool, kFeet> was_stance_{true, true, true, true};
  std::array<Eigen::Vector3d, kFeet> lift_off_{};
  StanceReference stance_reference_;
  double ramp_ = 0;  // of the last trot (a stand after it ends its hand-over with it)
};

}  // namespace qm::gait
