// qm_estimator: the base state estimator process (the node: qm/estimator/estimator_node.hpp).
#include <CLI/CLI.hpp>

#include "qm/estimator/estimator_node.hpp"

int main(int argc, char** argv) {
  CLI::App app{"qm_estimator: base state (IMU + leg kinematics Kalman filter), one BASE_STATE per ROBOT_STATE"};
  qm::estimator::EstimatorNodeOptions o;
  qm::StandardFlags flags{"estimator"};
  flags.receive_buffer_bytes = qm::estimator::kEstimatorReceiveBufferBytes;
  qm::add_standard_flags(app, flags);
  qm::estimator::add_node_options(app, o);
  CLI11_PARSE(app, argc, argv);
  return qm::run_node_main("qm_estimator", flags, [&](qm::NodeContext& ctx) {
    qm::estimator::EstimatorNode node(o, ctx);
    return node.run();
  });
}
