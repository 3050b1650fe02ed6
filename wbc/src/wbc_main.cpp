// qm_wbc: the whole-body controller process (the node: qm/wbc/wbc_node.hpp).
#include <CLI/CLI.hpp>

#include "qm/wbc/wbc_node.hpp"

int main(int argc, char** argv) {
  CLI::App app{"qm_wbc: hierarchical-QP whole-body controller (JOINT_CMD per ROBOT_STATE)"};
  qm::wbc::WbcNodeOptions o;
  qm::StandardFlags flags{"wbc"};
  qm::add_standard_flags(app, flags);
  std::vector<int64_t> inject;
  qm::wbc::add_node_options(app, o, inject);
  CLI11_PARSE(app, argc, argv);
  qm::wbc::apply_fault_injection(inject, o);
  return qm::run_node_main("qm_wbc", flags, [&](qm::NodeContext& ctx) {
    qm::wbc::WbcNode node(o, ctx);
    return node.run();
  });
}
