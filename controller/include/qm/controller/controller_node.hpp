#pragma once
// The controller node (the logic of qm_controller): the estimator, admittance and WBC nodes
// composed in one process on one thread, as the separate qm_estimator, qm_admittance and qm_wbc
// processes would run, but passing their messages in-process (memq://) instead of through the
// network stack. Only two messages of a tick cross a process boundary: ROBOT_STATE in, JOINT_CMD
// out. Why: each udpm hop costs a cross-process wake-up (docs/performance.md).
//
// The bridge between the buses:
//   - control bus (ctx.lcm) -> inside: ROBOT_STATE, OPERATOR_CMD, and SIM_TRUTH when the
//     estimator runs in truth mode. Of several states waiting, only the newest goes in: behind
//     its schedule, the controller answers the newest state next (skipped ones are counted);
//   - inside -> control bus: JOINT_CMD, the moment the WBC publishes it, and the nodes' HEARTBEATs;
//   - inside -> telemetry bus: BASE_STATE, PROXY and WBC_DEBUG, after
//     the JOINT_CMD of the tick went out (they are for logs and tools; nothing outside needs
//     them within the tick).
// The controller's own HEARTBEAT (its name, on the control bus) reports the worst state of the
// three nodes, so a supervisor that watches one process sees a fault in any of them.
// The admittance and the WBC share one RobotModel (when they load the same file): both update
// it at the tick's state, and the second update is skipped (counter model_updates_shared).
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <lcm/lcm-cpp.hpp>
#include <qm/heartbeat_t.hpp>

#include "qm/admittance/admittance_node.hpp"
#include "qm/common/node.hpp"
#include "qm/estimator/estimator_node.hpp"
#include "qm/wbc/wbc_node.hpp"

namespace qm::controller {

struct ControllerNodeOptions {
  estimator::EstimatorNodeOptions estimator;
  admittance::AdmittanceNodeOptions admittance;
  wbc::WbcNodeOptions wbc;
};

class ControllerNode {
 public:
  // ctx.lcm is the control bus; telemetry may be the same LCM instance.
  ControllerNode(const ControllerNodeOptions& options, const NodeContext& ctx, lcm::LCM& telemetry);
  int run();  // until ctx.stop; returns the exit code

  // One pass of the loop without waiting: every message already on the control bus, each with
  // everything it sets off inside. For tests that drive the node from their own thread.
  void handle_pending();

  const HeartbeatPublisher& heartbeat() const { return heartbeat_; }

 private:
  struct Outgoing {
    std::string channel;
    std::vector<uint8_t> data;
  };

  struct Held {
    std::string channel;
    std::vector<uint8_t> data;
    bool fresh = false;
  };

  void on_inbound(const lcm::ReceiveBuffer* rb, const std::string& channel);
  void hold(Held& h, const lcm::ReceiveBuffer* rb, const std::string& channel);
  void forward_inbound();
  void on_outbound(const lcm::ReceiveBuffer* rb, const std::string& channel);  // JOINT_CMD, HEARTBEAT
  void on_telemetry(const lcm::ReceiveBuffer* rb, const std::string& channel);
  void on_node_heartbeat(const lcm::ReceiveBuffer*, const std::string&, const qm::heartbeat_t* m);
  void drain_inside();
  void flush_telemetry();
  void publish_heartbeats();

  const NodeContext& ctx_;
  lcm::LCM& telemetry_;
  lcm::LCM inside_;
  NodeContext estimator_ctx_, admittance_ctx_, wbc_ctx_;
  std::unique_ptr<model::RobotModel> shared_model_;  // before the nodes that use it: outlives them
  std::unique_ptr<estimator::EstimatorNode> estimator_;
  std::unique_ptr<admittance::AdmittanceNode> admittance_;
  std::unique_ptr<wbc::WbcNode> wbc_;
  HeartbeatPublisher heartbeat_;
  std::vector<Outgoing> outgoing_;  // slots reused tick after tick: no allocation once warm
  std::size_t n_outgoing_ = 0;
  Held state_, truth_;              // the newest ROBOT_STATE and SIM_TRUTH not yet passed on
  std::vector<Outgoing> operator_;  // OPERATOR_CMDs not yet passed on
  std::size_t n_operator_ = 0;
  struct NodeState {
    std::string name;
    int8_t state = qm::heartbeat_t::STATE_STARTING;
    std::string status;
  };
  std::vector<NodeState> nodes_;
  int64_t state_in_ns_ = 0;
  int c_forwarded_commands_, c_skipped_states_, c_shared_model_;
};

}  // namespace qm::controller
