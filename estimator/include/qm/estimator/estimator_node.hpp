#pragma once
// The estimator node (the logic of qm_estimator): answers every ROBOT_STATE with a BASE_STATE
// (same seq, exactly once) from the IMU + leg kinematics Kalman filter (base_estimator.hpp). The
// gait of the latest OPERATOR_CMD decides the stance feet. In truth mode it forwards SIM_TRUTH
// instead, marked SOURCE_TRUTH (debugging only).
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <qm/base_state_t.hpp>
#include <qm/operator_command_t.hpp>
#include <qm/robot_state_t.hpp>
#include <qm/sim_truth_t.hpp>

#include "qm/common/node.hpp"
#include "qm/estimator/base_estimator.hpp"
#include "qm/gait/gait_plan.hpp"
#include "qm/gait/operator_inbox.hpp"

namespace qm::estimator {

struct EstimatorNodeOptions {
  std::vector<std::string> config_paths;  // config/estimator.toml, then overlays
  bool truth = false;                     // forward SIM_TRUTH instead of estimating
};

// Nothing waits for BASE_STATE, so in lockstep the HAL may run ahead while this process is
// descheduled: a receive buffer of ~500 ticks of traffic keeps every state.
constexpr int kEstimatorReceiveBufferBytes = 2 * 1024 * 1024;

// qm_estimator's options (--config, --truth), for every program that runs this node.
void add_node_options(CLI::App& app, EstimatorNodeOptions& o);

class EstimatorNode {
 public:
  EstimatorNode(const EstimatorNodeOptions& options, const NodeContext& ctx);
  int run();  // start(), handle LCM until ctx.stop, finish(); returns the exit code
  // For a process that composes nodes on one thread (qm/controller/controller_node.hpp): the
  // heartbeat state before the first message, and the summary at the end.
  void start();
  int finish();

  const HeartbeatPublisher& heartbeat() const { return heartbeat_; }
  HeartbeatPublisher& heartbeat() { return heartbeat_; }

 private:
  void apply_gait(int64_t utime);
  void on_operator(const lcm::ReceiveBuffer*, const std::string&, const qm::operator_command_t* m);
  void on_state(const lcm::ReceiveBuffer*, const std::string&, const qm::robot_state_t* s);
  void on_truth(const lcm::ReceiveBuffer*, const std::string&, const qm::sim_truth_t* t);
  void report(const qm::robot_state_t& s, const StepReport& rep);
  void publish_estimate(const qm::robot_state_t& s);
  void finish_tick(int64_t t_in, bool latency);

  const NodeContext& ctx_;
  std::unique_ptr<BaseEstimator> est_;  // null in truth mode
  HeartbeatPublisher heartbeat_;
  gait::OperatorInbox commands_;   // after heartbeat_, which it counts in
  DecodingSubscriber subscriber_;  // after heartbeat_ too
  SeqGate seq_gate_;               // likewise
  EstimatorInput in_;
  qm::base_state_t out_{};
  int64_t last_seq_ = -1;
  gait::GaitPlan plan_;
  bool have_plan_ = false;
  int64_t last_reject_utime_ = 0;
  int c_imu_, c_joints_, c_gaps_, c_gait_, c_missed_;
};

}  // namespace qm::estimator
