#pragma once
// The whole-body controller node (the logic of qm_wbc). Answers each ROBOT_STATE seq exactly
// once, when the BASE_STATE (and, in mode "ours", the PROXY) of the same seq are in: WBC_DEBUG
// first, then the JOINT_CMD, so that the admittance sees this tick's stance force before the
// next state exists. A QP failure is never silent: the last valid torques go out with damping
// added, the failure is reported, and after failure.max_in_a_row failures in a row the HAL is
// told to damp (latched). OPERATOR_CMD is checked (gait/operator_command.hpp) and applied at its
// utime; the gait (gait/locomotion_planner.hpp) sets the stance set and the swing feet.
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <qm/base_state_t.hpp>
#include <qm/joint_command_t.hpp>
#include <qm/operator_command_t.hpp>
#include <qm/proxy_state_t.hpp>
#include <qm/robot_state_t.hpp>
#include <qm/wbc_debug_t.hpp>

#include "qm/common/joint_velocity_filter.hpp"
#include "qm/common/node.hpp"
#include "qm/common/window_stats.hpp"
#include "qm/gait/locomotion_planner.hpp"
#include "qm/gait/operator_inbox.hpp"
#include "qm/robot_model/robot_model.hpp"
#include "qm/wbc/whole_body_controller.hpp"

namespace qm::wbc {

struct WbcNodeOptions {
  std::vector<std::string> config_paths;      // config/wbc.toml, then overlays
  std::vector<std::string> admittance_paths;  // config/admittance.toml (tracking gains, impedance)
  std::vector<std::string> robot_paths;       // config/robot.toml (nominal pose: default targets)
  std::string model_path;                     // robots/scene.xml (model; leg effort limits)
  std::string mode;                           // "ours" | "ci" | "": the config's
  // Fault injection for tests: the solutions of inject_count ticks from seq inject_from are failed.
  int64_t inject_from = INT64_MAX;
  int64_t inject_count = 0;
  // JOINT_CMD.source, the name the HAL takes commands from ("": the node's own name). The
  // composed controller sets its process name, under which the launch names it to the HAL.
  std::string command_source;
  // One model shared with the admittance in a composed process (see AdmittanceNodeOptions);
  // not owned. nullptr: the node loads its own from model_path.
  model::RobotModel* shared_model = nullptr;
};

// qm_wbc's options (--config, --admittance, --robot, --model, --mode, --inject-qp-failures), for
// every program that runs this node (qm_wbc, qm_redrive). `inject` receives SEQ COUNT; pass it
// to apply_fault_injection after parsing.
void add_node_options(CLI::App& app, WbcNodeOptions& o, std::vector<int64_t>& inject);
void apply_fault_injection(const std::vector<int64_t>& inject, WbcNodeOptions& o);

// The leg effort limits of the robot description: the actuators' control ranges.
std::array<double, kNumJoints> actuator_effort_limits(const model::RobotModel& model);

class WbcNode {
 public:
  WbcNode(const WbcNodeOptions& options, const NodeContext& ctx);
  int run();  // start(), handle LCM until ctx.stop, finish(); returns the exit code
  // For a process that composes nodes on one thread (qm/controller/controller_node.hpp): the
  // heartbeat state before the first message, and the summary at the end.
  void start();
  int finish();

  const HeartbeatPublisher& heartbeat() const { return heartbeat_; }
  HeartbeatPublisher& heartbeat() { return heartbeat_; }
  // For tools that replay a log (qm_redrive --explain): the controller as it solved the last
  // tick, and that tick's seq (-1 before the first).
  const WholeBodyController& controller() const { return wbc_; }
  int64_t last_solved_seq() const { return last_solved_seq_; }

 private:
  enum Channel { kState, kBase, kProxy };

  void on_state(const lcm::ReceiveBuffer*, const std::string&, const qm::robot_state_t* m);
  void on_base(const lcm::ReceiveBuffer*, const std::string&, const qm::base_state_t* m);
  void on_proxy(const lcm::ReceiveBuffer*, const std::string&, const qm::proxy_state_t* m);
  void on_operator(const lcm::ReceiveBuffer*, const std::string&, const qm::operator_command_t* m);

  void try_step(int64_t seq);
  void apply_due_commands(int64_t utime);
  // The gait's part of the inputs at this tick: stance set, swing points, force caps, the trunk
  // reference (cI) and the end-effector target. `model_` must be updated.
  void plan_tick(int64_t utime);
  WbcOutput solve(const qm::robot_state_t& s, const qm::base_state_t& b, const qm::proxy_state_t& p);
  void publish_debug(const qm::robot_state_t& s, const WbcOutput& out);
  void publish_command(const qm::robot_state_t& s, const WbcOutput& out);
  void on_failure(const qm::robot_state_t& s);
  void fill_damping();            // MODE_DAMPING with the fallback gains
  void fill_last_with_damping();  // the last valid torques, with the fallback damping

  const NodeContext& ctx_;
  int64_t inject_from_, inject_count_;
  std::unique_ptr<model::RobotModel> own_model_;  // unless options.shared_model
  model::RobotModel& model_;
  WbcConfig config_;
  JointVelocityFilter<kNumArmJoints> arm_velocity_filter_;  // config_.joint_velocity_cutoff_hz
  WholeBodyController wbc_;
  int64_t last_solved_seq_ = -1;
  HeartbeatPublisher heartbeat_;
  gait::OperatorInbox commands_;   // after heartbeat_, which it counts in
  DecodingSubscriber subscriber_;  // after heartbeat_ too
  SeqGate seq_gate_;               // likewise
  Eigen::Isometry3d ft_in_ee_;
  WbcInputs inputs_;
  gait::LocomotionPlanner planner_;
  gait::OperatorCommand command_;  // the one in force
  SeqJoiner<qm::robot_state_t, qm::base_state_t, qm::proxy_state_t> joiner_;
  qm::wbc_debug_t dbg_{};
  qm::joint_command_t cmd_{};
  std::array<double, kNumJoints> last_tau_{};
  bool have_last_ = false, damping_requested_ = false;
  int consecutive_failures_ = 0;
  WindowStats solve_times_{1 << 17};
  int c_fail_, c_damp_, c_bad_;
};

}  // namespace qm::wbc
