#include "qm/admittance/admittance_node.hpp"

#include <cmath>
#include <cstdio>

#include "qm/common/angles.hpp"
#include "qm/common/channels.hpp"
#include "qm/common/loop_trace.hpp"
#include "qm/common/robot_config.hpp"
#include "qm/robot_model/wrist_wrench.hpp"

namespace qm::admittance {

using model::GeneralizedState;
using model::RobotModel;

void add_node_options(CLI::App& app, AdmittanceNodeOptions& o) {
  add_config_option(app, "--config", o.config_paths, "admittance settings (config/admittance.toml)")->required();
  add_config_option(app, "--robot", o.robot_paths, "nominal pose (config/robot.toml)")->required();
  app.add_option("--model", o.model_path, "MJCF of the robot model (robots/scene.xml)")->required();
}

AdmittanceNode::AdmittanceNode(const AdmittanceNodeOptions& options, const NodeContext& ctx)
    : ctx_(ctx),
      config_(load_admittance_config(Config::load_layers(options.config_paths))),
      own_model_(options.shared_model ? nullptr : std::make_unique<model::RobotModel>(options.model_path)),
      model_(options.shared_model ? *options.shared_model : *own_model_),
      arm_velocity_filter_(config_.joint_velocity_cutoff_hz, config_.period),
      heartbeat_(ctx.lcm, ctx.name),
      commands_(heartbeat_, "qm_admittance"),
      subscriber_(heartbeat_, "qm_admittance"),
      seq_gate_(heartbeat_, "qm_admittance"),
      nominal_(model::standing_state(load_nominal_pose(Config::load_layers(options.robot_paths)))) {
  stance_reference_ = gait::StanceReference(config_.position_loop);
  c_held_ = heartbeat_.add_counter("held_ticks");
  c_saturated_ = heartbeat_.add_counter("saturated_ticks");
  c_resets_ = heartbeat_.add_counter("resets");
  c_ik_ = heartbeat_.add_counter("ik_failures");
  // Only the wrist option reads the F/T sensor: a model without one still runs the others.
  if (config_.trunk_force_estimate == TrunkForceEstimate::kGravityAndWrist)
    ft_in_ee_ = model::relative_site_pose(model_, "wrist_ft", "end_effector");
  // Default targets: the nominal pose, until an OPERATOR_CMD says otherwise.
  model_.update_kinematics(nominal_);
  target_.position = model_.ee_position();
  target_.orientation = Eigen::Quaterniond(model_.ee_rotation());
  trunk_reference_.head<3>() = nominal_.base_position;
  trunk_reference_.tail<3>() = RobotModel::rpy_from_rotation(nominal_.base_orientation.toRotationMatrix());
  arm_reference_ = nominal_.q.tail<6>();
  command_.trunk.position = trunk_reference_.head<3>();
  command_.trunk.rpy = trunk_reference_.tail<3>();
  command_.ee_position = target_.position;
  command_.ee_orientation = target_.orientation;
  subscriber_.subscribe(ctx.lcm, channel::kRobotState, &AdmittanceNode::on_state, this);
  subscriber_.subscribe(ctx.lcm, channel::kBaseState, &AdmittanceNode::on_base, this);
  subscriber_.subscribe(ctx.lcm, channel::kOperatorCommand, &AdmittanceNode::on_operator, this);
  subscriber_.subscribe(ctx.lcm, channel::kWbcDebug, &AdmittanceNode::on_wbc, this);
}

int AdmittanceNode::run() {
  start();
  spin(ctx_, heartbeat_);
  return finish();
}

void AdmittanceNode::start() {
  heartbeat_.set_state(qm::heartbeat_t::STATE_RUNNING, "ok");
}

int AdmittanceNode::finish() {
  heartbeat_.set_state(qm::heartbeat_t::STATE_STOPPING, "stopping");
  std::fprintf(stderr, "qm_admittance: %lld ticks, %lld held, %lld saturated\n", (long long)heartbeat_.ticks(),
               (long long)heartbeat_.counter(c_held_), (long long)heartbeat_.counter(c_saturated_));
  return 0;
}

void AdmittanceNode::on_state(const lcm::ReceiveBuffer*, const std::string&, const qm::robot_state_t* m) {
  // The HAL repeats state 0 until it is answered: offer refuses a seq joined already.
  if (!seq_gate_.admits(m->seq, joiner_.last_joined(), "ROBOT_STATE") || !joiner_.offer<kState>(*m)) return;
  t_in_ = ctx_.clock.now_ns();
  try_step(m->seq);
}

void AdmittanceNode::on_base(const lcm::ReceiveBuffer*, const std::string&, const qm::base_state_t* m) {
  if (seq_gate_.admits(m->seq, joiner_.last_joined(), "BASE_STATE") && joiner_.offer<kBase>(*m)) try_step(m->seq);
}

void AdmittanceNode::on_operator(const lcm::ReceiveBuffer*, const std::string&, const qm::operator_command_t* m) {
  commands_.receive(*m);
}

// The commands due at this tick: the trunk reference, the end-effector target (and the arm
// reference that reaches it), the gait.
void AdmittanceNode::apply_due_commands(int64_t utime) {
  commands_.apply_due(utime, [&](const gait::OperatorCommand& c) {
    command_ = c;
    const gait::TrunkReference r = gait::trunk_reference(c.trunk, c.utime);
    trunk_reference_.head<3>() = r.position;
    trunk_reference_.tail<3>() = r.rpy;
    const gait::WorldTarget t = gait::end_effector_target(c, r);
    target_.position = t.position;
    target_.orientation = t.orientation;
    // The arm reference is solved with the trunk at its reference; a target carried by the
    // trunk reference keeps it as the reference moves.
    update_arm_reference();
    plan_.request(c.gait, c.period, c.duty, c.utime);
  });
  const gait::GaitType running = plan_.gait_at(utime);
  if (running != gait_) {
    gait_ = running;
    bank_.initialized = false;  // re-initialized on a gait change
  }
}

void AdmittanceNode::on_wbc(const lcm::ReceiveBuffer*, const std::string&, const qm::wbc_debug_t* m) {
  bool finite = std::isfinite(m->stance_fz);
  for (double w : m->stance_wrench) finite = finite && std::isfinite(w);
  if (!finite) return;
  stance_fz_ = m->stance_fz;
  for (int i = 0; i < 6; ++i) stance_wrench_[i] = m->stance_wrench[i];
  have_wbc_ = true;
  bool tracking_finite = true;
  for (double f : m->arm_tracking_force) tracking_finite = tracking_finite && std::isfinite(f);
  arm_tracking_seq_ = tracking_finite ? m->seq : -1;  // a failed solve realized nothing
  if (tracking_finite)
    for (int i = 0; i < 6; ++i) arm_tracking_force_[i] = m->arm_tracking_force[i];
}

// The arm reference q0: the joint angles that reach the end-effector target with the trunk at
// its reference and the legs at their nominal angles.
void AdmittanceNode::update_arm_reference() {
  GeneralizedState s = nominal_;
  s.base_position = trunk_reference_.head<3>();
  s.base_orientation = Eigen::Quaterniond(RobotModel::rotation_from_rpy(trunk_reference_.tail<3>()));
  s.q.tail<6>() = arm_reference_;
  Eigen::Matrix<double, 6, 1> arm;
  if (solve_arm_ik(model_, s, target_, arm)) {
    arm_reference_ = arm;
  } else {
    heartbeat_.increment_counter(c_ik_);
    std::fprintf(stderr,
                 "qm_admittance: no arm configuration reaches the end-effector target; keeping the last reference\n");
  }
}

void AdmittanceNode::try_step(int64_t seq) {
  if (!joiner_.has<kState>(seq) || !joiner_.has<kBase>(seq)) return;
  joiner_.mark_joined(seq);
  trace::record(trace::Event::kAdmittanceIn, seq);
  const qm::robot_state_t& state = joiner_.get<kState>(seq);
  apply_due_commands(state.utime);
  // The trunk reference of this tick (moving under velocity commands) and the end-effector
  // target with it.
  // Trotting, the feet regulate the horizontal position and the stance follows the velocity
  // they step for; after a trot the reference blends back to the command's (the WBC's
  // LocomotionPlanner computes the same reference from the same ticks).
  const qm::base_state_t& b = joiner_.get<kBase>(seq);
  const Eigen::Vector3d measured(b.position[0], b.position[1], b.position[2]);
  const gait::GaitState gait_state = plan_.at(state.utime);
  const gait::TrunkReference r =
      stance_reference_.update(gait::trunk_reference(command_.trunk, state.utime), gait_state, measured, state.utime);
  const gait::WorldTarget t = gait::end_effector_target(command_, r);
  target_.position = t.position;
  target_.orientation = t.orientation;
  target_.velocity = t.velocity;
  BankInputs in = make_inputs(state, joiner_.get<kBase>(seq));
  for (int i = 0; i < 3; ++i) {
    in.q0[i] = r.position[i];
    in.q0[3 + i] = r.rpy[i];
    in.dq0[i] = r.velocity[i];
    in.dq0[3 + i] = r.rpy_rate[i];
    in.ddq0[i] = r.acceleration[i];
  }
  for (int i = 0; i < 6; ++i) in.q0[kFirstArmCoordinate + i] = arm_reference_[i];
  // Trotting, the feet hold the horizontal position; the stance's proxies hold its velocity.
  in.trunk_xy_on_velocity = gait_state.gait == gait::GaitType::kTrot;
  if (have_yaw_) in.q0[5] = in.q[5] + wrap_angle(in.q0[5] - in.q[5]);  // nearest turn
  const bool was_initialized = bank_.initialized;
  const BankOutputs out = step(config_, bank_, in);
  if (!was_initialized && bank_.initialized) heartbeat_.increment_counter(c_resets_);
  count(out, seq);
  publish(state, in, out);
  heartbeat_.add_tick();
  const double us = (ctx_.clock.now_ns() - t_in_) * 1e-3;
  heartbeat_.record_loop_time_us(us);
  heartbeat_.record_latency_us(us);
  heartbeat_.maybe_publish();
}

BankInputs AdmittanceNode::make_inputs(const qm::robot_state_t& state, const qm::base_state_t& base) {
  GeneralizedState s;
  s.base_position = Eigen::Vector3d(base.position[0], base.position[1], base.position[2]);
  s.base_orientation = Eigen::Quaterniond(base.orientation_wxyz[0], base.orientation_wxyz[1], base.orientation_wxyz[2],
                                          base.orientation_wxyz[3]);
  s.base_linear_velocity = Eigen::Vector3d(base.linear_velocity[0], base.linear_velocity[1], base.linear_velocity[2]);
  s.base_angular_velocity =
      Eigen::Vector3d(base.angular_velocity[0], base.angular_velocity[1], base.angular_velocity[2]);
  for (int i = 0; i < kNumJoints; ++i) {
    s.q[i] = state.q[i];
    s.qd[i] = state.qd[i];
  }
  arm_velocity_filter_.apply(s.qd, kFirstArmJoint);  // as qm_wbc filters them (WbcNode::solve)
  BankInputs in;
  const bool finite = s.base_position.allFinite() && s.base_orientation.coeffs().allFinite() &&
                      s.base_orientation.norm() > 0.5 && s.base_linear_velocity.allFinite() &&
                      s.base_angular_velocity.allFinite() && s.q.allFinite() && s.qd.allFinite();
  if (!finite) {
    in.q[0] = NAN;  // the bank holds its last output
    return in;
  }
  model_.update(s);
  in.tau_d = commanded_force(model_, target_, config_.impedance_stiffness, config_.impedance_damping);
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
  fill_measured_force(state, in);
  return in;
}

// tau_f: the arm's measured joint torques; the trunk's per configuration. fz: the stance's
// normal force, from the WBC's last solution (before the first one, the ground carries the weight).
void AdmittanceNode::fill_measured_force(const qm::robot_state_t& state, BankInputs& in) {
  for (int i = 0; i < 6; ++i) in.tau_f[kFirstArmCoordinate + i] = state.tau[kFirstArmJoint + i];
  Vector12 trunk{};
  in.push_xy = {0.0, 0.0};
  if (config_.trunk_force_estimate == TrunkForceEstimate::kGravity ||
      (config_.trunk_force_estimate == TrunkForceEstimate::kStance && !have_wbc_)) {
    trunk = to_admittance_force(model_, model_.gravity());
  } else if (config_.trunk_force_estimate == TrunkForceEstimate::kGravityAndWrist) {
    const Eigen::Vector3d f(state.wrist_force[0], state.wrist_force[1], state.wrist_force[2]);
    const Eigen::Vector3d t(state.wrist_torque[0], state.wrist_torque[1], state.wrist_torque[2]);
    // A non-finite reading must not reach the proxies: the trunk then sees the weight alone.
    const model::Vector6 fe =
        f.allFinite() && t.allFinite() ? model::end_effector_wrench(model_, ft_in_ee_, f, t) : model::Vector6::Zero();
    const Vector12 push = to_admittance_force(model_, model_.ee_jacobian().transpose() * fe);
    trunk = to_admittance_force(model_, model_.gravity());
    for (int i = 0; i < 6; ++i) trunk[i] -= push[i];
    in.push_xy = {push[0], push[1]};
  } else if (config_.trunk_force_estimate == TrunkForceEstimate::kStance) {
    model::VectorNv w = model::VectorNv::Zero();
    for (int i = 0; i < 6; ++i) w[i] = stance_wrench_[i];
    trunk = to_admittance_force(model_, w);
  }
  for (int i = 0; i < 6; ++i) in.tau_f[i] = trunk[i];
  in.fz = have_wbc_ ? stance_fz_ : model_.total_mass() * 9.81;
  // The measured torque of this state is what the command answering the previous seq applied.
  in.has_arm_tracking_applied = arm_tracking_seq_ >= 0 && arm_tracking_seq_ == state.seq - 1;
  in.arm_tracking_applied = arm_tracking_force_;
}

void AdmittanceNode::count(const BankOutputs& out, int64_t seq) {
  if (out.status == BankOutputs::Status::kHeld || out.status == BankOutputs::Status::kInvalid) {
    heartbeat_.increment_counter(c_held_);
    if (heartbeat_.counter(c_held_) <= 10) {
      std::fprintf(stderr, "qm_admittance: non-finite input at seq %lld: holding the last output\n", (long long)seq);
    }
  }
  bool saturated = false;
  for (int8_t x : out.saturated) saturated = saturated || x != 0;
  if (saturated) heartbeat_.increment_counter(c_saturated_);
}

void AdmittanceNode::publish(const qm::robot_state_t& state, const BankInputs& in, const BankOutputs& out) {
  msg_.seq = state.seq;
  msg_.utime = state.utime;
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
  msg_.trunk_xy_on_velocity = in.trunk_xy_on_velocity ? 1 : 0;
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
  trace::record(trace::Event::kAdmittanceOut, msg_.seq);
  ctx_.lcm.publish(channel::kProxy, &msg_);
}

}  // namespace qm::admittance
