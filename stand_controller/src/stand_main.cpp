// qm_stand: joint PD to the nominal standing pose (the node: qm/stand/stand_node.hpp).
#include <CLI/CLI.hpp>

#include "qm/stand/stand_node.hpp"

int main(int argc, char** argv) {
  CLI::App app{"qm_stand: joint PD to the nominal standing pose (answers every ROBOT_STATE)"};
  qm::stand::StandNodeOptions o;
  qm::StandardFlags flags{"stand"};
  qm::add_standard_flags(app, flags);
  qm::add_config_option(app, "--config", o.config_paths, "gains (config/stand.toml)")->required();
  qm::add_config_option(app, "--robot", o.robot_paths, "nominal pose (config/robot.toml)")->required();
  CLI11_PARSE(app, argc, argv);
  return qm::run_node_main("qm_stand", flags, [&](qm::NodeContext& ctx) {
    qm::stand::StandNode node(o, ctx);
    return node.run();
  });
}
