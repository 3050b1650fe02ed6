#include "qm/wbc/wbc_node.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include <mujoco/mujoco.h>

#include "qm/common/channels.hpp"
#include "qm/common/clock.hpp"
#include "qm/common/loop_trace.hpp"
#include "qm/common/robot_config.hpp"
#include "qm/wbc/message_inputs.hpp"

namespace qm::wbc {

using model::GeneralizedState;

void add_node_options(CLI::App& app, WbcNodeOptions& o, std::vector<int64_t>& inject) {
  add_config_option(app, "--config", o.config_paths, "controller settings (config/wbc.toml)")->required();
  add_config_option(app, "--admittance", o.admittance_paths, "tracking gains and impedance (config/admittance.toml)")
      ->required();
  add_config_option(app, "--robot", o.robot_paths, "nominal pose (config/robot.toml)")->required();
  app.add_option("--model", o.model_path, "MJCF of the robot model (robots/scene.xml)")->required();
  app.add_option("--mode", o.mode, "ours | ci, overrides the config")->check(CLI::IsMember({"ours", "ci"}));
  app.add_option("--inject-qp-failures", inject,
                 "fault injection for tests: treat the solutions of COUNT ticks from SEQ as failed")
      ->expected(2)
      ->type_name("SEQ COUNT");
}

void apply_fault_injection(const std::vector<int64_t>& inject, WbcNodeOptions& o) {
  if (inject.size() == 2 && inject[0] >= 0) {
    o.inject_from = inject[0];
    o.inject_count = inject[1];
  }
}

std::array<double, kNumJoints> actuator_effort_limits(const model::RobotModel& model) {
  const mjModel* mj = model.mujoco_model();
  std::array<double, kNumJoints> effort{};
  for (int i = 0; i < kNumJoints; ++i) {
    const int a = mj_name2id(mj, mjOBJ_ACTUATOR, std::string(kJointNames[i]).c_str());
    if (a < 0) throw std::runtime_error("robot model: no actuator for joint " + std::string(kJointNames[i]));
    effort[i] = mj->actuator_ctrlrange[2 * a + 1];
  }
  return effort;
}

namespace {
WbcConfig load_config(const WbcNodeOptions& o, const model::RobotModel& model) {
  WbcConfig c = load_wbc_config(Config::load_layers(o.config_paths), Config::load_layers(o.admittance_paths),
                                actuator_effort_limits(model));
  if (!o.mode.empty()) c.mode = parse_mode(o.mode);
  return c;
}

std::string running_status(Mode mode) {
  return std::string("ok, mode ") + mode_name(mode);
}
}  // namespace

namespace {
// Each foot's nominal point in the trunk's heading frame, from the nominal pose (level trunk).
gait::LocomotionConfig locomotion_config(gait::LocomotionConfig c, const model::RobotModel& nominal) {
  for (int f = 0; f < kNumFeet; ++f) {
    const Eigen::Vector3d r = nominal.foot_position(f) - nominal.admittance_position().head<3>();
    c.nominal_offset[f] = r.head<2>();
  }
  return c;
}

model::GeneralizedState nominal_state(const WbcNodeOptions& o) {
  return model::standing_state(load_nominal_pose(Config::load_layers(o.robot_paths)));
}

// Full force cap: twice the weight, so that only the hand-over ever binds.
gait::LocomotionPlanner make_planner(const gait::LocomotionConfig& c, const WbcNodeOptions& o, model::RobotModel& m) {
  m.update_kinematics(nominal_state(o));
  return gait::LocomotionPlanner(locomotion_config(c, m), 2.0 * m.total_mass() * 9.81);
}

// The nominal pose as the command in force before any OPERATOR_CMD: stand, trunk and
// end-effector where the nominal pose has them, fixed in the world.
gait::OperatorCommand nominal_command(const model::RobotModel& m) {
  gait::OperatorCommand c;
  c.trunk.position = m.admittance_position().head<3>();
  c.trunk.rpy = m.admittance_position().segment<3>(3);
  c.ee_position = m.ee_position();
  c.ee_orientation = Eigen::Quaterniond(m.ee_rotation());
  return c;
}
}  // namespace

WbcNode::WbcNode(const WbcNodeOptions& options, const NodeContext& ctx)
    : ctx_(ctx),
      inject_from_(options.inject_from),
      inject_count_(options.inject_count),
      own_model_(options.shared_model ? nullptr : std::make_unique<model::RobotModel>(options.model_path)),
      model_(options.shared_model ? *options.shared_model : *own_model_),
      config_(load_config(options, model_)),
      arm_velocity_filter_(config_.arm_velocity_cutoff_hz(), config_.velocity_filter_period),
      wbc_(config_),
      heartbeat_(ctx.lcm, ctx.name),
      commands_(heartbeat_, "qm_wbc"),
      subscriber_(heartbeat_, "qm_wbc"),
      seq_gate_(heartbeat_, "qm_wbc"),
      planner_(make_planner(config_.locomotion, options, model_)) {
  c_fail_ = heartbeat_.add_counter("qp_failures");
  c_damp_ = heartbeat_.add_counter("damping_requests");
  c_bad_ = heartbeat_.add_counter("non_finite_inputs");
  ft_in_ee_ = model::relative_site_pose(model_, "wrist_ft", "end_effector");
  model_.update_kinematics(nominal_state(options));
  command_ = nominal_command(model_);
  planner_.set_trunk_command(command_.trunk);
  inputs_.ee_target.position = model_.ee_position();
  inputs_.ee_target.orientation = Eigen::Quaterniond(model_.ee_rotation());
  for (int i = 0; i < 6; ++i) inputs_.q0[i] = model_.admittance_position()[i];
  cmd_.source = options.command_source.empty() ? ctx.name : options.command_source;
  subscriber_.subscribe(ctx.lcm, channel::kRobotState, &WbcNode::on_state, this);
  subscriber_.subscribe(ctx.lcm, channel::kBaseState, &WbcNode::on_base, this);
  subscriber_.subscribe(ctx.lcm, channel::kProxy, &WbcNode::on_proxy, this);
  subscriber_.subscribe(ctx.lcm, channel::kOperatorCommand, &WbcNode::on_operator, this);
}

int WbcNode::run() {
  start();
  spin(ctx_, heartbeat_);
  return finish();
}

void WbcNode::start() {
  heartbeat_.set_state(qm::heartbeat_t::STATE_RUNNING, running_status(config_.mode));
}

int WbcNode::finish() {
  heartbeat_.set_state(qm::heartbeat_t::STATE_STOPPING, "stopping");
  const Percentiles t = solve_times_.summarize();
  std::fprintf(stderr, "qm_wbc: mode %s, %lld ticks, %lld QP failures; solve time [us] p50 %.1f p99 %.1f max %.1f\n",
               mode_name(config_.mode), (long long)heartbeat_.ticks(), (long long)heartbeat_.counter(c_fail_), t.p50,
               t.p99, t.max);
  return 0;
}

void WbcNode::on_state(const lcm::ReceiveBuffer*, const std::string&, const qm::robot_state_t* m) {
  if (seq_gate_.admits(m->seq, joiner_.last_joined(), "ROBOT_STATE") && joiner_.offer<kState>(*m)) try_step(m->seq);
}
void WbcNode::on_base(const lcm::ReceiveBuffer*, const std::string&, const qm::base_state_t* m) {
  if (seq_gate_.admits(m->seq, joiner_.last_joined(), "BASE_STATE") && joiner_.offer<kBase>(*m)) try_step(m->seq);
}
void WbcNode::on_proxy(const lcm::ReceiveBuffer*, const std::string&, const qm::proxy_state_t* m) {
  if (seq_gate_.admits(m->seq, joiner_.last_joined(), "PROXY") && joiner_.offer<kProxy>(*m)) try_step(m->seq);
}

void WbcNode::on_operator(const lcm::ReceiveBuffer*, const std::string&, const qm::operator_command_t* m) {
  commands_.receive(*m);
}

void WbcNode::apply_due_commands(int64_t utime) {
  commands_.apply_due(utime, [&](const gait::OperatorCommand& c) {
    command_ = c;
    planner_.set_trunk_command(c.trunk);
    planner_.request_gait(c.gait, c.period, c.duty, c.utime);
  });
}

void WbcNode::plan_tick(int64_t utime) {
  gait::MeasuredState ms;
  ms.trunk_position = model_.admittance_position().head<3>();
  ms.trunk_yaw = model_.admittance_position()[5];
  ms.trunk_velocity = model_.admittance_velocity().head<3>();
  ms.com = model_.com();
  for (int f = 0; f < kNumFeet; ++f) ms.foot_position[f] = model_.foot_position(f);
  const gait::LocomotionOutput& g = planner_.update(utime, ms);
  for (int f = 0; f < kNumFeet; ++f) {
    inputs_.stance[f] = g.gait.feet[f].stance;
    inputs_.normal_force_cap[f] = g.force_cap[f];
    inputs_.swing_position[f] = g.swing[f].position;
    inputs_.swing_velocity[f] = g.swing[f].velocity;
    inputs_.swing_acceleration[f] = g.swing[f].acceleration;
  }
  for (int i = 0; i < 3; ++i) {
    inputs_.q0[i] = g.trunk.position[i];
    inputs_.q0[3 + i] = g.trunk.rpy[i];
    inputs_.q0_velocity[i] = g.trunk.velocity[i];
    inputs_.q0_velocity[3 + i] = g.trunk.rpy_rate[i];
    inputs_.q0_acceleration[i] = g.trunk.acceleration[i];
  }
  const gait::WorldTarget ee = gait::end_effector_target(command_, g.trunk);
  inputs_.ee_target.position = ee.position;
  inputs_.ee_target.orientation = ee.orientation;
  inputs_.ee_target.velocity = ee.velocity;
}

void WbcNode::try_step(int64_t seq) {
  if (!joiner_.has<kState>(seq) || !joiner_.has<kBase>(seq)) return;
  if (config_.mode == Mode::kOurs && !joiner_.has<kProxy>(seq)) return;
  joiner_.mark_joined(seq);
  const int64_t t_in = ctx_.clock.now_ns();
  trace::record(trace::Event::kWbcIn, seq);
  const qm::robot_state_t& s = joiner_.get<kState>(seq);
  const WbcOutput out = solve(s, joiner_.get<kBase>(seq), joiner_.get<kProxy>(seq));
  last_solved_seq_ = seq;
  solve_times_.add(out.solve_time_us);
  publish_debug(s, out);
  publish_command(s, out);
  heartbeat_.add_tick();
  const double us = (ctx_.clock.now_ns() - t_in) * 1e-3;
  heartbeat_.record_loop_time_us(us);
  heartbeat_.record_latency_us(us);
  heartbeat_.maybe_publish();
}

WbcOutput WbcNode::solve(const qm::robot_state_t& s, const qm::base_state_t& b, const qm::proxy_state_t& p) {
  GeneralizedState g;
  bool finite = to_generalized_state(s, b, g);
  // Mode ours: as qm_admittance filters them (AdmittanceNode::make_inputs). Not in mode cI
  // (WbcConfig::arm_velocity_cutoff_hz is 0 there): its impedance acts on the wrist as torque, a
  // loop of D_d / I = 0.5 / 0.0006 = 833 rad/s on joint 6 that no filter can lag by less than
  // 11 deg below the Nyquist frequency; filtered, cI passed 29 of the randomized set's 100 pushes
  // instead of 63, falling in 20 (measured at 7c3b9d0).
  arm_velocity_filter_.apply(g.qd, kFirstArmJoint);
  if (config_.mode == Mode::kOurs) finite = copy_proxy(p, inputs_) && finite;
  WbcOutput out;
  if (!finite) {
    heartbeat_.increment_counter(c_bad_);
    return out;  // ok = false: handled as a failed solve
  }
  model_.update(g);
  apply_due_commands(s.utime);
  plan_tick(s.utime);
  inputs_.ee_wrench_world = end_effector_wrench(model_, ft_in_ee_, s);
  out = wbc_.compute(model_, inputs_);
  if (s.seq >= inject_from_ && s.seq < inject_from_ + inject_count_) out.ok = false;  // fault injection
  return out;
}

void WbcNode::publish_debug(const qm::robot_state_t& s, const WbcOutput& out) {
  const auto& reports = wbc_.hqp().reports();
  dbg_.seq = s.seq;
  dbg_.utime = s.utime;
  dbg_.mode = config_.mode == Mode::kOurs ? qm::wbc_debug_t::MODE_OURS : qm::wbc_debug_t::MODE_CI;
  dbg_.num_levels = int32_t(reports.size());
  dbg_.level_residual.resize(reports.size());
  dbg_.qp_status.resize(reports.size());
  dbg_.qp_iterations.resize(reports.size());
  dbg_.active_constraints = 0;
  for (std::size_t i = 0; i < reports.size(); ++i) {
    dbg_.level_residual[i] = reports[i].equality_residual + reports[i].inequality_violation;
    dbg_.qp_status[i] = reports[i].status;
    dbg_.qp_iterations[i] = reports[i].working_set_changes;
    dbg_.active_constraints += reports[i].active_inequalities;
  }
  dbg_.solve_time_us = out.solve_time_us;
  const gait::LocomotionOutput& g = planner_.output();
  dbg_.gait = int8_t(g.gait.gait);
  dbg_.gait_phase = g.gait.cycle_phase;
  for (int i = 0; i < 3; ++i) {
    dbg_.trunk_reference[i] = g.commanded.position[i];
    dbg_.trunk_reference[3 + i] = g.commanded.rpy[i];
    dbg_.trunk_reference_rate[i] = g.commanded.velocity[i];
    dbg_.trunk_reference_rate[3 + i] = g.commanded.rpy_rate[i];
  }
  for (int f = 0; f < kNumFeet; ++f) {
    dbg_.normal_force_cap[f] = inputs_.stance[f] ? inputs_.normal_force_cap[f] : 0.0;
    for (int i = 0; i < 3; ++i) {
      dbg_.foot_target[f][i] = inputs_.stance[f] ? 0.0 : inputs_.swing_position[f][i];
      dbg_.touch_down[f][i] = inputs_.stance[f] ? 0.0 : g.touch_down[f][i];
    }
  }
  for (int f = 0; f < kNumFeet; ++f) {
    dbg_.contact[f] = inputs_.stance[f] ? 1 : 0;
    for (int i = 0; i < 3; ++i) dbg_.foot_force[f][i] = out.ok ? out.foot_force[f][i] : 0.0;
  }
  if (out.ok) {
    for (int i = 0; i < 6; ++i) dbg_.stance_wrench[i] = out.stance_wrench[i];
    dbg_.stance_fz = out.stance_wrench[2];
  }
  for (int i = 0; i < 6; ++i) dbg_.arm_tracking_force[i] = out.ok ? out.arm_tracking_force[i] : NAN;
  consecutive_failures_ = out.ok ? 0 : consecutive_failures_ + 1;
  dbg_.consecutive_failures = consecutive_failures_;
  ctx_.lcm.publish(channel::kWbcDebug, &dbg_);
}

void WbcNode::fill_damping() {
  cmd_.mode = qm::joint_command_t::MODE_DAMPING;
  for (int i = 0; i < kNumJoints; ++i) cmd_.tau_ff[i] = cmd_.q_des[i] = cmd_.qd_des[i] = cmd_.kp[i] = 0;
  for (int i = 0; i < kNumJoints; ++i) cmd_.kd[i] = config_.failure_fallback_kd[i];
}

void WbcNode::fill_last_with_damping() {
  cmd_.mode = qm::joint_command_t::MODE_TORQUE;
  for (int i = 0; i < kNumJoints; ++i) {
    cmd_.tau_ff[i] = have_last_ ? last_tau_[i] : 0.0;
    cmd_.q_des[i] = cmd_.qd_des[i] = cmd_.kp[i] = 0;
    cmd_.kd[i] = config_.failure_fallback_kd[i];
  }
}

void WbcNode::publish_command(const qm::robot_state_t& s, const WbcOutput& out) {
  cmd_.seq = s.seq;
  cmd_.utime = s.utime;
  if (damping_requested_) {
    // Latched: a controller that failed this often does not take the robot back by itself.
    fill_damping();
    if (!out.ok) heartbeat_.increment_counter(c_fail_);
  } else if (out.ok) {
    cmd_.mode = qm::joint_command_t::MODE_TORQUE;
    for (int i = 0; i < kNumJoints; ++i) {
      cmd_.tau_ff[i] = out.tau[i];
      cmd_.q_des[i] = cmd_.qd_des[i] = cmd_.kp[i] = cmd_.kd[i] = 0;
      last_tau_[i] = out.tau[i];
    }
    have_last_ = true;
    if (heartbeat_.state() != qm::heartbeat_t::STATE_RUNNING) {
      heartbeat_.set_state(qm::heartbeat_t::STATE_RUNNING, running_status(config_.mode));
    }
  } else {
    on_failure(s);
  }
  trace::record(trace::Event::kWbcOut, cmd_.seq);
  ctx_.lcm.publish(channel::kJointCommand, &cmd_);
}

void WbcNode::on_failure(const qm::robot_state_t& s) {
  heartbeat_.increment_counter(c_fail_);
  if (consecutive_failures_ >= config_.failure_max_in_a_row) {
    fill_damping();
    damping_requested_ = true;
    heartbeat_.increment_counter(c_damp_);
    std::fprintf(stderr, "qm_wbc: %d QP failures in a row: asking the HAL for damping\n", consecutive_failures_);
    heartbeat_.set_state(qm::heartbeat_t::STATE_DEGRADED, "QP failed repeatedly: damping requested");
    return;
  }
  fill_last_with_damping();  // a stale feed-forward with damping cannot run away
  if (heartbeat_.counter(c_fail_) <= 20) {
    const auto& reports = wbc_.hqp().reports();
    std::string why = "QP failed at seq " + std::to_string(s.seq);
    for (std::size_t i = 0; i < reports.size(); ++i) {
      if (reports[i].status > 0)
        why += ", level " + std::to_string(i + 1) + " status " + std::to_string(reports[i].status);
    }
    std::fprintf(stderr, "qm_wbc: %s\n", why.c_str());
  }
  // A fixed text: a status that changed every failing tick would publish a heartbeat per tick.
  heartbeat_.set_state(qm::heartbeat_t::STATE_DEGRADED, "QP failing: last valid torques with damping");
}

}  // namespace qm::wbc
