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
  h.command_delay_ticks = int(c.get_int("hal.command_delay_ticks", h.command_delay_ticks));
  if (h.command_delay_ticks < 0 || h.command_delay_ticks > 1) c.fail("hal.command_delay_ticks", "must be 0 or 1");
  h.lockstep_timeout_ms = int(c.get_int("lockstep.timeout_ms", h.lockstep_timeout_ms));
  if (h.lockstep_timeout_ms <= 0) c.fail("lockstep.timeout_ms", "must be positive");
  h.lockstep_startup_timeout_s = c.get_double("lockstep.startup_timeout_s", h.lockstep_startup_timeout_s);
  if (!(h.lockstep_startup_timeout_s > 0)) c.fail("lockstep.startup_timeout_s", "must be positive");
  h.watchdog_stale_ms = int(c.get_int("watchdog.stale_ms", h.watchdog_stale_ms));
  if (h.watchdog_stale_ms <= 0) c.fail("watchdog.stale_ms", "must be positive");

  auto kd = c.get_doubles("damping.kd", kNumJoints);
  for (int i = 0; i < kNumJoints; ++i) {
    if (kd[i] < 0) c.fail("damping.kd", "gains must not be negative");
    h.damping_kd[i] = kd[i];
  }
  if (c.has("friction_compensation.file")) {
    const double eps = c.get_double("friction_compensation.velocity_epsilon", 0.02);
    h.friction_compensation = load_friction_compensation(
        resolve_path(c.get_string("friction_compensation.file"), c.origin_of("friction_compensation.file")), eps);
    const std::string v = c.get_string("friction_compensation.velocity", "desired");
    if (v != "desired" && v != "measured")
      c.fail("friction_compensation.velocity", "must be \"desired\" or \"measured\"");
    h.friction_compensation.use_measured_velocity = v == "measured";
  }
  return h;
}

}  // namespace qm::hal
