#pragma once
// The operator node (the logic of qm_operator): publishes the OPERATOR_CMDs of a schedule, each
// `lead` ahead of its utime by the robot's clock (ROBOT_STATE's utime), so that every receiver
// holds it before it is due and applies it on the same tick (operator_command_t.lcm).
#include <string>
#include <vector>

#include <qm/operator_command_t.hpp>
#include <qm/robot_state_t.hpp>

#include "qm/common/node.hpp"
#include "qm/operator/schedule.hpp"

namespace qm::op {

struct OperatorNodeOptions {
  std::string schedule_path;  // a [[command]] file; empty: the single command below
  ScheduleEntry single;       // with single_at < 0: due `lead` after the first state
  double single_at = -1;
  std::vector<std::string> robot_paths;  // config/robot.toml (nominal pose)
  std::string model_path;                // robots/scene.xml
  double lead = 0.1;                     // [s]
  bool exit_when_done = false;
};

void add_node_options(CLI::App& app, OperatorNodeOptions& o);

// The nominal pose's trunk and end-effector (in the trunk frame), from the model.
NominalPose3 nominal_pose(const std::vector<std::string>& robot_paths, const std::string& model_path);

class OperatorNode {
 public:
  OperatorNode(const OperatorNodeOptions& options, const NodeContext& ctx);
  int run();
  int sent() const { return next_; }
  int total() const { return int(commands_.size()); }

 private:
  void on_state(const lcm::ReceiveBuffer*, const std::string&, const qm::robot_state_t* m);

  const NodeContext& ctx_;
  OperatorNodeOptions options_;
  NominalPose3 nominal_;
  HeartbeatPublisher heartbeat_;
  DecodingSubscriber subscriber_;  // after heartbeat_, which it counts in
  std::vector<qm::operator_command_t> commands_;
  int next_ = 0;
  int c_sent_;
};

}  // namespace qm::op
