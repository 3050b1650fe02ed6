#include "qm/sim/virtual_robot_config.hpp"

#include "qm/common/robot_config.hpp"

namespace qm::sim {

VirtualRobotConfig load_virtual_robot_config(const Config& c) {
  VirtualRobotConfig vc;
  if (c.has("robot.mode")) {
    std::string m = c.get_string("robot.mode");
    if (m != "lockstep" && m != "realtime") c.fail("robot.mode", "'" + m + "' is neither 'lockstep' nor 'realtime'");
    vc.lockstep = m == "lockstep";
  }
  vc.layout =
      can::load_can_layout(Config::load(resolve_path(c.get_string("robot.layout"), c.origin_of("robot.layout"))));
  vc.sim.scene_path = resolve_path(c.get_string("sim.scene"), c.origin_of("sim.scene"));
  vc.sim.physics_timestep = c.get_double("sim.physics_timestep", vc.sim.physics_timestep);
  vc.sim.floor_friction = c.get_double("sim.floor_friction", vc.sim.floor_friction);
  NominalPose pose =
      load_nominal_pose(Config::load(resolve_path(c.get_string("sim.robot_config"), c.origin_of("sim.robot_config"))));
  set_start_pose(vc.sim, pose);
  // As the sim HAL's (qm/sim/sim_backend.hpp): the hung-up identification scene's start height,
  // and known friction, actuator and drive-PD values to identify (off unless given).
  if (c.has("sim.base_position")) vc.sim.base_position = c.get_array<3>("sim.base_position");
  if (c.has("sim.actuator_truth")) {
    vc.sim.actuators =
        load_actuator_truth(resolve_path(c.get_string("sim.actuator_truth"), c.origin_of("sim.actuator_truth")));
  }
  c.reject_unknown_keys();
  return vc;
}

}  // namespace qm::sim
