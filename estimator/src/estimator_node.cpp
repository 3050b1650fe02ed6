#include "qm/estimator/estimator_node.hpp"

#include <cmath>
#include <cstdio>

#include "qm/common/channels.hpp"
#include "qm/common/loop_trace.hpp"

namespace qm::estimator {

void add_node_options(CLI::App& app, EstimatorNodeOptions& o) {
  add_config_option(app, "--config", o.config_paths, "filter configuration (config/estimator.toml)")->required();
  app.add_flag("--truth", o.truth, "forward SIM_TRUTH as BASE_STATE with source = SOURCE_TRUTH (debugging)");
}

EstimatorNode::EstimatorNode(const EstimatorNodeOptions& options, const NodeContext& ctx)
    : ctx_(ctx),
      heartbeat_(ctx.lcm, ctx.name),
      commands_(heartbeat_, "qm_estimator"),
      subscriber_(heartbeat_, "qm_estimator"),
      seq_gate_(heartbeat_, "qm_estimator") {
  // The configuration is checked in both modes, so that a bad file never waits for a switch.
  const EstimatorConfig config = load_estimator_config(Config::load_layers(options.config_paths));
  if (!options.truth) est_ = std::make_unique<BaseEstimator>(config);
  c_imu_ = heartbeat_.add_counter("rejected_imu_samples");
  c_joints_ = heartbeat_.add_counter("rejected_joint_samples");
  c_gaps_ = heartbeat_.add_counter("time_gaps");
  c_gait_ = heartbeat_.add_counter("stance_from_gait");
  c_missed_ = heartbeat_.add_counter("missed_states");
  if (est_) {
    subscriber_.subscribe(ctx.lcm, channel::kRobotState, &EstimatorNode::on_state, this);
    subscriber_.subscribe(ctx.lcm, channel::kOperatorCommand, &EstimatorNode::on_operator, this);
  } else {
    subscriber_.subscribe(ctx.lcm, channel::kSimTruth, &EstimatorNode::on_truth, this);
  }
}

int EstimatorNode::run() {
  start();
  spin(ctx_, heartbeat_);
  return finish();
}

void EstimatorNode::start() {
  if (est_) {
    heartbeat_.set_state(qm::heartbeat_t::STATE_RUNNING, "ok");
  } else {
    // Running as asked (the launch chose truth), not a fallback: a run on truth can succeed.
    heartbeat_.set_state(qm::heartbeat_t::STATE_RUNNING,
                         "--truth: forwarding SIM_TRUTH as BASE_STATE (SOURCE_TRUTH), debugging only");
  }
}

int EstimatorNode::finish() {
  heartbeat_.set_state(qm::heartbeat_t::STATE_STOPPING, "stopping");
  std::fprintf(stderr, "qm_estimator: answered %lld states, missed %lld, rejected %lld IMU samples\n",
               (long long)heartbeat_.ticks(), (long long)heartbeat_.counter(c_missed_),
               (long long)heartbeat_.counter(c_imu_));
  return 0;
}

void EstimatorNode::on_operator(const lcm::ReceiveBuffer*, const std::string&, const qm::operator_command_t* m) {
  commands_.receive(*m);
}

// The stance set of this tick from the shared gait plan, once a command has been applied
// (before: the foot-force fallback).
void EstimatorNode::apply_gait(int64_t utime) {
  commands_.apply_due(utime, [&](const gait::OperatorCommand& c) {
    plan_.request(c.gait, c.period, c.duty, c.utime);
    have_plan_ = true;
  });
  if (!have_plan_ || !est_) return;
  const gait::GaitState g = plan_.at(utime);
  GaitCommand cmd;
  cmd.gait = Gait::kScheduled;
  cmd.utime = utime;
  for (int f = 0; f < kNumFeet; ++f) cmd.stance[f] = g.feet[f].stance;
  est_->set_gait(cmd);
}

void EstimatorNode::on_state(const lcm::ReceiveBuffer*, const std::string&, const qm::robot_state_t* s) {
  // Exactly one answer per seq: the HAL repeats state 0 until its controller answers.
  if (!seq_gate_.admits(s->seq, last_seq_, "ROBOT_STATE")) return;
  if (s->seq > last_seq_ + 1 && s->seq - last_seq_ <= SeqGate::kMaxJump) {
    heartbeat_.increment_counter(c_missed_, s->seq - last_seq_ - 1);  // lost before reaching us
  }
  last_seq_ = s->seq;
  const int64_t t_in = ctx_.clock.now_ns();
  trace::record(trace::Event::kEstimatorIn, s->seq);
  apply_gait(s->utime);
  in_.utime = s->utime;
  for (int i = 0; i < kNumJoints; ++i) {
    in_.q[i] = s->q[i];
    in_.qd[i] = s->qd[i];
    in_.tau[i] = s->tau[i];
  }
  for (int i = 0; i < 4; ++i) in_.imu_orientation_wxyz[i] = s->imu_orientation_wxyz[i];
  for (int i = 0; i < 3; ++i) {
    in_.imu_angular_velocity[i] = s->imu_angular_velocity[i];
    in_.imu_linear_acceleration[i] = s->imu_linear_acceleration[i];
  }
  report(*s, est_->step(in_));
  publish_estimate(*s);
  finish_tick(t_in, true);
}

void EstimatorNode::report(const qm::robot_state_t& s, const StepReport& rep) {
  if (rep.imu_rejected) {
    heartbeat_.increment_counter(c_imu_);
    last_reject_utime_ = s.utime;
    const std::string what = "rejected IMU sample at seq " + std::to_string(s.seq) + ": " + rep.imu_reject_reason;
    if (heartbeat_.counter(c_imu_) <= 10) std::fprintf(stderr, "qm_estimator: %s\n", what.c_str());
    heartbeat_.set_state(qm::heartbeat_t::STATE_DEGRADED, what);
  } else if (heartbeat_.state() == qm::heartbeat_t::STATE_DEGRADED && s.utime - last_reject_utime_ > 1000000) {
    heartbeat_.set_state(qm::heartbeat_t::STATE_RUNNING, "ok");  // 1 s of good samples
  }
  if (rep.joints_rejected) {
    heartbeat_.increment_counter(c_joints_);
    if (heartbeat_.counter(c_joints_) <= 10) {
      std::fprintf(stderr, "qm_estimator: non-finite joint data at seq %lld: prediction only\n", (long long)s.seq);
    }
  }
  if (rep.time_gap) heartbeat_.increment_counter(c_gaps_);
  if (rep.stance_source == StanceSource::kGait) heartbeat_.increment_counter(c_gait_);
}

void EstimatorNode::publish_estimate(const qm::robot_state_t& s) {
  const Estimate& e = est_->estimate();
  out_.seq = s.seq;
  out_.utime = s.utime;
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
  for (int f = 0; f < kNumFeet; ++f) {
    for (int i = 0; i < 3; ++i) out_.foot_position[f][i] = e.foot_position[f][i];
    out_.contact[f] = e.contact[f] ? 1 : 0;
  }
  trace::record(trace::Event::kEstimatorOut, out_.seq);
  ctx_.lcm.publish(channel::kBaseState, &out_);
}

void EstimatorNode::on_truth(const lcm::ReceiveBuffer*, const std::string&, const qm::sim_truth_t* t) {
  if (!seq_gate_.admits(t->seq, last_seq_, "SIM_TRUTH")) return;
  last_seq_ = t->seq;
  const int64_t t_in = ctx_.clock.now_ns();
  trace::record(trace::Event::kEstimatorIn, t->seq);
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
  for (int f = 0; f < kNumFeet; ++f) {
    for (int i = 0; i < 3; ++i) out_.foot_position[f][i] = t->foot_position[f][i];
    out_.contact[f] = t->foot_contact[f];
  }
  trace::record(trace::Event::kEstimatorOut, out_.seq);
  ctx_.lcm.publish(channel::kBaseState, &out_);
  finish_tick(t_in, false);
}

void EstimatorNode::finish_tick(int64_t t_in, bool latency) {
  const double us = (ctx_.clock.now_ns() - t_in) * 1e-3;
  heartbeat_.add_tick();
  heartbeat_.record_loop_time_us(us);
  if (latency) heartbeat_.record_latency_us(us);
  heartbeat_.maybe_publish();
}

}  // namespace qm::estimator
