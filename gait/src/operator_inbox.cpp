#include "qm/gait/operator_inbox.hpp"

#include <cstdio>

namespace qm::gait {

OperatorInbox::OperatorInbox(HeartbeatPublisher& heartbeat, std::string process)
    : heartbeat_(heartbeat),
      process_(std::move(process)),
      c_rejected_(heartbeat.add_counter("rejected_operator_commands")),
      c_clamped_(heartbeat.add_counter("clamped_operator_commands")) {}

void OperatorInbox::receive(const qm::operator_command_t& m) {
  OperatorCommand c;
  const CommandCheck check = from_message(m, c);
  if (check.refused) {
    heartbeat_.increment_counter(c_rejected_);
    std::fprintf(stderr, "%s: refused an OPERATOR_CMD: %s\n", process_.c_str(), check.refused);
    return;
  }
  if (check.clamped) {
    heartbeat_.increment_counter(c_clamped_);
    std::fprintf(stderr, "%s: OPERATOR_CMD %s clamped to its limit\n", process_.c_str(), check.clamped);
  }
  if (!queue_.push(c)) {
    heartbeat_.increment_counter(c_rejected_);
    std::fprintf(stderr, "%s: more than %d OPERATOR_CMDs pending: dropped the one due last\n", process_.c_str(),
                 CommandQueue::kCapacity);
  }
}

bool OperatorInbox::takes(const OperatorCommand& c) {
  const std::string why = trunk_step_refusal(in_force_, c);
  if (!why.empty()) {
    heartbeat_.increment_counter(c_rejected_);
    std::fprintf(stderr, "%s: refused the OPERATOR_CMD due at %.3f s: %s\n", process_.c_str(), c.utime * 1e-6,
                 why.c_str());
    return false;
  }
  in_force_ = c.trunk;
  return true;
}

}  // namespace qm::gait
