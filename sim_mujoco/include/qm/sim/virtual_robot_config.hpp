#pragma once
// config/virtual_robot.toml -> the virtual robot's settings. Relative paths are relative to the
// file that gave them (an overlay's paths to the overlay).
#include "qm/common/config.hpp"
#include "qm/sim/virtual_robot.hpp"

namespace qm::sim {

// [robot] mode ("lockstep" | "realtime", default lockstep: VirtualRobotConfig::lockstep) and layout
// (the CAN layout file, required); [sim] scene and robot_config (required), physics_timestep and
// floor_friction (defaults: SimConfig). Refuses unknown keys. Leaves disturbances and kills empty.
VirtualRobotConfig load_virtual_robot_config(const Config& c);

}  // namespace qm::sim
