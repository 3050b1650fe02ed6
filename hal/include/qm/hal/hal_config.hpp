#pragma once
// config/hal_sim.toml -> the HAL's settings. Relative paths are relative to the config file.
#include <string>

#include "qm/common/config.hpp"
#include "qm/hal/can_backend.hpp"
#include "qm/hal/sim_backend.hpp"

namespace qm::hal {

enum class LoopMode { kLockstep, kRealtime };

// The defaults of the optional keys are the member initializers (config.hpp). [hal] is this
// struct's own table; the other tables' keys carry their table's name (lockstep.timeout_ms ->
// lockstep_timeout_ms), except two fields kept under their old names because the node code uses them.
struct HalConfig {
  LoopMode mode = LoopMode::kLockstep;  // hal.mode: "lockstep" | "realtime"
  double control_period = 0.001;        // hal.control_period [s], in (0, 0.01]
  int lockstep_timeout_ms = 100;        // lockstep.timeout_ms: wait for the answering command before counting a timeout
  double startup_timeout_s = 30;        // lockstep.startup_timeout_s [s]: wait for the controller's first command
  int watchdog_ms = 20;                 // watchdog.stale_ms: command older than this -> damping (latched)
  SimBackendConfig sim;                 // damping.kd (required), [sim] (load_hal_config only)
};

LoopMode parse_loop_mode(const std::string& text);  // throws ConfigError
// config/hal_sim.toml, whole: refuses unknown keys. Throws ConfigError / sim::SimError.
HalConfig load_hal_config(const Config& config);
// Only the loop, watchdog and damping settings (no [sim]): what every backend shares. Reads part
// of a file, so it does not check for unknown keys: the loader of the rest does.
HalConfig load_hal_loop_config(const Config& config);
// config/hal_can.toml's [can]: the bus layout file and the effort limits, with the loop settings.
// Reads the whole file (the loop settings too, which it also checks): refuses unknown keys.
CanBackendConfig load_can_backend_config(const Config& config, const HalConfig& loop);

}  // namespace qm::hal
