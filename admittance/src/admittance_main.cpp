// qm_admittance: the set-valued admittance process (the node: qm/admittance/admittance_node.hpp).
#include <CLI/CLI.hpp>

#include "qm/admittance/admittance_node.hpp"

int main(int argc, char** argv) {
  CLI::App app{"qm_admittance: set-valued admittance of the trunk pose and arm joints (PROXY at 1 kHz)"};
  qm::admittance::AdmittanceNodeOptions o;
  qm::StandardFlags flags{"admittance"};
  qm::add_standard_flags(app, flags);
  qm::admittance::add_node_options(app, o);
  CLI11_PARSE(app, argc, argv);
  return qm::run_node_main("qm_admittance", flags, [&](qm::NodeContext& ctx) {
    qm::admittance::AdmittanceNode node(o, ctx);
    return node.run();
  });
}
