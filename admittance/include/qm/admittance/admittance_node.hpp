#pragma once
// The set-valued admittance node (the logic of qm_admittance): the 12 admittance coordinates,
// once per tick. Consumes ROBOT_STATE and BASE_STATE (stepping when both of one seq are in, so
// it answers each seq exactly once, lockstep or realtime), OPERATOR_CMD (targets) and WBC_DEBUG
// (the stance force for the trunk bounds and tau_f); publishes PROXY with its outputs and every
// input the step used, so that any tick can be recomputed from a log alone.
//
// Ordering in lockstep: WBC_DEBUG of tick k is published before the JOINT_CMD that lets the HAL
// publish state k+1, and all of it reaches this node through one socket in send order, so tick
// k+1 always sees the solution of tick k.
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <qm/base_state_t.hpp>
#include <qm/operator_command_t.hpp>
#include <qm/proxy_state_t.hpp>
#include <qm/robot_state_t.hpp>
#include <qm/wbc_debug_t.hpp>

#include "qm/admittance/admittance_bank.hpp"
#include "qm/admittance/commanded_force.hpp"
#include "qm/common/joint_velocity_filter.hpp"
#include "qm/common/node.hpp"
#include "qm/gait/gait_plan.hpp"
#include "qm/gait/operator_inbox.hpp"
#include "qm/gait/stance_reference.hpp"
#include "qm/robot_model/robot_model.hpp"

namespace qm::admittance {

struct AdmittanceNodeOptions {
  std::vector<std::string> config_paths;  // config/admittance.toml, then overlays
  std::vector<std::string> robot_paths;   // config/robot.toml (nominal pose: default targets)
  std::string model_path;                 // robots/scene.xml
  // A process that composes nodes (qm_controller) may pass one model for the admittance and the
  // WBC: both update it at the same state each tick, and RobotModel computes that state once.
  // Not owned; it must outlive the node. nullptr: the node loads its own from model_path.
  model::RobotModel* shared_model = nullptr;
};

// qm_admittance's options (--config, --robot, --model), for every program that runs this node.
void add_node_options(CLI::App& app, AdmittanceNodeOptions& o);

class AdmittanceNode {
 public:
  AdmittanceNode(const AdmittanceNodeOptions& options, const NodeContext& ctx);
  int run();  // start(), handle LCM until ctx.stop, finish(); returns the exit code
  // For a process that composes nodes on one thread (qm/controller/controller_node.hpp): the
  // heartbeat state before the first message, and the summary at the end.
  void start();
  int finish();

  const HeartbeatPublisher& heartbeat() const { return heartbeat_; }
  HeartbeatPublisher& heartbeat() { return heartbeat_; }

 private:
  enum Channel { kState, kBase };

  void on_state(const lcm::ReceiveBuffer*, const std::string&, const qm::robot_state_t* m);
  void on_base(const lcm::ReceiveBuffer*, const std::string&, const qm::base_state_t* m);
  void on_operator(const lcm::ReceiveBuffer*, const std::string&, const qm::operator_command_t* m);
  void on_wbc(const lcm::ReceiveBuffer*, const std::string&, const qm::wbc_debug_t* m);

  void apply_due_commands(int64_t utime);
  void update_arm_reference();
  void try_step(int64_t seq);
  // The bank's inputs from the state and base of one seq; q[0] is NaN if they are unusable.
  BankInputs make_inputs(const qm::robot_state_t& state, const qm::base_state_t& base);
  void fill_measured_force(const qm::robot_state_t& state, BankInputs& in);
  void count(const BankOutputs& out, int64_t seq);
  void publish(const qm::robot_state_t& state, const BankInputs& in, const BankOutputs& out);

  const NodeContext& ctx_;
  AdmittanceConfig config_;
  std::unique_ptr<model::RobotModel> own_model_;  // unless options.shared_model
  model::RobotModel& model_;
  JointVelocityFilter<kNumArmJoints> arm_velocity_filter_;  // config_.joint_velocity_cutoff_hz
  HeartbeatPublisher heartbeat_;
  gait::OperatorInbox commands_;   // after heartbeat_, which it counts in
  DecodingSubscriber subscriber_;  // after heartbeat_ too
  SeqGate seq_gate_;               // likewise
  model::GeneralizedState nominal_;
  BankState bank_;
  BankInputs last_valid_;
  EndEffectorTarget target_;
  Eigen::Matrix<double, 6, 1> trunk_reference_, arm_reference_;
  // OPERATOR_CMD, applied at its utime: the command in force and the gait plan (the bank is
  // re-initialized on the tick the running gait changes).
  gait::OperatorCommand command_;
  gait::GaitPlan plan_;
  gait::StanceReference stance_reference_;  // from config_.position_loop
  gait::GaitType gait_ = gait::GaitType::kStand;
  // States wait here for the BASE_STATE of the same seq: where nothing downstream paces the HAL
  // on PROXY (the stand loop), the next state can arrive before the estimate of this one.
  SeqJoiner<qm::robot_state_t, qm::base_state_t> joiner_;
  bool have_wbc_ = false, have_yaw_ = false;
  double yaw_ = 0;  // the last measured yaw, unwrapped
  double stance_fz_ = 0;
  std::array<double, 6> stance_wrench_{};
  // WBC_DEBUG's arm_tracking_force and its seq (-1: none finite yet): the rest of the arm's
  // applied torque (BankInputs::arm_tracking_applied) uses it for the state of the next seq.
  std::array<double, 6> arm_tracking_force_{};
  int64_t arm_tracking_seq_ = -1;
  Eigen::Isometry3d ft_in_ee_ = Eigen::Isometry3d::Identity();  // the wrist F/T sensor in the EE frame
  qm::proxy_state_t msg_{};
  int64_t t_in_ = 0;
  int c_held_, c_saturated_, c_resets_, c_ik_;
};

}  // namespace qm::admittance
