#pragma once
// The stand node (the logic of qm_stand): answers every ROBOT_STATE with a JOINT_CMD holding the
// nominal standing pose by joint PD; a non-finite state is answered with damping.
#include <cstdint>
#include <string>
#include <vector>

#include <qm/joint_command_t.hpp>
#include <qm/robot_state_t.hpp>

#include "qm/common/node.hpp"
#include "qm/stand/stand_controller.hpp"

namespace qm::stand {

struct StandNodeOptions {
  std::vector<std::string> config_paths;  // config/stand.toml, then overlays
  std::vector<std::string> robot_paths;   // config/robot.toml (nominal pose), then overlays
};

class StandNode {
 public:
  StandNode(const StandNodeOptions& options, const NodeContext& ctx);
  int run();  // until ctx.stop; returns the exit code

  const HeartbeatPublisher& heartbeat() const { return heartbeat_; }

 private:
  void on_state(const lcm::ReceiveBuffer*, const std::string&, const qm::robot_state_t* s);

  const NodeContext& ctx_;
  StandController controller_;
  HeartbeatPublisher heartbeat_;
  SeqGate seq_gate_;               // after heartbeat_, which it counts in
  DecodingSubscriber subscriber_;  // likewise
  qm::joint_command_t cmd_{};
  int64_t last_seq_ = -1;
  int c_bad_state_;
};

}  // namespace qm::stand
