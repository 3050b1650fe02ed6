#include "qm/hal/command_arbiter.hpp"

#include "qm/hal/joint_control.hpp"

namespace qm::hal {

CommandArbiter::Offer CommandArbiter::offer(int64_t seq, const JointCommand& command, int64_t current_seq) {
  if (seq > current_seq) return Offer::kFromTheFuture;
  if (have_command_ && seq <= last_seq_) return Offer::kDuplicate;
  if (!is_finite(command)) return Offer::kNotFinite;
  latest_ = command;
  last_seq_ = seq;
  have_command_ = true;
  return Offer::kAccepted;
}

CommandArbiter::Selection CommandArbiter::select(int64_t current_seq) {
  bool tripped_now = false;
  if (!tripped_ && have_command_ && current_seq - last_seq_ > watchdog_ticks_) {
    tripped_ = tripped_now = true;
  }
  if (tripped_ || !have_command_) return {&damping_, HalState::kDamping, tripped_now};
  switch (latest_.mode) {
    case CommandMode::kTorque: return {&latest_, HalState::kRunning, false};
    case CommandMode::kDamping: return {&latest_, HalState::kDamping, false};
    case CommandMode::kOff: return {&latest_, HalState::kOff, false};
  }
  return {&damping_, HalState::kDamping, false};
}

}  // namespace qm::hal
