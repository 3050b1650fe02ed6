#include "qm/hal/command_arbiter.hpp"

#include "qm/hal/joint_control.hpp"

namespace qm::hal {

CommandArbiter::Offer CommandArbiter::offer(int64_t seq, const JointCommand& command, int64_t current_seq) {
  if (seq > current_seq) return Offer::kFromTheFuture;
  // No state has a negative seq; before the first command one would also have indexed the slots
  // below the array (seq % kSlots < 0) and overwritten the arbiter itself.
  if (seq < 0) return Offer::kNegativeSeq;
  if (have_command_ && seq <= last_seq_) return Offer::kDuplicate;
  if (!is_finite(command)) return Offer::kNotFinite;
  Slot& slot = recent_[std::size_t(seq % kSlots)];
  slot.seq = seq;
  slot.command = command;
  last_seq_ = seq;
  have_command_ = true;
  return Offer::kAccepted;
}

const JointCommand& CommandArbiter::command_for(int64_t applied_seq) const {
  const Slot* best = nullptr;    // the newest at or before applied_seq
  const Slot* oldest = nullptr;  // the first tick of a delayed loop has nothing older
  for (const Slot& s : recent_) {
    if (s.seq < 0) continue;
    if (s.seq <= applied_seq && (!best || s.seq > best->seq)) best = &s;
    if (!oldest || s.seq < oldest->seq) oldest = &s;
  }
  return best ? best->command : oldest->command;
}

CommandArbiter::Selection CommandArbiter::select(int64_t applied_seq) {
  bool tripped_now = false;
  if (!tripped_ && have_command_ && applied_seq - last_seq_ > watchdog_ticks_) {
    tripped_ = tripped_now = true;
  }
  if (tripped_ || !have_command_) return {&damping_, HalState::kDamping, tripped_now};
  const JointCommand& c = command_for(applied_seq);
  switch (c.mode) {
    case CommandMode::kTorque: return {&c, HalState::kRunning, false};
    case CommandMode::kDamping: return {&c, HalState::kDamping, false};
    case CommandMode::kOff: return {&c, HalState::kOff, false};
  }
  return {&damping_, HalState::kDamping, false};
}

}  // namespace qm::hal
