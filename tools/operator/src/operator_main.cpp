// qm_operator: sends locomotion commands (OPERATOR_CMD) from a schedule file or the command line,
// timed by the robot's clock (the node: qm/operator/operator_node.hpp).
//   qm_operator --robot config/robot.toml --model robots/scene.xml --gait trot --forward 0.3
//   qm_operator --robot ... --model ... --schedule config/scenarios/trot_forward.toml
#include <CLI/CLI.hpp>

#include "qm/operator/operator_node.hpp"

int main(int argc, char** argv) {
  CLI::App app{"qm_operator: send gait and velocity commands (OPERATOR_CMD) by robot time"};
  qm::op::OperatorNodeOptions o;
  qm::StandardFlags flags{"operator"};
  qm::add_standard_flags(app, flags);
  qm::op::add_node_options(app, o);
  CLI11_PARSE(app, argc, argv);
  return qm::run_node_main("qm_operator", flags, [&](qm::NodeContext& ctx) {
    qm::op::OperatorNode node(o, ctx);
    return node.run();
  });
}
