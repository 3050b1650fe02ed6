#pragma once
// OPERATOR_CMD as every node that takes it receives it (the WBC, the admittance, the estimator):
// checked by from_message, a refusal or a clamp counted in the node's heartbeat
// ("rejected_operator_commands", "clamped_operator_commands") and named on stderr, the command
// queued until its utime, and at its utime refused if its trunk target steps too far from the
// reference of the command in force (trunk_step_refusal). One place, so that the three nodes
// cannot drift apart: they take the same commands in the same order, so they agree on that check.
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
    queue_.pop_due(utime, [&](const OperatorCommand& c) {
      if (takes(c)) apply(c);
    });
  }

 private:
  bool takes(const OperatorCommand& c);  // the step check, counted and named; keeps c in force
  HeartbeatPublisher& heartbeat_;
  std::string process_;
  CommandQueue queue_;
  TrunkCommand in_force_;  // the nominal pose's trunk at the origin until a command is taken
  int c_rejected_, c_clamped_;
};

}  // namespace qm::gait
