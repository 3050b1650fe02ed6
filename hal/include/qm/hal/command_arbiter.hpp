#pragma once
// Decides, each tick, which command the robot gets: the latest valid answer from the
// controller, or the safe damping state when commands go stale (the watchdog). Pure logic, no
// clock: staleness is counted in ticks, so lockstep and realtime behave alike.
#include <array>
#include <cstdint>

#include "qm/hal/hardware_interface.hpp"

namespace qm::hal {

enum class HalState : int8_t { kRunning = 0, kDamping = 1, kOff = 2 };  // = robot_state_t HAL_*

class CommandArbiter {
 public:
  enum class Offer { kAccepted, kNotFinite, kDuplicate, kFromTheFuture, kNegativeSeq };

  // A command older than `watchdog_ticks` ticks trips the watchdog: damping until restart.
  explicit CommandArbiter(int64_t watchdog_ticks) : watchdog_ticks_(watchdog_ticks) {
    damping_.mode = CommandMode::kDamping;
  }

  // A command answering state `seq` arrived while the newest published state is `current_seq`.
  Offer offer(int64_t seq, const JointCommand& command, int64_t current_seq);

  bool answered(int64_t seq) const { return have_command_ && last_seq_ == seq; }
  bool have_command() const { return have_command_; }
  int64_t last_seq() const { return last_seq_; }
  bool watchdog_tripped() const { return tripped_; }

  struct Selection {
    const JointCommand* command;
    HalState state;
    bool tripped_now;  // the watchdog tripped on this call
  };
  // The command for the tick that applies the answer to state `applied_seq`: that answer if it
  // is in, else the newest older one (held). With a command delay, answers to newer states may
  // be in already; they wait for their own tick, so that a run does not depend on how fast the
  // controller was (lockstep stays reproducible). Staleness is counted from applied_seq.
  Selection select(int64_t applied_seq);

 private:
  struct Slot {
    int64_t seq = -1;
    JointCommand command;
  };
  static constexpr int kSlots = 8;
  const JointCommand& command_for(int64_t applied_seq) const;

  int64_t watchdog_ticks_;
  bool have_command_ = false;
  bool tripped_ = false;
  int64_t last_seq_ = -1;
  std::array<Slot, kSlots> recent_{};  // the last accepted commands, by seq % kSlots
  JointCommand damping_;
};

}  // namespace qm::hal
