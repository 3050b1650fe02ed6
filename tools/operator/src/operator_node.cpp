#include "qm/operator/operator_node.hpp"

#include <cstdio>

#include "qm/common/channels.hpp"
#include "qm/common/robot_config.hpp"
#include "qm/robot_model/robot_model.hpp"

namespace qm::op {

void add_node_options(CLI::App& app, OperatorNodeOptions& o) {
  app.add_option("--schedule", o.schedule_path, "TOML file of [[command]] entries (tools/operator/README.md)")
      ->check(CLI::ExistingFile);
  add_config_option(app, "--robot", o.robot_paths, "nominal pose (config/robot.toml)")->required();
  app.add_option("--model", o.model_path, "MJCF of the robot model (robots/scene.xml)")->required();
  app.add_option("--gait", o.single.gait, "without --schedule: stand | trot")->check(CLI::IsMember({"stand", "trot"}));
  app.add_option("--forward", o.single.forward, "forward velocity [m/s]");
  app.add_option("--lateral", o.single.lateral, "lateral velocity [m/s]");
  app.add_option("--yaw-rate", o.single.yaw_rate, "yaw rate [rad/s]");
  app.add_option("--height", o.single.height, "trunk height [m] (default: nominal)");
  app.add_option("--period", o.single.period, "trot cycle [s]");
  app.add_option("--duty", o.single.duty, "trot stance share of the cycle");
  app.add_option("--at", o.single_at, "robot time of the single command [s] (default: first state + lead)");
  app.add_option("--lead", o.lead, "publish each command this long before it is due [s]")->check(CLI::Range(0.0, 10.0));
  app.add_flag("--exit-when-done", o.exit_when_done, "exit once every command is sent (default: keep heartbeating)");
}

NominalPose3 nominal_pose(const std::vector<std::string>& robot_paths, const std::string& model_path) {
  model::RobotModel m(model_path);
  m.update_kinematics(model::standing_state(load_nominal_pose(Config::load_layers(robot_paths))));
  NominalPose3 n;
  n.trunk_position = m.admittance_position().head<3>();
  n.trunk_yaw = m.admittance_position()[5];
  const Eigen::Matrix3d R = model::RobotModel::rotation_from_rpy(m.admittance_position().segment<3>(3));
  n.ee_in_trunk = R.transpose() * (m.ee_position() - n.trunk_position);
  n.ee_orientation_in_trunk = Eigen::Quaterniond(R.transpose() * m.ee_rotation());
  return n;
}

OperatorNode::OperatorNode(const OperatorNodeOptions& options, const NodeContext& ctx)
    : ctx_(ctx),
      options_(options),
      nominal_(nominal_pose(options.robot_paths, options.model_path)),
      heartbeat_(ctx.lcm, ctx.name),
      subscriber_(heartbeat_, "qm_operator") {
  c_sent_ = heartbeat_.add_counter("sent_commands");
  if (!options.schedule_path.empty()) {
    commands_ = build_commands(load_schedule(Config::load(options.schedule_path)), nominal_);
  } else if (options.single_at >= 0) {
    ScheduleEntry e = options.single;
    e.t = options.single_at;
    commands_ = build_commands({e}, nominal_);
  } else {
    build_commands({options.single}, nominal_);  // checked now; its time comes with the first state
  }
  subscriber_.subscribe(ctx.lcm, channel::kRobotState, &OperatorNode::on_state, this);
}

int OperatorNode::run() {
  heartbeat_.set_state(qm::heartbeat_t::STATE_RUNNING, "waiting for robot time");
  while (!ctx_.stop_requested()) {
    handle_lcm_for(ctx_.lcm, 20);  // a signal interrupts the wait: the loop checks the stop flag
    heartbeat_.maybe_publish();
    if (options_.exit_when_done && !commands_.empty() && next_ == total()) break;
  }
  heartbeat_.set_state(qm::heartbeat_t::STATE_STOPPING, "stopping");
  std::fprintf(stderr, "qm_operator: sent %d of %d commands\n", next_, total());
  return 0;
}

void OperatorNode::on_state(const lcm::ReceiveBuffer*, const std::string&, const qm::robot_state_t* s) {
  if (commands_.empty()) {  // the single command: due `lead` after the first state
    ScheduleEntry e = options_.single;
    e.t = s->utime * 1e-6 + options_.lead;
    commands_ = build_commands({e}, nominal_);
  }
  const int64_t lead_us = int64_t(options_.lead * 1e6);
  bool sent = false;
  while (next_ < total() && commands_[next_].utime - lead_us <= s->utime) {
    ctx_.lcm.publish(channel::kOperatorCommand, &commands_[next_]);
    heartbeat_.increment_counter(c_sent_);
    ++next_;
    sent = true;
  }
  if (sent) {
    heartbeat_.set_state(qm::heartbeat_t::STATE_RUNNING,
                         "sent " + std::to_string(next_) + " of " + std::to_string(total()) + " commands");
  }
  heartbeat_.add_tick();
}

}  // namespace qm::op
