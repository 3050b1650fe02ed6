#include "qm/controller/controller_node.hpp"

#include <cstdio>
#include <cstring>
#include <stdexcept>

#include "qm/common/channels.hpp"

namespace qm::controller {
namespace {

// How bad a heartbeat state is, for the controller's summary of its nodes.
int severity(int8_t state) {
  switch (state) {
    case qm::heartbeat_t::STATE_RUNNING: return 0;
    case qm::heartbeat_t::STATE_STARTING:
    case qm::heartbeat_t::STATE_STOPPING: return 1;
    case qm::heartbeat_t::STATE_DEGRADED: return 2;
    default: return 3;  // STATE_FAULT and anything unknown
  }
}

}  // namespace

ControllerNode::ControllerNode(const ControllerNodeOptions& options, const NodeContext& ctx, lcm::LCM& telemetry)
    : ctx_(ctx),
      telemetry_(telemetry),
      inside_("memq://"),
      estimator_ctx_{inside_, ctx.clock, ctx.stop, "estimator"},
      admittance_ctx_{inside_, ctx.clock, ctx.stop, "admittance"},
      wbc_ctx_{inside_, ctx.clock, ctx.stop, "wbc"},
      heartbeat_(ctx.lcm, ctx.name) {
  if (!inside_.good()) throw std::runtime_error("cannot open the in-process LCM (memq://)");
  c_forwarded_commands_ = heartbeat_.add_counter("joint_commands");
  c_skipped_states_ = heartbeat_.add_counter("skipped_states");
  c_shared_model_ = heartbeat_.add_counter("model_updates_shared");
  // The bridge subscribes first, so it sees each message before the nodes react to it.
  ctx.lcm.subscribe(channel::kRobotState, &ControllerNode::on_inbound, this);
  ctx.lcm.subscribe(channel::kOperatorCommand, &ControllerNode::on_inbound, this);
  if (options.estimator.truth) ctx.lcm.subscribe(channel::kSimTruth, &ControllerNode::on_inbound, this);
  inside_.subscribe(channel::kJointCommand, &ControllerNode::on_outbound, this);
  for (const char* c : {channel::kBaseState, channel::kProxy, channel::kWbcDebug}) {
    inside_.subscribe(c, &ControllerNode::on_telemetry, this);
  }
  // Heartbeats go where the supervisor listens, with the controller's own (10 Hz each: cheap).
  inside_.subscribe(channel::kHeartbeat, &ControllerNode::on_outbound, this);
  inside_.subscribe(channel::kHeartbeat, &ControllerNode::on_node_heartbeat, this);
  estimator_ = std::make_unique<estimator::EstimatorNode>(options.estimator, estimator_ctx_);
  admittance::AdmittanceNodeOptions admittance_options = options.admittance;
  wbc::WbcNodeOptions wbc_options = options.wbc;
  // One model update per tick instead of two (36 us each here, docs/performance.md).
  if (!options.admittance.model_path.empty() && options.admittance.model_path == options.wbc.model_path) {
    shared_model_ = std::make_unique<model::RobotModel>(options.admittance.model_path);
    admittance_options.shared_model = wbc_options.shared_model = shared_model_.get();
  }
  admittance_ = std::make_unique<admittance::AdmittanceNode>(admittance_options, admittance_ctx_);
  wbc_options.command_source = ctx.name;  // what the HAL sees: this process commands the robot
  wbc_ = std::make_unique<wbc::WbcNode>(wbc_options, wbc_ctx_);
  if (shared_model_) heartbeat_.set_counter(c_shared_model_, shared_model_->reused_updates());
  for (const NodeContext* c : {&estimator_ctx_, &admittance_ctx_, &wbc_ctx_})
    nodes_.push_back(NodeState{c->name, qm::heartbeat_t::STATE_STARTING, ""});
  outgoing_.resize(16);
  for (Outgoing& o : outgoing_) o.data.reserve(8192);
  operator_.resize(4);
  state_.data.reserve(8192);
  truth_.data.reserve(8192);
}

int ControllerNode::run() {
  estimator_->start();
  admittance_->start();
  wbc_->start();
  heartbeat_.set_state(qm::heartbeat_t::STATE_RUNNING, "ok");
  while (!ctx_.stop_requested()) {
    handle_lcm_for(ctx_.lcm, 20);
    handle_pending();
  }
  heartbeat_.set_state(qm::heartbeat_t::STATE_STOPPING, "stopping");
  int code = estimator_->finish();
  code = admittance_->finish() ? 1 : code;
  code = wbc_->finish() ? 1 : code;
  drain_inside();
  flush_telemetry();
  heartbeat_.publish_now();
  return code;
}

void ControllerNode::handle_pending() {
  // Everything that is in, then one step on the newest state: a controller that fell behind
  // (descheduled, a slow solve) answers the newest state next instead of working off a queue
  // of old ones, each answer later than the one before.
  while (ctx_.lcm.handleTimeout(0) > 0) {
  }
  forward_inbound();
  drain_inside();
  publish_heartbeats();
  flush_telemetry();
}

void ControllerNode::forward_inbound() {
  for (std::size_t i = 0; i < n_operator_; ++i) {
    inside_.publish(channel::kOperatorCommand, operator_[i].data.data(), unsigned(operator_[i].data.size()));
  }
  n_operator_ = 0;
  for (Held* h : {&truth_, &state_}) {
    if (!h->fresh) continue;
    h->fresh = false;
    inside_.publish(h->channel, h->data.data(), unsigned(h->data.size()));
    drain_inside();
  }
}

void ControllerNode::drain_inside() {
  // Bounded: a handler that published for ever could not hang the loop.
  for (int i = 0; i < 10000 && inside_.handleTimeout(0) > 0; ++i) {
  }
}

void ControllerNode::hold(Held& h, const lcm::ReceiveBuffer* rb, const std::string& channel) {
  if (h.fresh && &h == &state_) heartbeat_.increment_counter(c_skipped_states_);  // a newer one replaces it
  h.channel = channel;
  const auto* bytes = static_cast<const uint8_t*>(rb->data);
  h.data.assign(bytes, bytes + rb->data_size);
  h.fresh = true;
}

void ControllerNode::on_inbound(const lcm::ReceiveBuffer* rb, const std::string& channel) {
  if (channel == channel::kRobotState) {
    state_in_ns_ = ctx_.clock.now_ns();
    hold(state_, rb, channel);
  } else if (channel == channel::kSimTruth) {
    hold(truth_, rb, channel);
  } else {
    // Operator commands are all passed on, in order (each may change a target).
    if (n_operator_ == operator_.size()) operator_.emplace_back();
    const auto* bytes = static_cast<const uint8_t*>(rb->data);
    operator_[n_operator_++].data.assign(bytes, bytes + rb->data_size);
  }
}

void ControllerNode::on_outbound(const lcm::ReceiveBuffer* rb, const std::string& channel) {
  ctx_.lcm.publish(channel, rb->data, rb->data_size);
  if (channel != channel::kJointCommand) return;  // a node's heartbeat
  heartbeat_.increment_counter(c_forwarded_commands_);
  heartbeat_.add_tick();
  heartbeat_.record_latency_us((ctx_.clock.now_ns() - state_in_ns_) * 1e-3);  // ROBOT_STATE in -> JOINT_CMD out
}

void ControllerNode::on_telemetry(const lcm::ReceiveBuffer* rb, const std::string& channel) {
  if (n_outgoing_ == outgoing_.size()) outgoing_.emplace_back();
  Outgoing& o = outgoing_[n_outgoing_++];
  o.channel = channel;
  const auto* bytes = static_cast<const uint8_t*>(rb->data);
  o.data.assign(bytes, bytes + rb->data_size);
}

void ControllerNode::flush_telemetry() {
  for (std::size_t i = 0; i < n_outgoing_; ++i) {
    telemetry_.publish(outgoing_[i].channel, outgoing_[i].data.data(), unsigned(outgoing_[i].data.size()));
  }
  n_outgoing_ = 0;
}

void ControllerNode::on_node_heartbeat(const lcm::ReceiveBuffer*, const std::string&, const qm::heartbeat_t* m) {
  const NodeState* worst = nullptr;
  for (NodeState& n : nodes_) {
    if (n.name == m->process) {
      n.state = m->state;
      n.status = m->status;
    }
    if (!worst || severity(n.state) > severity(worst->state)) worst = &n;
  }
  if (!worst || heartbeat_.state() == qm::heartbeat_t::STATE_STOPPING) return;
  if (severity(worst->state) <= 1) {
    if (heartbeat_.state() != qm::heartbeat_t::STATE_RUNNING)
      heartbeat_.set_state(qm::heartbeat_t::STATE_RUNNING, "ok");
    return;
  }
  heartbeat_.set_state(worst->state, worst->name + ": " + worst->status);  // publishes only on a change
}

void ControllerNode::publish_heartbeats() {
  estimator_->heartbeat().maybe_publish();
  admittance_->heartbeat().maybe_publish();
  wbc_->heartbeat().maybe_publish();
  drain_inside();
  if (shared_model_) heartbeat_.set_counter(c_shared_model_, shared_model_->reused_updates());
  heartbeat_.maybe_publish();
}

}  // namespace qm::controller
