#include "qm/hal/hal_config.hpp"

#include "qm/common/robot_config.hpp"

namespace qm::hal {

LoopMode parse_loop_mode(const std::string& text) {
  if (text == "lockstep") return LoopMode::kLockstep;
  if (text == "realtime") return LoopMode::kRealtime;
  throw ConfigError("loop mode '" + text + "' is neither 'lockstep' nor 'realtime'");
}

HalConfig load_hal_loop_config(const Config& c) {
  HalConfig h;
  if (c.has("hal.mode")) {
    try {
      h.mode = parse_loop_mode(c.get_string("hal.mode"));
    } catch (const ConfigError& e) {
      c.fail("hal.mode", e.what());
    }
  }
  h.control_period = c.get_double("hal.control_period", h.control_period);
  if (!(h.control_period > 0 && h.control_period <= 0.01)) c.fail("hal.control_period", "must be in (0, 0.01] s");
  h.lockstep_timeout_ms = int(c.get_int("lockstep.timeout_ms", h.lockstep_timeout_ms));
  if (h.lockstep_timeout_ms <= 0) c.fail("lockstep.timeout_ms", "must be positive");
  h.startup_timeout_s = c.get_double("lockstep.startup_timeout_s", h.startup_timeout_s);
  if (!(h.startup_timeout_s > 0)) c.fail("lockstep.startup_timeout_s", "must be positive");
  h.watchdog_ms = int(c.get_int("watchdog.stale_ms", h.watchdog_ms));
  if (h.watchdog_ms <= 0) c.fail("watchdog.stale_ms", "must be positive");

  auto kd = c.get_doubles("damping.kd", kNumJoints);
  for (int i = 0; i < kNumJoints; ++i) {
    if (kd[i] < 0) c.fail("damping.kd", "gains must not be negative");
    h.sim.default_damping[i] = kd[i];
  }
  h.sim.control_period = h.control_period;
  return h;
}

HalConfig load_hal_config(const Config& c) {
  HalConfig h = load_hal_loop_config(c);
  sim::SimConfig& s = h.sim.sim;
  s.scene_path = resolve_path(c.get_string("sim.scene"), c.origin_of("sim.scene"));
  s.physics_timestep = c.get_double("sim.physics_timestep", s.physics_timestep);
  s.floor_friction = c.get_double("sim.floor_friction", s.floor_friction);
  std::string robot_path = resolve_path(c.get_string("sim.robot_config"), c.origin_of("sim.robot_config"));
  NominalPose pose = load_nominal_pose(Config::load(robot_path));
  s.base_position = pose.base_position;
  s.base_orientation_wxyz = pose.base_orientation_wxyz;
  s.joint_positions = pose.joint_positions;
  c.reject_unknown_keys();
  return h;
}

CanBackendConfig load_can_backend_config(const Config& c, const HalConfig& h) {
  CanBackendConfig b;
  load_hal_loop_config(c);  // the rest of the file (read for `h`), known here for reject_unknown_keys
  std::string layout_path = resolve_path(c.get_string("can.layout"), c.origin_of("can.layout"));
  b.layout = can::load_can_layout(Config::load(layout_path));
  b.control_period = h.control_period;
  b.lockstep = h.mode == LoopMode::kLockstep;
  b.default_damping = h.sim.default_damping;
  auto e = c.get_doubles("can.effort_limits", kNumJoints);
  for (int i = 0; i < kNumJoints; ++i) {
    if (!(e[i] > 0)) c.fail("can.effort_limits", "limits must be positive");
    b.effort_limits[i] = e[i];
  }
  c.reject_unknown_keys();
  return b;
}

}  // namespace qm::hal
