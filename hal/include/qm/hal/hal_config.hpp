#pragma once
// config/hal_sim.toml -> the HAL's settings. Relative paths are relative to the config file.
#include <string>

#include "qm/common/config.hpp"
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

}  // namespace qm::hal
