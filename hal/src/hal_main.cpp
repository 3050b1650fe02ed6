// qm_hal: the hardware abstraction process (the node: qm/hal/hal_node.hpp).
#include <CLI/CLI.hpp>

#include "qm/hal/hal_node.hpp"

int main(int argc, char** argv) {
  CLI::App app{"qm_hal: hardware abstraction layer (ROBOT_STATE out, JOINT_CMD in, 1 kHz)"};
  qm::hal::HalNodeOptions o;
  qm::hal::HalRunLimits limits;
  qm::StandardFlags flags{"hal"};
  qm::add_standard_flags(app, flags);
  app.add_option("--backend", o.backend, "robot backend: sim (MuJoCo) | can (SocketCAN buses)")
      ->check(CLI::IsMember({"sim", "can"}));
  qm::add_config_option(app, "--config", o.config_paths, "HAL configuration (config/hal_sim.toml, config/hal_can.toml)")
      ->required();
  qm::add_config_option(app, "--robot", o.robot_paths,
                        "sim: start pose (config/robot.toml) instead of sim.robot_config's");
  app.add_option("--mode", o.mode, "loop mode, overrides the config")->check(CLI::IsMember({"lockstep", "realtime"}));
  app.add_option("--command-delay-ticks", o.command_delay_ticks,
                 "0: apply the answer to state k within tick k; 1: from tick k+1 (overrides hal.command_delay_ticks)")
      ->check(CLI::Range(0, 1));
  app.add_option("--duration", limits.duration_s, "stop after this much robot time [s] (0: run until stopped)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--friction", o.friction, "sim: floor sliding friction, overrides the config")
      ->check(CLI::PositiveNumber);
  app.add_option("--scene", o.scene, "sim: MJCF scene, overrides the config");
  app.add_option("--disturbances", o.disturbances,
                 "sim: scenario file whose [[disturbance]] tables are applied at their simulated start time");
  app.add_option("--controller", limits.controller,
                 "take JOINT_CMD only from this source (the controller's process name); default: any, with a warning");
  app.add_option("--stats", limits.stats_path,
                 "write run-wide loop figures (ticks, overruns, latency) as JSON here at exit");
  CLI11_PARSE(app, argc, argv);
  return qm::run_node_main("qm_hal", flags, [&](qm::NodeContext& ctx) {
    qm::hal::HalRun r = qm::hal::make_backend(o);
    qm::hal::HalNode node(r.config, std::move(r.backend), limits, ctx);
    return node.run();
  });
}
