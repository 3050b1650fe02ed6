#include "qm/stand/stand_node.hpp"

#include <cstdio>

#include "qm/common/channels.hpp"
#include "qm/common/loop_trace.hpp"

namespace qm::stand {

StandNode::StandNode(const StandNodeOptions& options, const NodeContext& ctx)
    : ctx_(ctx),
      controller_(
          load_stand_config(Config::load_layers(options.config_paths), Config::load_layers(options.robot_paths))),
      heartbeat_(ctx.lcm, ctx.name),
      seq_gate_(heartbeat_, "qm_stand"),
      subscriber_(heartbeat_, "qm_stand") {
  c_bad_state_ = heartbeat_.add_counter("non_finite_states");
  cmd_.source = ctx.name;
  subscriber_.subscribe(ctx.lcm, channel::kRobotState, &StandNode::on_state, this);
}

int StandNode::run() {
  heartbeat_.set_state(qm::heartbeat_t::STATE_RUNNING, "ok");
  spin(ctx_, heartbeat_);
  heartbeat_.set_state(qm::heartbeat_t::STATE_STOPPING, "stopping");
  std::fprintf(stderr, "qm_stand: answered %lld states\n", (long long)heartbeat_.ticks());
  return 0;
}

void StandNode::on_state(const lcm::ReceiveBuffer*, const std::string&, const qm::robot_state_t* s) {
  // Each state is answered exactly once: the HAL repeats state 0 until it hears from us.
  if (!seq_gate_.admits(s->seq, last_seq_, "ROBOT_STATE")) return;
  last_seq_ = s->seq;
  const int64_t t_in = ctx_.clock.now_ns();
  trace::record(trace::Event::kStandIn, s->seq);
  JointArray q, qd;
  for (int i = 0; i < kNumJoints; ++i) {
    q[i] = s->q[i];
    qd[i] = s->qd[i];
  }
  const StandCommand c = controller_.step(s->utime * 1e-6, q, qd);
  cmd_.seq = s->seq;
  cmd_.utime = s->utime;
  if (c.damping) {
    heartbeat_.increment_counter(c_bad_state_);
    heartbeat_.set_state(qm::heartbeat_t::STATE_DEGRADED, "non-finite ROBOT_STATE: asking for damping");
  }
  cmd_.mode = c.damping ? qm::joint_command_t::MODE_DAMPING : qm::joint_command_t::MODE_TORQUE;
  for (int i = 0; i < kNumJoints; ++i) {
    cmd_.tau_ff[i] = 0;
    cmd_.qd_des[i] = 0;
    cmd_.q_des[i] = c.damping ? 0 : c.q_des[i];
    cmd_.kp[i] = c.damping ? 0 : c.kp[i];
    cmd_.kd[i] = c.damping ? 0 : c.kd[i];
  }
  trace::record(trace::Event::kStandOut, cmd_.seq);
  ctx_.lcm.publish(channel::kJointCommand, &cmd_);
  heartbeat_.add_tick();
  heartbeat_.record_loop_time_us((ctx_.clock.now_ns() - t_in) * 1e-3);
  heartbeat_.maybe_publish();
}

}  // namespace qm::stand
