// qm_estimator: answers every ROBOT_STATE with a BASE_STATE (same seq, exactly once), from the
// IMU + leg kinematics Kalman filter (qm/estimator/base_estimator.hpp). The gait of the latest
// OPERATOR_CMD decides the stance feet. --truth forwards SIM_TRUTH instead, marked
// SOURCE_TRUTH (debugging only).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>
#include <qm/base_state_t.hpp>
#include <qm/operator_command_t.hpp>
#include <qm/robot_state_t.hpp>
#include <qm/sim_truth_t.hpp>

#include "qm/common/channels.hpp"
#include "qm/common/clock.hpp"
#include "qm/common/process.hpp"
#include "qm/estimator/base_estimator.hpp"

namespace {

using qm::estimator::BaseEstimator;

// Nothing waits for BASE_STATE yet, so in lockstep the HAL may run ahead while this process is
// descheduled: a receive buffer of ~500 ticks of traffic (2 MiB) keeps every state. The URL is
// LCM_DEFAULT_URL (set by the supervisor) with recv_buf_size added, as the supervisor's logger does.
std::string lcm_url_with_receive_buffer() {
  const char* env = std::getenv("LCM_DEFAULT_URL");
  std::string url = env && *env ? env : "udpm://239.255.76.67:7667?ttl=0";
  if (url.rfind("udpm://", 0) != 0 || url.find("recv_buf_size=") != std::string::npos) return url;
  return url + (url.find('?') == std::string::npos ? "?" : "&") + "recv_buf_size=2097152";
}

class EstimatorProcess {
 public:
  EstimatorProcess(std::unique_ptr<BaseEstimator> est, lcm::LCM& lcm, const std::string& name)
      : est_(std::move(est)), lcm_(lcm), heartbeat_(lcm, name) {
    c_imu_ = heartbeat_.add_counter("rejected_imu_samples");
    c_joints_ = heartbeat_.add_counter("rejected_joint_samples");
    c_gaps_ = heartbeat_.add_counter("time_gaps");
    c_gait_ = heartbeat_.add_counter("stance_from_gait");
    c_missed_ = heartbeat_.add_counter("missed_states");
    if (est_) {
      lcm_.subscribe(qm::channel::kRobotState, &EstimatorProcess::on_state, this);
      lcm_.subscribe(qm::channel::kOperatorCommand, &EstimatorProcess::on_operator, this);
    } else {
      lcm_.subscribe(qm::channel::kSimTruth, &EstimatorProcess::on_truth, this);
    }
  }

  int run() {
    if (est_) {
      heartbeat_.set_state(qm::heartbeat_t::STATE_RUNNING, "ok");
    } else {
      heartbeat_.set_state(qm::heartbeat_t::STATE_DEGRADED,
                           "--truth: forwarding SIM_TRUTH as BASE_STATE (SOURCE_TRUTH), debugging only");
    }
    while (!qm::stop_requested()) {
      qm::handle_lcm_for(lcm_, 20);
      heartbeat_.maybe_publish();
    }
    heartbeat_.set_state(qm::heartbeat_t::STATE_STOPPING, "stopping");
    std::fprintf(stderr, "qm_estimator: answered %lld states, missed %lld, rejected %lld IMU samples\n",
                 (long long)heartbeat_.ticks(), (long long)heartbeat_.counter(c_missed_),
                 (long long)heartbeat_.counter(c_imu_));
    return 0;
  }

 private:
  void on_operator(const lcm::ReceiveBuffer*, const std::string&, const qm::operator_command_t* m) {
    qm::estimator::GaitCommand g;
    switch (m->gait) {
      case qm::operator_command_t::GAIT_STAND: g.gait = qm::estimator::Gait::kStand; break;
      case qm::operator_command_t::GAIT_TROT: g.gait = qm::estimator::Gait::kTrot; break;
      default: g.gait = qm::estimator::Gait::kUnknown; break;
    }
    g.utime = m->utime;
    g.period = m->gait_period;
    g.phase_offset = m->gait_phase_offset;
    if (g.gait == qm::estimator::Gait::kTrot && !(std::isfinite(g.period) && g.period > 0)) {
      g.gait = qm::estimator::Gait::kUnknown;  // unusable schedule: foot-force fallback
    }
    est_->set_gait(g);
  }

  void on_state(const lcm::ReceiveBuffer*, const std::string&, const qm::robot_state_t* s) {
    // Exactly one answer per seq: the HAL repeats state 0 until its controller answers.
    if (s->seq <= last_seq_) return;
    if (s->seq > last_seq_ + 1) {
      heartbeat_.increment_counter(c_missed_, s->seq - last_seq_ - 1);  // lost before reaching us
    }
    last_seq_ = s->seq;
    const int64_t t_in = qm::monotonic_ns();
    in_.utime = s->utime;
    for (int i = 0; i < qm::kNumJoints; ++i) {
      in_.q[i] = s->q[i];
      in_.qd[i] = s->qd[i];
      in_.tau[i] = s->tau[i];
    }
    for (int i = 0; i < 4; ++i) in_.imu_orientation_wxyz[i] = s->imu_orientation_wxyz[i];
    for (int i = 0; i < 3; ++i) {
      in_.imu_angular_velocity[i] = s->imu_angular_velocity[i];
      in_.imu_linear_acceleration[i] = s->imu_linear_acceleration[i];
    }
    const qm::estimator::StepReport rep = est_->step(in_);
    if (rep.imu_rejected) {
      heartbeat_.increment_counter(c_imu_);
      last_reject_utime_ = s->utime;
      const std::string what = std::string("rejected IMU sample at seq ") + std::to_string(s->seq) +
                               ": " + rep.imu_reject_reason;
      if (heartbeat_.counter(c_imu_) <= 10) std::fprintf(stderr, "qm_estimator: %s\n", what.c_str());
      heartbeat_.set_state(qm::heartbeat_t::STATE_DEGRADED, what);
    } else if (heartbeat_.state() == qm::heartbeat_t::STATE_DEGRADED &&
               s->utime - last_reject_utime_ > 1000000) {
      heartbeat_.set_state(qm::heartbeat_t::STATE_RUNNING, "ok");  // 1 s of good samples
    }
    if (rep.joints_rejected) {
      heartbeat_.increment_counter(c_joints_);
      if (heartbeat_.counter(c_joints_) <= 10) {
        std::fprintf(stderr, "qm_estimator: non-finite joint data at seq %lld: prediction only\n",
                     (long long)s->seq);
      }
    }
    if (rep.time_gap) heartbeat_.increment_counter(c_gaps_);
    if (rep.stance_source == qm::estimator::StanceSource::kGait) heartbeat_.increment_counter(c_gait_);

    const qm::estimator::Estimate& e = est_->estimate();
    out_.seq = s->seq;
    out_.utime = s->utime;
    out_.source = qm::base_state_t::SOURCE_ESTIMATE;
    for (int i = 0; i < 3; ++i) {
      out_.position[i] = e.position[i];
      out_.linear_velocity[i] = e.linear_velocity[i];
      out_.angular_velocity[i] = e.angular_velocity[i];
      out_.position_stddev[i] = e.valid ? e.position_stddev[i] : -1.0;
      out_.velocity_stddev[i] = e.valid ? e.velocity_stddev[i] : -1.0;
    }
    out_.orientation_wxyz[0] = e.orientation.w();
    out_.orientation_wxyz[1] = e.orientation.x();
    out_.orientation_wxyz[2] = e.orientation.y();
    out_.orientation_wxyz[3] = e.orientation.z();
    for (int f = 0; f < qm::kNumFeet; ++f) {
      for (int i = 0; i < 3; ++i) out_.foot_position[f][i] = e.foot_position[f][i];
      out_.contact[f] = e.contact[f] ? 1 : 0;
    }
    lcm_.publish(qm::channel::kBaseState, &out_);
    const double us = (qm::monotonic_ns() - t_in) * 1e-3;
    heartbeat_.add_tick();
    heartbeat_.record_loop_time_us(us);
    heartbeat_.record_latency_us(us);
    heartbeat_.maybe_publish();
  }

  void on_truth(const lcm::ReceiveBuffer*, const std::string&, const qm::sim_truth_t* t) {
    if (t->seq <= last_seq_) return;
    last_seq_ = t->seq;
    const int64_t t_in = qm::monotonic_ns();
    out_.seq = t->seq;
    out_.utime = t->utime;
    out_.source = qm::base_state_t::SOURCE_TRUTH;
    for (int i = 0; i < 3; ++i) {
      out_.position[i] = t->base_position[i];
      out_.linear_velocity[i] = t->base_linear_velocity[i];
      out_.angular_velocity[i] = t->base_angular_velocity[i];
      out_.position_stddev[i] = 0;
      out_.velocity_stddev[i] = 0;
    }
    for (int i = 0; i < 4; ++i) out_.orientation_wxyz[i] = t->base_orientation_wxyz[i];
    for (int f = 0; f < qm::kNumFeet; ++f) {
      for (int i = 0; i < 3; ++i) out_.foot_position[f][i] = t->foot_position[f][i];
      out_.contact[f] = t->foot_contact[f];
    }
    lcm_.publish(qm::channel::kBaseState, &out_);
    heartbeat_.add_tick();
    heartbeat_.record_loop_time_us((qm::monotonic_ns() - t_in) * 1e-3);
    heartbeat_.maybe_publish();
  }

  std::unique_ptr<BaseEstimator> est_;  // null in --truth mode
  lcm::LCM& lcm_;
  qm::HeartbeatPublisher heartbeat_;
  qm::estimator::EstimatorInput in_;
  qm::base_state_t out_{};
  int64_t last_seq_ = -1;
  int64_t last_reject_utime_ = 0;
  int c_imu_, c_joints_, c_gaps_, c_gait_, c_missed_;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"qm_estimator: base state (IMU + leg kinematics Kalman filter), one BASE_STATE per ROBOT_STATE"};
  std::string config_path, name = "estimator";
  bool truth = false;
  app.add_option("--config", config_path, "filter configuration (config/estimator.toml)")->required();
  app.add_flag("--truth", truth, "forward SIM_TRUTH as BASE_STATE with source = SOURCE_TRUTH (debugging)");
  app.add_option("--name", name, "process name in heartbeats");
  int rt_priority = 0;
  app.add_option("--rt-priority", rt_priority,
                 "run at SCHED_FIFO priority 1..99 with locked memory (0: normal). Nothing paces on "
                 "BASE_STATE yet, so in lockstep on a loaded machine this keeps the estimator from "
                 "being starved while the HAL runs ahead");
  CLI11_PARSE(app, argc, argv);
  if (rt_priority > 0) {
    std::string why = qm::set_realtime_priority(rt_priority);
    if (!why.empty()) std::fprintf(stderr, "qm_estimator: warning: staying at normal priority: %s\n", why.c_str());
  }
  qm::install_stop_signals();
  try {
    // The configuration is checked in both modes, so that a bad file never waits for a switch.
    auto config = qm::estimator::load_estimator_config(qm::Config::load(config_path));
    std::unique_ptr<BaseEstimator> est;
    if (!truth) est = std::make_unique<BaseEstimator>(config);
    auto lcm = qm::open_lcm(lcm_url_with_receive_buffer());
    EstimatorProcess p(std::move(est), *lcm, name);
    return p.run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "qm_estimator: %s\n", e.what());
    return 2;
  }
}
