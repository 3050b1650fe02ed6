#pragma once
// Disturbances as data: a scenario's [[disturbance]] tables, applied by the simulator at their
// start time in simulated time, so lockstep runs with disturbances stay reproducible.
//
//   [[disturbance]]
//   id = 1                      # optional, default: index + 1
//   body = "base"               # MuJoCo body name
//   site = ""                   # optional point of application (a site on that body)
//   force = [50.0, 0.0, 0.0]    # [N]
//   torque = [0.0, 0.0, 0.0]    # [N m], optional
//   frame = "world"             # "world" (default) or "body"
//   start = 3.0                 # [s] simulated time
//   duration = 2.0              # [s]
#include <vector>

#include "qm/common/config.hpp"
#include "qm/sim/mujoco_sim.hpp"

namespace qm::sim {

// Throws ConfigError naming the table and key of a bad value.
std::vector<Disturbance> load_disturbances(const Config& scenario);

}  // namespace qm::sim
