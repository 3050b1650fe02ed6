// qm_admittance: the set-valued admittance of the 12 admittance coordinates, once per tick.
// Consumes ROBOT_STATE and BASE_STATE (stepping when both of one seq are in, so it answers each
// seq exactly once, lockstep or realtime), OPERATOR_CMD (targets) and WBC_DEBUG (the stance
// force for the trunk bounds and tau_f); publishes PROXY with its outputs and every input the
// step used, so that any tick can be recomputed from a log alone.
//
// Ordering in lockstep: WBC_DEBUG of tick k is published before the JOINT_CMD that lets the HAL
// publish state k+1, and all of it reaches this process through one socket in send order, so
// tick k+1 always sees the solution of tick k.
#include <cmath>
#include <cstdio>

#include <CLI/CLI.hpp>
#include <qm/base_state_t.hpp>
#include <qm/operator_command_t.hpp>
#include <qm/proxy_state_t.hpp>
#include <qm/robot_state_t.hpp>
#include <qm/wbc_debug_t.hpp>

#include "qm/admittance/commanded_force.hpp"
#include "qm/common/angles.hpp"
#include "qm/common/channels.hpp"
#include "qm/common/clock.hpp"
#include "qm/common/process.hpp"
#include "qm/common/robot_config.hpp"

namespace qm::admittance {
namespace {

using model::GeneralizedState;
using model::RobotModel;

class AdmittanceProcess {
 public:
  AdmittanceProcess(const AdmittanceConfig& config, const NominalPose& nominal, const std::string& model_path,
                    lcm::LCM& lcm, const std::string& name)
      : config_(config), model_(model_path), lcm_(lcm), heartbeat_(lcm, name), nominal_(model::standing_state(nominal)) {
    c_held_ = heartbeat_.add_counter("held_ticks");
    c_saturated_ = heartbeat_.add_counter("saturated_ticks");
    c_resets_ = heartbeat_.add_counter("resets");
    c_ik_ = heartbeat_.add_counter("ik_failures");
    // Default targets: the nominal pose, until an OPERATOR_CMD says otherwise.
    model_.update_kinematics(nominal_);
    target_.position = model_.ee_position();
    target_.orientation = Eigen::Quaterniond(model_.ee_rotation());
    trunk_reference_.head<3>() = nominal_.base_position;
    trunk_reference_.tail<3>() = RobotModel::rpy_from_rotation(nominal_.base_orientation.toRotationMatrix());
    arm_reference_ = nominal_.q.tail<6>();
    for (auto& x : pending_) x.seq = -1;  // empty slots must not look like seq 0
    lcm_.subscribe(channel::kRobotState, &AdmittanceProcess::on_state, this);
    lcm_.subscribe(channel::kBaseState, &AdmittanceProcess::on_base, this);
    lcm_.subscribe(channel::kOperatorCommand, &AdmittanceProcess::on_operator, this);
    lcm_.subscribe(channel::kWbcDebug, &AdmittanceProcess::on_wbc, this);
  }

  int run() {
    heartbeat_.set_state(qm::heartbeat_t::STATE_RUNNING, "ok");
    while (!stop_requested()) {
      handle_lcm_for(lcm_, 20);
      heartbeat_.maybe_publish();
    }
    heartbeat_.set_state(qm::heartbeat_t::STATE_STOPPING, "stopping");
    std::fprintf(stderr, "qm_admittance: %lld ticks, %lld held, %lld saturated\n", (long long)heartbeat_.ticks(),
                 (long long)heartbeat_.counter(c_held_), (long long)heartbeat_.counter(c_saturated_));
    return 0;
  }

 private:
  // States wait here for the BASE_STATE of the same seq: where nothing downstream paces the HAL
  // on PROXY (the stand loop), the next state can arrive before the estimate of this one.
  static constexpr int kPending = 32;

  void on_state(const lcm::ReceiveBuffer*, const std::string&, const qm::robot_state_t* m) {
    if (m->seq <= last_seq_) return;  // the HAL repeats state 0 until it is answered
    pending_[m->seq % kPending] = *m;
    t_in_ = monotonic_ns();
    if (have_base_ && base_.seq == m->seq) try_step(pending_[m->seq % kPending]);
  }
  void on_base(const lcm::ReceiveBuffer*, const std::string&, const qm::base_state_t* m) {
    if (m->seq <= last_seq_) return;
    base_ = *m;
    have_base_ = true;
    const qm::robot_state_t& s = pending_[m->seq % kPending];
    if (s.seq == m->seq) try_step(s);
  }
  void on_operator(const lcm::ReceiveBuffer*, const std::string&, const qm::operator_command_t* m) {
    EndEffectorTarget t;
    t.position = Eigen::Vector3d(m->ee_target_position[0], m->ee_target_position[1], m->ee_target_position[2]);
    t.orientation = Eigen::Quaterniond(m->ee_target_orientation_wxyz[0], m->ee_target_orientation_wxyz[1],
                                       m->ee_target_orientation_wxyz[2], m->ee_target_orientation_wxyz[3]);
    bool finite = t.position.allFinite() && t.orientation.coeffs().allFinite() && t.orientation.norm() > 0.5;
    for (int i = 0; i < 3; ++i) finite = finite && std::isfinite(m->base_target_position[i]) && std::isfinite(m->base_target_rpy[i]);
    if (!finite) {
      std::fprintf(stderr, "qm_admittance: ignored an OPERATOR_CMD with non-finite or invalid targets\n");
      return;
    }
    t.orientation.normalize();
    bool changed = !t.position.isApprox(target_.position, 1e-12) ||
                   !t.orientation.coeffs().isApprox(target_.orientation.coeffs(), 1e-12);
    for (int i = 0; i < 3; ++i) {
      // The arm reference is solved with the trunk at its reference: a new trunk target moves it.
      changed = changed || trunk_reference_[i] != m->base_target_position[i] ||
                trunk_reference_[3 + i] != m->base_target_rpy[i];
      trunk_reference_[i] = m->base_target_position[i];
      trunk_reference_[3 + i] = m->base_target_rpy[i];
    }
    target_ = t;
    if (changed) update_arm_reference();
    if (m->gait != gait_) {
      gait_ = m->gait;
      bank_.initialized = false;  // reset on mode change
    }
  }
  void on_wbc(const lcm::ReceiveBuffer*, const std::string&, const qm::wbc_debug_t* m) {
    bool finite = std::isfinite(m->stance_fz);
    for (double w : m->stance_wrench) finite = finite && std::isfinite(w);
    if (!finite) return;
    stance_fz_ = m->stance_fz;
    for (int i = 0; i < 6; ++i) stance_wrench_[i] = m->stance_wrench[i];
    have_wbc_ = true;
  }

  // The arm reference q0: the joint angles that reach the end-effector target with the trunk at
  // its reference and the legs at their nominal angles.
  void update_arm_reference() {
    GeneralizedState s = nominal_;
    s.base_position = trunk_reference_.head<3>();
    s.base_orientation = Eigen::Quaterniond(RobotModel::rotation_from_rpy(trunk_reference_.tail<3>()));
    s.q.tail<6>() = arm_reference_;
    Eigen::Matrix<double, 6, 1> arm;
    if (solve_arm_ik(model_, s, target_, arm)) {
      arm_reference_ = arm;
    } else {
      heartbeat_.increment_counter(c_ik_);
      std::fprintf(stderr, "qm_admittance: no arm configuration reaches the end-effector target; keeping the last reference\n");
    }
  }

  void try_step(const qm::robot_state_t& state) {
    state_ = state;
    last_seq_ = state_.seq;
    GeneralizedState s;
    s.base_position = Eigen::Vector3d(base_.position[0], base_.position[1], base_.position[2]);
    s.base_orientation = Eigen::Quaterniond(base_.orientation_wxyz[0], base_.orientation_wxyz[1],
                                            base_.orientation_wxyz[2], base_.orientation_wxyz[3]);
    s.base_linear_velocity = Eigen::Vector3d(base_.linear_velocity[0], base_.linear_velocity[1], base_.linear_velocity[2]);
    s.base_angular_velocity = Eigen::Vector3d(base_.angular_velocity[0], base_.angular_velocity[1], base_.angular_velocity[2]);
    for (int i = 0; i < kNumJoints; ++i) {
      s.q[i] = state_.q[i];
      s.qd[i] = state_.qd[i];
    }
    BankInputs in;
    const bool finite = s.base_position.allFinite() && s.base_orientation.coeffs().allFinite() &&
                        s.base_orientation.norm() > 0.5 && s.base_linear_velocity.allFinite() &&
                        s.base_angular_velocity.allFinite() && s.q.allFinite() && s.qd.allFinite();
    if (finite) {
      model_.update(s);
      in.tau_d = commanded_force(model_, target_, config_.ee_stiffness, config_.ee_damping);
      const model::VectorAdm& y = model_.admittance_position();
      const model::VectorAdm& ydot = model_.admittance_velocity();
      for (int i = 0; i < kNumCoordinates; ++i) {
        in.q[i] = y[i];
        in.qd[i] = ydot[i];
      }
      // Yaw is continuous for the admittance: the model's yaw lives in (-pi, pi], and a jump of
      // 2 pi there would be a 2 pi error to every term of the law.
      if (have_yaw_) in.q[5] = yaw_ + wrap_angle(in.q[5] - yaw_);
      yaw_ = in.q[5];
      have_yaw_ = true;
      // tau_f: the arm's measured joint torques; the trunk's per configuration.
      for (int i = 0; i < 6; ++i) in.tau_f[kFirstArmCoordinate + i] = state_.tau[kFirstArmJoint + i];
      Vector12 trunk{};
      if (config_.trunk_force == TrunkForceEstimate::kGravity ||
          (config_.trunk_force == TrunkForceEstimate::kStance && !have_wbc_)) {
        trunk = to_admittance_force(model_, model_.gravity());
      } else if (config_.trunk_force == TrunkForceEstimate::kStance) {
        model::VectorNv w = model::VectorNv::Zero();
        for (int i = 0; i < 6; ++i) w[i] = stance_wrench_[i];
        trunk = to_admittance_force(model_, w);
      }
      for (int i = 0; i < 6; ++i) in.tau_f[i] = trunk[i];
      // Before the first WBC solution the ground carries the weight.
      in.fz = have_wbc_ ? stance_fz_ : model_.total_mass() * 9.81;
    } else {
      in.q[0] = NAN;  // held below
    }
    for (int i = 0; i < 6; ++i) {
      in.q0[i] = trunk_reference_[i];
      in.q0[kFirstArmCoordinate + i] = arm_reference_[i];
    }
    if (have_yaw_) in.q0[5] = in.q[5] + wrap_angle(in.q0[5] - in.q[5]);  // nearest turn
    const bool was_initialized = bank_.initialized;
    BankOutputs out = step(config_, bank_, in);
    if (!was_initialized && bank_.initialized) heartbeat_.increment_counter(c_resets_);
    if (out.status == BankOutputs::Status::kHeld || out.status == BankOutputs::Status::kInvalid) {
      heartbeat_.increment_counter(c_held_);
      if (heartbeat_.counter(c_held_) <= 10) {
        std::fprintf(stderr, "qm_admittance: non-finite input at seq %lld: holding the last output\n",
                     (long long)state_.seq);
      }
    }
    bool saturated = false;
    for (int8_t x : out.saturated) saturated = saturated || x != 0;
    if (saturated) heartbeat_.increment_counter(c_saturated_);
    publish(in, out);
    heartbeat_.add_tick();
    const double us = (monotonic_ns() - t_in_) * 1e-3;
    heartbeat_.record_loop_time_us(us);
    heartbeat_.record_latency_us(us);
    heartbeat_.maybe_publish();
  }

  void publish(const BankInputs& in, const BankOutputs& out) {
    msg_.seq = state_.seq;
    msg_.utime = state_.utime;
    for (int i = 0; i < kNumCoordinates; ++i) {
      msg_.p[i] = out.p[i];
      msg_.u[i] = out.u[i];
      msg_.u_dot[i] = out.u_dot[i];
      msg_.tau[i] = out.tau[i];
      msg_.saturated[i] = out.saturated[i];
      msg_.integral[i] = out.integral[i];
      msg_.q[i] = in.q[i];
      msg_.qd[i] = in.qd[i];
      msg_.tau_d[i] = in.tau_d[i];
      msg_.tau_f[i] = in.tau_f[i];
      msg_.lo[i] = out.lo[i];
      msg_.hi[i] = out.hi[i];
      msg_.q0[i] = in.q0[i];
      msg_.dq0[i] = in.dq0[i];
      msg_.ddq0[i] = in.ddq0[i];
    }
    msg_.period = config_.period;
    msg_.status = out.status == BankOutputs::Status::kHeld      ? qm::proxy_state_t::STATUS_HELD
                  : out.status == BankOutputs::Status::kReset   ? qm::proxy_state_t::STATUS_RESET
                  : out.status == BankOutputs::Status::kInvalid ? qm::proxy_state_t::STATUS_INVALID
                                                                : qm::proxy_state_t::STATUS_OK;
    const bool held = out.status == BankOutputs::Status::kHeld || out.status == BankOutputs::Status::kInvalid;
    if (held) {
      // The inputs were not usable: record the held outputs with finite inputs of the last tick.
      for (int i = 0; i < kNumCoordinates; ++i) {
        msg_.q[i] = last_valid_.q[i];
        msg_.qd[i] = last_valid_.qd[i];
        msg_.tau_d[i] = last_valid_.tau_d[i];
        msg_.tau_f[i] = last_valid_.tau_f[i];
      }
    } else {
      last_valid_ = in;
    }
    lcm_.publish(channel::kProxy, &msg_);
  }

  AdmittanceConfig config_;
  RobotModel model_;
  lcm::LCM& lcm_;
  HeartbeatPublisher heartbeat_;
  GeneralizedState nominal_;
  BankState bank_;
  BankInputs last_valid_;
  EndEffectorTarget target_;
  Eigen::Matrix<double, 6, 1> trunk_reference_, arm_reference_;
  int8_t gait_ = qm::operator_command_t::GAIT_STAND;
  qm::robot_state_t state_{};
  std::array<qm::robot_state_t, kPending> pending_{};
  qm::base_state_t base_{};
  bool have_base_ = false, have_wbc_ = false, have_yaw_ = false;
  double yaw_ = 0;  // the last measured yaw, unwrapped
  int64_t last_seq_ = -1;
  double stance_fz_ = 0;
  std::array<double, 6> stance_wrench_{};
  qm::proxy_state_t msg_{};
  int64_t t_in_ = 0;
  int c_held_, c_saturated_, c_resets_, c_ik_;
};

}  // namespace
}  // namespace qm::admittance

int main(int argc, char** argv) {
  CLI::App app{"qm_admittance: set-valued admittance of the trunk pose and arm joints (PROXY at 1 kHz)"};
  std::string config_path, robot_path, model_path, name = "admittance";
  app.add_option("--config", config_path, "admittance settings (config/admittance.toml)")->required();
  app.add_option("--robot", robot_path, "nominal pose (config/robot.toml)")->required();
  app.add_option("--model", model_path, "MJCF of the robot model (robots/scene.xml)")->required();
  app.add_option("--name", name, "process name in heartbeats");
  CLI11_PARSE(app, argc, argv);
  qm::install_stop_signals();
  try {
    auto config = qm::admittance::load_admittance_config(qm::Config::load(config_path));
    auto nominal = qm::load_nominal_pose(qm::Config::load(robot_path));
    auto lcm = qm::open_lcm();
    qm::admittance::AdmittanceProcess p(config, nominal, model_path, *lcm, name);
    return p.run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "qm_admittance: %s\n", e.what());
    return 2;
  }
}
