#include "qm/sim/virtual_robot_node.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "qm/common/channels.hpp"
#include "qm/sim/disturbance_schedule.hpp"
#include "qm/sim/sim_messages.hpp"

namespace qm::sim {

VirtualRobotConfig load_virtual_robot_node_config(const VirtualRobotNodeOptions& o) {
  VirtualRobotConfig vc = load_virtual_robot_config(Config::load_layers(o.config_paths));
  if (!o.mode.empty()) {
    if (o.mode != "lockstep" && o.mode != "realtime") {
      throw std::runtime_error("--mode: '" + o.mode + "' is neither 'lockstep' nor 'realtime'");
    }
    vc.lockstep = o.mode == "lockstep";
  }
  if (o.friction > 0) vc.sim.floor_friction = o.friction;
  if (!o.disturbances.empty()) vc.disturbances = load_disturbances(Config::load(o.disturbances));
  for (const std::string& k : o.kills) vc.kills.push_back(parse_device_kill(k));
  return vc;
}

VirtualBuses open_virtual_buses(const VirtualRobotConfig& vc) {
  VirtualBuses buses;
  for (int b = 0; b < can::kNumBuses; ++b) {
    try {
      buses[b] = can::open_socketcan(vc.layout.interfaces[b], VirtualRobot::receive_filters(b, vc.layout), false);
    } catch (const std::exception& e) {
      throw std::runtime_error(std::string("bus ") + can::kBusNames[b] + ": " + e.what());
    }
  }
  return buses;
}

VirtualRobotNode::VirtualRobotNode(const VirtualRobotConfig& config, VirtualBuses buses, double duration_s,
                                   const NodeContext& ctx)
    : ctx_(ctx),
      lockstep_(config.lockstep),
      robot_(config, std::move(buses)),
      heartbeat_(ctx.lcm, ctx.name),
      subscriber_(heartbeat_, "qm_virtual_robot"),
      duration_steps_(duration_s > 0 ? std::llround(duration_s / 0.001) : -1) {
  c_dist_ok_ = heartbeat_.add_counter("disturbances");
  c_dist_bad_ = heartbeat_.add_counter("rejected_disturbances");
  for (auto& [n, v] : robot_.counters()) counters_.push_back(heartbeat_.add_counter(n));
  subscriber_.subscribe(ctx.lcm, channel::kDisturbance, &VirtualRobotNode::on_disturbance, this);
}

int VirtualRobotNode::run() {
  heartbeat_.set_state(qm::heartbeat_t::STATE_RUNNING,
                       std::string(lockstep_ ? "lockstep" : "realtime") + ", waiting for the host");
  while (!ctx_.stop_requested()) {
    bool lcm_ready = false;
    const bool stepped = robot_.service(ctx_.clock.now_ns() + 5000000, ctx_.lcm.getFileno(), &lcm_ready);
    if (lcm_ready) {
      while (handle_lcm_until_ns(ctx_.lcm, 0)) {
      }
    }
    if (stepped) publish_step();
    const auto values = robot_.counters();
    for (std::size_t i = 0; i < counters_.size(); ++i) heartbeat_.set_counter(counters_[i], values[i].second);
    heartbeat_.maybe_publish();
    if (duration_steps_ >= 0 && robot_.steps() >= duration_steps_) break;
  }
  heartbeat_.set_state(qm::heartbeat_t::STATE_STOPPING, "stopping");
  heartbeat_.publish_now();
  std::string line;
  for (auto& [n, v] : robot_.counters()) line += " " + n + " " + std::to_string(v);
  std::fprintf(stderr, "qm_virtual_robot: %lld steps;%s\n", (long long)robot_.steps(), line.c_str());
  return 0;
}

void VirtualRobotNode::publish_step() {
  robot_.physics().read_truth(truth_);
  to_message(truth_, robot_.steps(), truth_msg_);
  ctx_.lcm.publish(channel::kSimTruth, &truth_msg_);
  heartbeat_.add_tick();
  if (robot_.event() != last_event_) {
    last_event_ = robot_.event();
    heartbeat_.set_state(qm::heartbeat_t::STATE_RUNNING, last_event_);
  }
}

void VirtualRobotNode::on_disturbance(const lcm::ReceiveBuffer*, const std::string&, const qm::disturbance_t* m) {
  const Disturbance d = from_message(*m);
  try {
    robot_.physics().add_disturbance(d);
    heartbeat_.increment_counter(c_dist_ok_);
  } catch (const SimError& e) {
    heartbeat_.increment_counter(c_dist_bad_);
    std::fprintf(stderr, "qm_virtual_robot: rejected DISTURBANCE: %s\n", e.what());
  }
}

}  // namespace qm::sim
