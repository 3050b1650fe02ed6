// qm_wbc: the whole-body controller process. Answers each ROBOT_STATE seq exactly once, once the
// BASE_STATE (and, in mode "ours", the PROXY) of the same seq are in: WBC_DEBUG first, then the
// JOINT_CMD, so that the admittance sees this tick's stance force before the next state exists.
// A QP failure is never silent: the last valid torques go out with damping added, the failure
// is reported, and after failure.max_in_a_row failures in a row the HAL is told to damp.
#include <cmath>
#include <cstdio>

#include <CLI/CLI.hpp>
#include <mujoco/mujoco.h>
#include <qm/base_state_t.hpp>
#include <qm/joint_command_t.hpp>
#include <qm/operator_command_t.hpp>
#include <qm/proxy_state_t.hpp>
#include <qm/robot_state_t.hpp>
#include <qm/wbc_debug_t.hpp>

#include "qm/common/channels.hpp"
#include "qm/common/clock.hpp"
#include "qm/common/process.hpp"
#include "qm/common/robot_config.hpp"
#include "qm/wbc/message_inputs.hpp"
#include "qm/wbc/whole_body_controller.hpp"

namespace qm::wbc {
namespace {

using model::GeneralizedState;
using model::RobotModel;

class WbcProcess {
 public:
  static constexpr int kPending = 32;

  WbcProcess(const WbcConfig& config, const NominalPose& nominal, const std::string& model_path, lcm::LCM& lcm,
             const std::string& name, int64_t inject_from, int64_t inject_count)
      : inject_from_(inject_from),
        inject_count_(inject_count),
        config_(config), model_(model_path), wbc_(config), lcm_(lcm), heartbeat_(lcm, name) {
    c_fail_ = heartbeat_.add_counter("qp_failures");
    c_damp_ = heartbeat_.add_counter("damping_requests");
    c_bad_ = heartbeat_.add_counter("non_finite_inputs");
    ft_in_ee_ = relative_site_pose(model_, "wrist_ft", "end_effector");
    model_.update_kinematics(model::standing_state(nominal));
    inputs_.ee_target.position = model_.ee_position();
    inputs_.ee_target.orientation = Eigen::Quaterniond(model_.ee_rotation());
    for (int i = 0; i < 6; ++i) inputs_.q0[i] = model_.admittance_position()[i];
    cmd_.source = name;
    // Empty slots must not look like seq 0.
    for (auto& x : states_) x.seq = -1;
    for (auto& x : bases_) x.seq = -1;
    for (auto& x : proxies_) x.seq = -1;
    lcm_.subscribe(channel::kRobotState, &WbcProcess::on_state, this);
    lcm_.subscribe(channel::kBaseState, &WbcProcess::on_base, this);
    lcm_.subscribe(channel::kProxy, &WbcProcess::on_proxy, this);
    lcm_.subscribe(channel::kOperatorCommand, &WbcProcess::on_operator, this);
  }

  int run() {
    heartbeat_.set_state(qm::heartbeat_t::STATE_RUNNING, std::string("ok, mode ") + mode_name(config_.mode));
    while (!stop_requested()) {
      handle_lcm_for(lcm_, 20);
      heartbeat_.maybe_publish();
    }
    heartbeat_.set_state(qm::heartbeat_t::STATE_STOPPING, "stopping");
    Percentiles t = solve_times_.summarize();
    std::fprintf(stderr, "qm_wbc: mode %s, %lld ticks, %lld QP failures; solve time [us] p50 %.1f p99 %.1f max %.1f\n",
                 mode_name(config_.mode), (long long)heartbeat_.ticks(), (long long)heartbeat_.counter(c_fail_), t.p50,
                 t.p99, t.max);
    return 0;
  }

 private:
  void on_state(const lcm::ReceiveBuffer*, const std::string&, const qm::robot_state_t* m) {
    if (m->seq <= last_seq_) return;
    states_[m->seq % kPending] = *m;
    try_step(m->seq);
  }
  void on_base(const lcm::ReceiveBuffer*, const std::string&, const qm::base_state_t* m) {
    if (m->seq <= last_seq_) return;
    bases_[m->seq % kPending] = *m;
    try_step(m->seq);
  }
  void on_proxy(const lcm::ReceiveBuffer*, const std::string&, const qm::proxy_state_t* m) {
    if (m->seq <= last_seq_) return;
    proxies_[m->seq % kPending] = *m;
    try_step(m->seq);
  }
  void on_operator(const lcm::ReceiveBuffer*, const std::string&, const qm::operator_command_t* m) {
    bool finite = true;
    for (double x : m->ee_target_position) finite = finite && std::isfinite(x);
    for (double x : m->ee_target_orientation_wxyz) finite = finite && std::isfinite(x);
    for (int i = 0; i < 3; ++i) finite = finite && std::isfinite(m->base_target_position[i]) && std::isfinite(m->base_target_rpy[i]);
    double qn = 0;
    for (double x : m->ee_target_orientation_wxyz) qn += x * x;
    if (!finite || !(qn > 0.25)) {  // the same test as qm_admittance: both modes refuse the same commands
      std::fprintf(stderr, "qm_wbc: ignored an OPERATOR_CMD with non-finite or invalid targets\n");
      return;
    }
    inputs_.ee_target.position = Eigen::Vector3d(m->ee_target_position[0], m->ee_target_position[1], m->ee_target_position[2]);
    inputs_.ee_target.orientation = Eigen::Quaterniond(m->ee_target_orientation_wxyz[0], m->ee_target_orientation_wxyz[1],
                                                       m->ee_target_orientation_wxyz[2], m->ee_target_orientation_wxyz[3]).normalized();
    for (int i = 0; i < 3; ++i) {
      inputs_.q0[i] = m->base_target_position[i];
      inputs_.q0[3 + i] = m->base_target_rpy[i];
    }
    // Only standing is implemented by the gait side so far: every foot is in stance.
    inputs_.stance = {true, true, true, true};
  }

  void try_step(int64_t seq) {
    const qm::robot_state_t& s = states_[seq % kPending];
    const qm::base_state_t& b = bases_[seq % kPending];
    const qm::proxy_state_t& p = proxies_[seq % kPending];
    if (s.seq != seq || b.seq != seq) return;
    if (config_.mode == Mode::kOurs && p.seq != seq) return;
    if (seq <= last_seq_) return;
    last_seq_ = seq;
    const int64_t t_in = monotonic_ns();

    GeneralizedState g;
    bool finite = to_generalized_state(s, b, g);
    if (config_.mode == Mode::kOurs) finite = copy_proxy(p, inputs_) && finite;
    WbcOutput out;
    if (finite) {
      model_.update(g);
      inputs_.ee_wrench_world = end_effector_wrench(model_, ft_in_ee_, s);
      out = wbc_.compute(model_, inputs_);
      if (seq >= inject_from_ && seq < inject_from_ + inject_count_) out.ok = false;  // fault injection
    } else {
      heartbeat_.increment_counter(c_bad_);
    }
    solve_times_.add(out.solve_time_us);
    publish_debug(s, out);
    publish_command(s, out);
    heartbeat_.add_tick();
    const double us = (monotonic_ns() - t_in) * 1e-3;
    heartbeat_.record_loop_time_us(us);
    heartbeat_.record_latency_us(us);
    heartbeat_.maybe_publish();
  }

  void publish_debug(const qm::robot_state_t& s, const WbcOutput& out) {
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
    for (int f = 0; f < kNumFeet; ++f) {
      dbg_.contact[f] = inputs_.stance[f] ? 1 : 0;
      for (int i = 0; i < 3; ++i) dbg_.foot_force[f][i] = out.ok ? out.foot_force[f][i] : 0.0;
    }
    if (out.ok) {
      for (int i = 0; i < 6; ++i) dbg_.stance_wrench[i] = out.stance_wrench[i];
      dbg_.stance_fz = out.stance_wrench[2];
    }
    consecutive_failures_ = out.ok ? 0 : consecutive_failures_ + 1;
    dbg_.consecutive_failures = consecutive_failures_;
    lcm_.publish(channel::kWbcDebug, &dbg_);
  }

  void publish_command(const qm::robot_state_t& s, const WbcOutput& out) {
    cmd_.seq = s.seq;
    cmd_.utime = s.utime;
    if (damping_requested_) {
      // Latched: a controller that failed this often does not take the robot back by itself.
      cmd_.mode = qm::joint_command_t::MODE_DAMPING;
      for (int i = 0; i < kNumJoints; ++i) cmd_.tau_ff[i] = cmd_.q_des[i] = cmd_.qd_des[i] = cmd_.kp[i] = 0;
      for (int i = 0; i < kNumJoints; ++i) cmd_.kd[i] = config_.fallback_kd[i];
      if (!out.ok) heartbeat_.increment_counter(c_fail_);
    } else if (out.ok) {
      cmd_.mode = qm::joint_command_t::MODE_TORQUE;
      for (int i = 0; i < kNumJoints; ++i) {
        cmd_.tau_ff[i] = out.tau[i];
        cmd_.q_des[i] = cmd_.qd_des[i] = cmd_.kp[i] = cmd_.kd[i] = 0;
        last_tau_[i] = out.tau[i];
      }
      have_last_ = true;
      if (heartbeat_.state() != qm::heartbeat_t::STATE_RUNNING && !damping_requested_) {
        heartbeat_.set_state(qm::heartbeat_t::STATE_RUNNING, std::string("ok, mode ") + mode_name(config_.mode));
      }
    } else {
      heartbeat_.increment_counter(c_fail_);
      const auto& reports = wbc_.hqp().reports();
      std::string why = "QP failed at seq " + std::to_string(s.seq);
      for (std::size_t i = 0; i < reports.size(); ++i) {
        if (reports[i].status > 0) why += ", level " + std::to_string(i + 1) + " status " + std::to_string(reports[i].status);
      }
      if (consecutive_failures_ >= config_.max_failures_before_damping) {
        cmd_.mode = qm::joint_command_t::MODE_DAMPING;
        for (int i = 0; i < kNumJoints; ++i) cmd_.tau_ff[i] = cmd_.q_des[i] = cmd_.qd_des[i] = cmd_.kp[i] = 0;
        for (int i = 0; i < kNumJoints; ++i) cmd_.kd[i] = config_.fallback_kd[i];
        if (!damping_requested_) {
          damping_requested_ = true;
          heartbeat_.increment_counter(c_damp_);
          std::fprintf(stderr, "qm_wbc: %d QP failures in a row: asking the HAL for damping\n", consecutive_failures_);
          heartbeat_.set_state(qm::heartbeat_t::STATE_DEGRADED, "QP failed repeatedly: damping requested");
        }
      } else {
        // The last valid torques, with damping so that a stale feed-forward cannot run away.
        cmd_.mode = qm::joint_command_t::MODE_TORQUE;
        for (int i = 0; i < kNumJoints; ++i) {
          cmd_.tau_ff[i] = have_last_ ? last_tau_[i] : 0.0;
          cmd_.q_des[i] = cmd_.qd_des[i] = cmd_.kp[i] = 0;
          cmd_.kd[i] = config_.fallback_kd[i];
        }
        if (heartbeat_.counter(c_fail_) <= 20) std::fprintf(stderr, "qm_wbc: %s\n", why.c_str());
        // A fixed text: a status that changed every failing tick would publish a heartbeat per tick.
        heartbeat_.set_state(qm::heartbeat_t::STATE_DEGRADED, "QP failing: last valid torques with damping");
      }
    }
    lcm_.publish(channel::kJointCommand, &cmd_);
  }

  int64_t inject_from_, inject_count_;
  WbcConfig config_;
  RobotModel model_;
  WholeBodyController wbc_;
  lcm::LCM& lcm_;
  HeartbeatPublisher heartbeat_;
  Eigen::Isometry3d ft_in_ee_;
  WbcInputs inputs_;
  std::array<qm::robot_state_t, kPending> states_{};
  std::array<qm::base_state_t, kPending> bases_{};
  std::array<qm::proxy_state_t, kPending> proxies_{};
  int64_t last_seq_ = -1;
  qm::wbc_debug_t dbg_{};
  qm::joint_command_t cmd_{};
  std::array<double, kNumJoints> last_tau_{};
  bool have_last_ = false, damping_requested_ = false;
  int consecutive_failures_ = 0;
  WindowStats solve_times_{1 << 17};
  int c_fail_, c_damp_, c_bad_;
};

}  // namespace
}  // namespace qm::wbc

int main(int argc, char** argv) {
  CLI::App app{"qm_wbc: hierarchical-QP whole-body controller (JOINT_CMD per ROBOT_STATE)"};
  std::string config_path, admittance_path, robot_path, model_path, mode, name = "wbc";
  int rt_priority = 0;
  app.add_option("--config", config_path, "controller settings (config/wbc.toml)")->required();
  app.add_option("--admittance", admittance_path, "tracking gains and impedance (config/admittance.toml)")->required();
  app.add_option("--robot", robot_path, "nominal pose (config/robot.toml)")->required();
  app.add_option("--model", model_path, "MJCF of the robot model (robots/scene.xml)")->required();
  app.add_option("--mode", mode, "ours | ci, overrides the config");
  app.add_option("--name", name, "process name in heartbeats");
  app.add_option("--rt-priority", rt_priority, "run at SCHED_FIFO priority 1..99 with locked memory (0: normal)");
  std::vector<int64_t> inject{-1, 0};
  app.add_option("--inject-qp-failures", inject, "fault injection for tests: treat the solutions of COUNT ticks from SEQ as failed")
      ->expected(2)->type_name("SEQ COUNT");
  CLI11_PARSE(app, argc, argv);
  qm::install_stop_signals();
  if (rt_priority > 0) {
    std::string why = qm::set_realtime_priority(rt_priority);
    if (!why.empty()) std::fprintf(stderr, "qm_wbc: warning: staying at normal priority: %s\n", why.c_str());
  }
  try {
    // The leg limits come from the robot description (actuator ranges of the model).
    char err[1024] = "";
    mjModel* mj = mj_loadXML(model_path.c_str(), nullptr, err, sizeof(err));
    if (!mj) throw std::runtime_error("cannot load " + model_path + ": " + err);
    std::array<double, qm::kNumJoints> effort{};
    for (int i = 0; i < qm::kNumJoints; ++i) {
      int a = mj_name2id(mj, mjOBJ_ACTUATOR, std::string(qm::kJointNames[i]).c_str());
      if (a < 0) throw std::runtime_error(model_path + ": no actuator for joint " + std::string(qm::kJointNames[i]));
      effort[i] = mj->actuator_ctrlrange[2 * a + 1];
    }
    mj_deleteModel(mj);
    auto config = qm::wbc::load_wbc_config(qm::Config::load(config_path), qm::Config::load(admittance_path), effort);
    if (!mode.empty()) config.mode = qm::wbc::parse_mode(mode);
    auto nominal = qm::load_nominal_pose(qm::Config::load(robot_path));
    auto lcm = qm::open_lcm();
    qm::wbc::WbcProcess p(config, nominal, model_path, *lcm, name, inject[0] < 0 ? INT64_MAX : inject[0], inject[1]);
    return p.run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "qm_wbc: %s\n", e.what());
    return 2;
  }
}
