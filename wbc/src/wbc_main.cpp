// qm_wbc: the whole-body controller process (the node: qm/wbc/wbc_node.hpp).
#include <CLI/CLI.hpp>

#include "qm/wbc/wbc_node.hpp"

int main(int argc, char** argv) {
  CLI::App app{"qm_wbc: hierarchical-QP whole-body controller (JOINT_CMD per ROBOT_STATE)"};
  qm::wbc::WbcNodeOptions o;
  qm::StandardFlags flags{"wbc"};
  qm::add_standard_flags(app, flags);
  qm::add_config_option(app, "--config", o.config_paths, "controller settings (config/wbc.toml)")->required();
  qm::add_config_option(app, "--admittance", o.admittance_paths,
                        "tracking gains and impedance (config/admittance.toml)")
      ->required();
  qm::add_config_option(app, "--robot", o.robot_paths, "nominal pose (config/robot.toml)")->required();
  app.add_option("--model", o.model_path, "MJCF of the robot model (robots/scene.xml)")->required();
  app.add_option("--mode", o.mode, "ours | ci, overrides the config")->check(CLI::IsMember({"ours", "ci"}));
  std::vector<int64_t> inject;
  app.add_option("--inject-qp-failures", inject,
                 "fault injection for tests: treat the solutions of COUNT ticks from SEQ as failed")
      ->expected(2)
      ->type_name("SEQ COUNT");
  CLI11_PARSE(app, argc, argv);
  if (inject.size() == 2 && inject[0] >= 0) {
    o.inject_from = inject[0];
    o.inject_count = inject[1];
  }
  return qm::run_node_main("qm_wbc", flags, [&](qm::NodeContext& ctx) {
    qm::wbc::WbcNode node(o, ctx);
    return node.run();
  });
}
