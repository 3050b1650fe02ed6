#pragma once
// config/hal_sim.toml -> the HAL's settings. Relative paths are relative to the config file.
#include <string>

#include "qm/common/config.hpp"
#include "qm/hal/can_backend.hpp"
#include "qm/hal/sim_backend.hpp"

namespace qm::hal {

enum class LoopMode { kLockstep, kRealtime };

struct HalConfig {
  LoopMode mode = LoopMode::kLockstep;
  double control_period = 0.001;      // [s]
  int lockstep_timeout_ms = 100;      // wait for the answering command before counting a timeout
  double startup_timeout_s = 30;      // wait for the controller's first command
  int watchdog_ms = 20;               // command older than this -> damping (latched)
  SimBackendConfig sim;
};

LoopMode parse_loop_mode(const std::string& text);  // throws ConfigError
HalConfig load_hal_config(const Config& config);    // throws ConfigError / sim::SimError
// Only the loop, watchdog and damping settings (no [sim]): what every backend shares.
HalConfig load_hal_loop_config(const Config& config);
// config/hal_can.toml's [can]: the bus layout file and the effort limits, with the loop settings.
CanBackendConfig load_can_backend_config(const Config& config, const HalConfig& loop);

}  // namespace qm::hal
