#pragma once
// OPERATOR_CMD as every node that takes it receives it (the WBC, the admittance, the estimator):
// checked by from_message, a refusal or a clamp counted in the node's heartbeat
// ("rejected_operator_commands", "clamped_operator_commands") and named on stderr, the command
// queued until its utime. One place, so that the three nodes cannot drift apart.
#include <cstdint>
#include <string>

#include "qm/common/process.hpp"
#include "qm/gait/operator_command.hpp"

namespace qm::gait {

class OperatorInbox {
 public:
  // `process` prefixes the messages ("qm_wbc"). The counters are registered here.
  OperatorInbox(HeartbeatPublisher& heartbeat, std::string process);

  void receive(const qm::operator_command_t& m);
  // Hands every command due at `utime` to `apply`, oldest first.
  template <class F>
  void apply_due(int64_t utime, F&& apply) {
    queue_.pop_due(utime, apply);
  }

 private:
  HeartbeatPublisher& heartbeat_;
  std::string process_;
  CommandQueue queue_;
  int c_rejected_, c_clamped_;
};

}  // namespace qm::gait
