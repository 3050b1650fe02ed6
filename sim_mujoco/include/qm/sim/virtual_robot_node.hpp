#pragma once
// The virtual robot node (the logic of qm_virtual_robot): the simulated robot on the other side of
// the CAN buses (can/CAN_PROTOCOL.md). Serves every device on its buses, publishes SIM_TRUTH (seq =
// physics steps, = the HAL's seq in lockstep) and a heartbeat, and takes DISTURBANCE like the sim
// HAL does.
#include <cstdint>
#include <string>
#include <vector>

#include <qm/disturbance_t.hpp>
#include <qm/sim_truth_t.hpp>

#include "qm/common/node.hpp"
#include "qm/sim/virtual_robot.hpp"
#include "qm/sim/virtual_robot_config.hpp"

namespace qm::sim {

struct VirtualRobotNodeOptions {
  std::vector<std::string> config_paths;  // config/virtual_robot.toml, then overlays
  std::string mode;                       // lockstep | realtime | "": the config's
  std::vector<std::string> kills;         // DEVICE@SECONDS: the device goes silent then
  double friction = 0;                    // floor friction instead of the config's (> 0)
  std::string disturbances;               // a scenario whose [[disturbance]] tables are applied
  double duration_s = 0;                  // stop after this much simulated time; 0: until stopped
};

// The configuration the options describe; throws naming the file, key or flag at fault.
VirtualRobotConfig load_virtual_robot_node_config(const VirtualRobotNodeOptions& options);
// SocketCAN endpoints for every bus of the layout; throws naming the bus.
VirtualBuses open_virtual_buses(const VirtualRobotConfig& config);

class VirtualRobotNode {
 public:
  VirtualRobotNode(const VirtualRobotConfig& config, VirtualBuses buses, double duration_s, const NodeContext& ctx);
  int run();  // until ctx.stop or the duration; returns the exit code

 private:
  void on_disturbance(const lcm::ReceiveBuffer*, const std::string&, const qm::disturbance_t* m);
  void publish_step();

  const NodeContext& ctx_;
  bool lockstep_;
  VirtualRobot robot_;
  HeartbeatPublisher heartbeat_;
  DecodingSubscriber subscriber_;  // after heartbeat_, which it counts in
  int64_t duration_steps_;
  std::vector<int> counters_;
  qm::sim_truth_t truth_msg_{};
  TruthSample truth_;
  std::string last_event_;
  int c_dist_ok_, c_dist_bad_;
};

}  // namespace qm::sim
