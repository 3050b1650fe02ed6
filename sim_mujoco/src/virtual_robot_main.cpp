// qm_virtual_robot: the MuJoCo robot behind CAN buses (the node: qm/sim/virtual_robot_node.hpp).
#include <CLI/CLI.hpp>

#include "qm/sim/virtual_robot_node.hpp"

int main(int argc, char** argv) {
  CLI::App app{"qm_virtual_robot: the MuJoCo robot behind CAN buses, every device emulated frame for frame"};
  qm::sim::VirtualRobotNodeOptions o;
  qm::StandardFlags flags{"robot"};
  qm::add_standard_flags(app, flags);
  qm::add_config_option(app, "--config", o.config_paths, "virtual robot configuration (config/virtual_robot.toml)")
      ->required();
  app.add_option("--mode", o.mode, "lockstep | realtime, overrides the config")
      ->check(CLI::IsMember({"lockstep", "realtime"}));
  app.add_option("--kill", o.kills,
                 "DEVICE@SECONDS: the device goes silent at that simulated time (RF_KFE@1.5, ft@2, imu@2)");
  app.add_option("--duration", o.duration_s, "stop after this much simulated time [s] (0: run until stopped)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--friction", o.friction, "floor sliding friction, overrides the config")->check(CLI::PositiveNumber);
  app.add_option("--disturbances", o.disturbances,
                 "scenario file whose [[disturbance]] tables are applied at their start time");
  CLI11_PARSE(app, argc, argv);
  return qm::run_node_main("qm_virtual_robot", flags, [&](qm::NodeContext& ctx) {
    const qm::sim::VirtualRobotConfig config = qm::sim::load_virtual_robot_node_config(o);
    qm::sim::VirtualRobotNode node(config, qm::sim::open_virtual_buses(config), o.duration_s, ctx);
    return node.run();
  });
}
