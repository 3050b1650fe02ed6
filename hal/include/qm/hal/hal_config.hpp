#pragma once
// The HAL loop's settings (config/hal_sim.toml, config/hal_can.toml: [hal], [lockstep], [watchdog],
// [damping]), shared by every backend. Relative paths are relative to the file that gave them.
#include <string>

#include "qm/common/config.hpp"
#include "qm/hal/hardware_interface.hpp"
#include "qm/hal/joint_control.hpp"

namespace qm::hal {

enum class LoopMode { kLockstep, kRealtime };

// The defaults of the optional keys are the member initializers (config.hpp). [hal] is this
// struct's own table; the other tables' keys carry their table's name (lockstep.timeout_ms ->
// lockstep_timeout_ms, watchdog.stale_ms -> watchdog_stale_ms).
struct HalConfig {
  LoopMode mode = LoopMode::kLockstep;  // hal.mode: "lockstep" | "realtime"
  double control_period = 0.001;        // hal.control_period [s], in (0, 0.01]
  // hal.command_delay_ticks, 0 or 1: the command answering state k is applied from tick k + d.
  // 0: within the tick (the controller's answer holds up the physics). 1: the physics of tick k
  // runs with the answer to state k - 1 while the controller computes its answer to state k, on
  // another core: a declared one-tick delay (docs/performance.md, "The declared delay").
  int command_delay_ticks = 0;
  int lockstep_timeout_ms = 100;  // lockstep.timeout_ms: wait for the answering command before counting a timeout
  double lockstep_startup_timeout_s = 30;  // lockstep.startup_timeout_s [s]: wait for the controller's first command
  int watchdog_stale_ms = 20;              // watchdog.stale_ms: command older than this -> damping (latched)
  JointArray damping_kd{};                 // damping.kd (required) [N m s/rad]: damping mode and safe state
  // friction_compensation.file (optional, off without it) and .velocity_epsilon [rad/s]: identified
  // friction and torque gains applied to every torque command (joint_control.hpp).
  FrictionCompensation friction_compensation;
};

LoopMode parse_loop_mode(const std::string& text);  // throws ConfigError
// Only the loop, watchdog and damping settings (no [sim]): what every backend shares. Reads part
// of a file, so it does not check for unknown keys: the loader of the rest does.
HalConfig load_hal_loop_config(const Config& config);
// The backends' own parts: qm::sim::load_sim_hal_config (qm/sim/sim_backend.hpp) for
// config/hal_sim.toml, load_can_backend_config (qm/hal/can_backend.hpp) for config/hal_can.toml.

}  // namespace qm::hal
