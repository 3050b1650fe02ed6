// qm_stand: answers every ROBOT_STATE with a JOINT_CMD holding the nominal standing pose.
#include <cstdio>

#include <CLI/CLI.hpp>
#include <qm/joint_command_t.hpp>
#include <qm/robot_state_t.hpp>

#include "qm/common/channels.hpp"
#include "qm/common/clock.hpp"
#include "qm/common/process.hpp"
#include "qm/stand/stand_controller.hpp"

namespace {

class StandProcess {
 public:
  StandProcess(const qm::stand::StandConfig& config, lcm::LCM& lcm, const std::string& name)
      : controller_(config), lcm_(lcm), heartbeat_(lcm, name) {
    c_bad_state_ = heartbeat_.add_counter("non_finite_states");
    cmd_.source = name;
    lcm_.subscribe(qm::channel::kRobotState, &StandProcess::on_state, this);
  }

  int run() {
    heartbeat_.set_state(qm::heartbeat_t::STATE_RUNNING, "ok");
    while (!qm::stop_requested()) {
      qm::handle_lcm_for(lcm_, 20);
      heartbeat_.maybe_publish();
    }
    heartbeat_.set_state(qm::heartbeat_t::STATE_STOPPING, "stopping");
    std::fprintf(stderr, "qm_stand: answered %lld states\n", (long long)heartbeat_.ticks());
    return 0;
  }

 private:
  void on_state(const lcm::ReceiveBuffer*, const std::string&, const qm::robot_state_t* s) {
    // Each state is answered exactly once: the HAL repeats state 0 until it hears from us.
    if (s->seq <= last_seq_) return;
    last_seq_ = s->seq;
    const int64_t t_in = qm::monotonic_ns();
    qm::stand::JointArray q, qd;
    for (int i = 0; i < qm::kNumJoints; ++i) {
      q[i] = s->q[i];
      qd[i] = s->qd[i];
    }
    qm::stand::StandCommand c = controller_.step(s->utime * 1e-6, q, qd);
    cmd_.seq = s->seq;
    cmd_.utime = s->utime;
    if (c.damping) {
      heartbeat_.increment_counter(c_bad_state_);
      heartbeat_.set_state(qm::heartbeat_t::STATE_DEGRADED, "non-finite ROBOT_STATE: asking for damping");
    }
    cmd_.mode = c.damping ? qm::joint_command_t::MODE_DAMPING : qm::joint_command_t::MODE_TORQUE;
    for (int i = 0; i < qm::kNumJoints; ++i) {
      cmd_.tau_ff[i] = 0;
      cmd_.qd_des[i] = 0;
      cmd_.q_des[i] = c.damping ? 0 : c.q_des[i];
      cmd_.kp[i] = c.damping ? 0 : c.kp[i];
      cmd_.kd[i] = c.damping ? 0 : c.kd[i];
    }
    lcm_.publish(qm::channel::kJointCommand, &cmd_);
    heartbeat_.add_tick();
    heartbeat_.record_loop_time_us((qm::monotonic_ns() - t_in) * 1e-3);
    heartbeat_.maybe_publish();
  }

  qm::stand::StandController controller_;
  lcm::LCM& lcm_;
  qm::HeartbeatPublisher heartbeat_;
  qm::joint_command_t cmd_{};
  int64_t last_seq_ = -1;
  int c_bad_state_;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"qm_stand: joint PD to the nominal standing pose (answers every ROBOT_STATE)"};
  std::string config_path, robot_path, name = "stand";
  app.add_option("--config", config_path, "gains (config/stand.toml)")->required();
  app.add_option("--robot", robot_path, "nominal pose (config/robot.toml)")->required();
  app.add_option("--name", name, "process name in heartbeats");
  int rt_priority = 0;
  app.add_option("--rt-priority", rt_priority, "run at SCHED_FIFO priority 1..99 with locked memory (0: normal)");
  CLI11_PARSE(app, argc, argv);
  if (rt_priority > 0) {
    std::string why = qm::set_realtime_priority(rt_priority);
    if (!why.empty()) std::fprintf(stderr, "%s: warning: staying at normal priority: %s\n", "qm_stand", why.c_str());
  }
  qm::install_stop_signals();
  try {
    auto config = qm::stand::load_stand_config(qm::Config::load(config_path), qm::Config::load(robot_path));
    auto lcm = qm::open_lcm();
    StandProcess p(config, *lcm, name);
    return p.run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "qm_stand: %s\n", e.what());
    return 2;
  }
}
