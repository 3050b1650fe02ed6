#pragma once
// qm_operator's schedule: a list of timed locomotion commands (a TOML file of [[command]] tables,
// or one command from the command line), turned into OPERATOR_CMD messages whose trunk reference
// is continuous: each command starts where the previous one had brought the reference
// (gait::continue_with). Every message is checked as the receivers check it
// (gait::from_message): a schedule that any node would refuse is refused here, naming the entry.
//
//   [[command]]
//   t = 2.0            # robot time at which it takes effect [s]
//   gait = "trot"      # "stand" | "trot"
//   period = 0.5       # trot cycle [s]
//   duty = 0.6         # stance share of the cycle, (0.5, 0.8]
//   forward = 0.3      # [m/s], heading frame
//   lateral = 0.0      # [m/s]
//   yaw_rate = 0.0     # [rad/s]
//   height = 0.375     # trunk height [m]
// A value left out keeps the previous entry's (first entry: stand, 0.5 s, 0.6, at rest, the
// nominal height). The end-effector target is the nominal pose's, carried by the trunk reference.
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <qm/operator_command_t.hpp>

#include "qm/common/config.hpp"

namespace qm::op {

struct ScheduleEntry {
  double t = 0;
  std::string gait = "stand";
  double period = 0.5, duty = 0.6;
  double forward = 0, lateral = 0, yaw_rate = 0;
  double height = 0;  // 0: the nominal height
};

// [[command]] tables, in time order (refused: unknown keys, a time going back, an unknown gait).
std::vector<ScheduleEntry> load_schedule(const Config& c);

struct NominalPose3 {
  Eigen::Vector3d trunk_position = Eigen::Vector3d::Zero();  // world
  double trunk_yaw = 0;
  Eigen::Vector3d ee_in_trunk = Eigen::Vector3d::Zero();  // end-effector in the trunk frame
  Eigen::Quaterniond ee_orientation_in_trunk = Eigen::Quaterniond::Identity();
};

// The messages of the schedule, one per entry; throws ConfigError naming the entry that a
// receiver would refuse.
std::vector<qm::operator_command_t> build_commands(const std::vector<ScheduleEntry>& schedule,
                                                   const NominalPose3& nominal);

}  // namespace qm::op
