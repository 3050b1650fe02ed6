// The HAL node over an in-process bus, with a backend double and a controller double that
// answer on the same thread: lockstep seq matching, the realtime watchdog, command rejection,
// start-up and backend failures. Milliseconds each; the UDP runs are in tests/integration.
#include "qm/hal/hal_node.hpp"

#include <cmath>
#include <functional>

#include <gtest/gtest.h>
#include <qm/joint_command_t.hpp>
#include <qm/robot_state_t.hpp>

#include "qm/common/channels.hpp"
#include "qm/testing/memq_bus.hpp"

namespace qm::hal {
namespace {

// A robot that only records what it is told: time advances one period per write.
class RecordingBackend : public HardwareBackend {
 public:
  struct Log {
    std::vector<JointCommand> writes;
    bool activated = false, deactivated = false;
    int fail_write_at = -1;  // index of the write that fails (-1: none)
  };
  explicit RecordingBackend(Log& log) : log_(log) {}
  std::string name() const override { return "recording"; }
  double control_period() const override { return 0.001; }
  const JointArray& effort_limits() const override { return limits_; }
  void activate() override { log_.activated = true; }
  bool read(RobotSample& out) override {
    out = RobotSample{};
    out.time = double(log_.writes.size()) * 0.001;
    return true;
  }
  WriteResult write(const JointCommand& command) override {
    WriteResult r;
    if (int(log_.writes.size()) == log_.fail_write_at) {
      r.ok = false;
      r.error = "injected write failure";
      return r;
    }
    log_.writes.push_back(command);
    return r;
  }
  void deactivate() override { log_.deactivated = true; }

 private:
  Log& log_;
  JointArray limits_{};
};

HalConfig test_config(LoopMode mode) {
  HalConfig c;
  c.mode = mode;
  c.control_period = 0.001;
  c.lockstep_timeout_ms = 100;
  c.lockstep_startup_timeout_s = 0.2;
  c.watchdog_stale_ms = 20;
  return c;
}

// Answers every ROBOT_STATE (while `answer` says so) with a torque command tau_ff[0] = seq.
class ControllerDouble {
 public:
  explicit ControllerDouble(lcm::LCM& lcm) : lcm_(lcm) {
    lcm.subscribe(channel::kRobotState, &ControllerDouble::on, this);
  }
  std::function<bool(int64_t)> answer = [](int64_t) { return true; };
  std::function<void(qm::joint_command_t&)> edit = [](qm::joint_command_t&) {};
  std::vector<qm::robot_state_t> states;

 private:
  void on(const lcm::ReceiveBuffer*, const std::string&, const qm::robot_state_t* s) {
    states.push_back(*s);
    if (!answer(s->seq)) return;
    qm::joint_command_t c{};
    c.seq = s->seq;
    c.utime = s->utime;
    c.mode = qm::joint_command_t::MODE_TORQUE;
    c.tau_ff[0] = double(s->seq);
    c.source = "double";
    edit(c);
    lcm_.publish(channel::kJointCommand, &c);
  }
  lcm::LCM& lcm_;
};

TEST(HalNode, LockstepAppliesTheCommandAnsweringEachStateInOrder) {
  testing::MemqBus bus("hal");
  ControllerDouble controller(bus.lcm());
  RecordingBackend::Log log;
  HalNode node(test_config(LoopMode::kLockstep), std::make_unique<RecordingBackend>(log), {0.05, "", ""},
               bus.context());
  testing::Recorder<qm::joint_command_t> commands(bus.lcm(), channel::kJointCommand);
  EXPECT_EQ(node.run(), 0);
  // The run ends once the last state (50, published after the last write) is answered, so that
  // a log holds the answer to every state: no drain needed to see it.
  ASSERT_FALSE(controller.states.empty());
  EXPECT_EQ(controller.states.back().seq, 50);
  ASSERT_GT(commands.size(), 0u);
  EXPECT_EQ(commands.messages().back().seq, 50);
  EXPECT_TRUE(log.activated);
  EXPECT_TRUE(log.deactivated);
  ASSERT_EQ(log.writes.size(), 50u);
  for (std::size_t k = 0; k < log.writes.size(); ++k) {
    EXPECT_EQ(log.writes[k].mode, CommandMode::kTorque);
    EXPECT_EQ(log.writes[k].tau_ff[0], double(k)) << "write " << k << " must apply the answer to state " << k;
  }
  EXPECT_EQ(node.heartbeat().timeouts(), 0);
  EXPECT_FALSE(node.watchdog_tripped());
}

TEST(HalNode, LockstepEndsWithinTheTimeoutWhenTheLastStateIsNotAnswered) {
  testing::MemqBus bus("hal");
  ControllerDouble controller(bus.lcm());
  controller.answer = [](int64_t seq) { return seq < 50; };
  RecordingBackend::Log log;
  HalNode node(test_config(LoopMode::kLockstep), std::make_unique<RecordingBackend>(log), {0.05, "", ""},
               bus.context());
  EXPECT_EQ(node.run(), 0);
  EXPECT_EQ(log.writes.size(), 50u);
  EXPECT_EQ(node.heartbeat().timeouts(), 1);  // the unanswered last state, counted
}

TEST(HalNode, RealtimeWatchdogLatchesDampingWhenCommandsStop) {
  testing::MemqBus bus("hal");
  ControllerDouble controller(bus.lcm());
  controller.answer = [](int64_t seq) { return seq < 30; };
  testing::Recorder<qm::heartbeat_t> heartbeats(bus.lcm(), channel::kHeartbeat);
  RecordingBackend::Log log;
  HalNode node(test_config(LoopMode::kRealtime), std::make_unique<RecordingBackend>(log), {0.2, "", ""}, bus.context());
  EXPECT_EQ(node.run(), 0);
  bus.drain();  // the last heartbeat, published at stop
  EXPECT_TRUE(node.watchdog_tripped());
  EXPECT_EQ(node.hal_state(), HalState::kDamping);
  // Damping from the trip on, never torque again: the latch holds.
  ASSERT_FALSE(log.writes.empty());
  EXPECT_EQ(log.writes.back().mode, CommandMode::kDamping);
  bool tripped = false;
  for (const JointCommand& w : log.writes) {
    if (w.mode == CommandMode::kDamping) tripped = true;
    if (tripped) {
      EXPECT_EQ(w.mode, CommandMode::kDamping);
    }
  }
  // The trip is named and counted in the heartbeat.
  ASSERT_GT(heartbeats.size(), 0u);
  EXPECT_EQ(node.heartbeat().counter("watchdog_trips"), 1);
  bool named = false;
  for (const auto& h : heartbeats.messages()) named = named || h.status.find("watchdog") != std::string::npos;
  EXPECT_TRUE(named);
  // The published state says damping too, so that controllers and logs see it.
  EXPECT_EQ(controller.states.back().hal_state, int8_t(HalState::kDamping));
}

TEST(HalNode, RejectsNonFiniteCommandsAndCountsThem) {
  testing::MemqBus bus("hal");
  ControllerDouble controller(bus.lcm());
  controller.edit = [](qm::joint_command_t& c) {
    if (c.seq == 5) c.tau_ff[3] = NAN;
  };
  testing::Recorder<qm::heartbeat_t> heartbeats(bus.lcm(), channel::kHeartbeat);
  RecordingBackend::Log log;
  HalConfig config = test_config(LoopMode::kLockstep);
  config.lockstep_timeout_ms = 5;  // the rejected answer leaves seq 5 unanswered: one timeout
  HalNode node(config, std::make_unique<RecordingBackend>(log), {0.02, "", ""}, bus.context());
  EXPECT_EQ(node.run(), 0);
  bus.drain();
  EXPECT_EQ(node.heartbeat().timeouts(), 1);
  EXPECT_EQ(node.heartbeat().counter("rejected_commands"), 1);
  for (const JointCommand& w : log.writes) EXPECT_TRUE(std::isfinite(w.tau_ff[3]));
}

// A mode the HAL does not know acted as damping, and a negative gain pushes a joint away from
// its target: both refused like a non-finite value, never written.
TEST(HalNode, RejectsUnknownModesAndNegativeGains) {
  testing::MemqBus bus("hal");
  ControllerDouble controller(bus.lcm());
  controller.edit = [](qm::joint_command_t& c) {
    if (c.seq == 5) c.mode = 77;
    if (c.seq == 9) c.kd[2] = -1000;
  };
  RecordingBackend::Log log;
  HalConfig config = test_config(LoopMode::kLockstep);
  config.lockstep_timeout_ms = 5;  // each rejected answer leaves its seq unanswered: one timeout
  HalNode node(config, std::make_unique<RecordingBackend>(log), {0.02, "", ""}, bus.context());
  EXPECT_EQ(node.run(), 0);
  bus.drain();
  EXPECT_EQ(node.heartbeat().timeouts(), 2);
  EXPECT_EQ(node.heartbeat().counter("rejected_commands"), 2);
  for (const JointCommand& w : log.writes) {
    EXPECT_EQ(w.mode, CommandMode::kTorque);
    EXPECT_GE(w.kd[2], 0);
  }
}

// Issue 13: a second sender's command for the current seq came first and was applied, and the
// controller's real answer was refused as "seq already answered". With the controller named,
// only its commands are taken; the others are counted and never written.
TEST(HalNode, TakesCommandsOnlyFromTheControllerTheLaunchNames) {
  testing::MemqBus bus("hal");
  ControllerDouble intruder(bus.lcm());  // subscribed first: its answer arrives first
  intruder.edit = [](qm::joint_command_t& c) {
    c.source = "intruder";
    c.tau_ff[0] = 1e9;
  };
  ControllerDouble controller(bus.lcm());
  RecordingBackend::Log log;
  HalRunLimits limits{0.02, "", ""};
  limits.controller = "double";
  HalNode node(test_config(LoopMode::kLockstep), std::make_unique<RecordingBackend>(log), limits, bus.context());
  EXPECT_EQ(node.run(), 0);
  bus.drain();
  ASSERT_EQ(log.writes.size(), 20u);
  for (std::size_t k = 0; k < log.writes.size(); ++k) EXPECT_EQ(log.writes[k].tau_ff[0], double(k));
  EXPECT_GE(node.heartbeat().counter("foreign_commands"), 20);
  EXPECT_EQ(node.heartbeat().counter("rejected_commands"), 0);
  EXPECT_EQ(node.heartbeat().timeouts(), 0);
}

TEST(HalNode, GivesUpWithCode3WhenNoControllerAnswers) {
  testing::MemqBus bus("hal");
  RecordingBackend::Log log;
  HalNode node(test_config(LoopMode::kLockstep), std::make_unique<RecordingBackend>(log), {1.0, "", ""}, bus.context());
  EXPECT_EQ(node.run(), 3);
  EXPECT_TRUE(log.writes.empty());
  EXPECT_TRUE(log.deactivated);
}

TEST(HalNode, StopsWithCode4WhenTheBackendCannotWrite) {
  testing::MemqBus bus("hal");
  ControllerDouble controller(bus.lcm());
  RecordingBackend::Log log;
  log.fail_write_at = 7;
  HalNode node(test_config(LoopMode::kLockstep), std::make_unique<RecordingBackend>(log), {1.0, "", ""}, bus.context());
  EXPECT_EQ(node.run(), 4);
  EXPECT_EQ(log.writes.size(), 7u);
  EXPECT_TRUE(log.deactivated);
}

TEST(HalNode, TheStopFlagEndsTheRun) {
  testing::MemqBus bus("hal");
  ControllerDouble controller(bus.lcm());
  controller.answer = [&bus](int64_t seq) {
    if (seq == 12) bus.stop().store(true);
    return true;
  };
  RecordingBackend::Log log;
  HalNode node(test_config(LoopMode::kLockstep), std::make_unique<RecordingBackend>(log), {0, "", ""}, bus.context());
  EXPECT_EQ(node.run(), 0);
  EXPECT_LE(log.writes.size(), 13u);
  EXPECT_TRUE(log.deactivated);
}

TEST(HalNode, AStopWhileWaitingForTheLastAnswerEndsTheRunWithoutATimeout) {
  testing::MemqBus bus("hal");
  ControllerDouble controller(bus.lcm());
  controller.answer = [&bus](int64_t seq) {
    if (seq == 50) bus.stop().store(true);  // the last state: stopped instead of answered
    return seq < 50;
  };
  RecordingBackend::Log log;
  HalConfig config = test_config(LoopMode::kLockstep);
  config.lockstep_timeout_ms = 60000;  // a stop must not wait for it
  HalNode node(config, std::make_unique<RecordingBackend>(log), {0.05, "", ""}, bus.context());
  EXPECT_EQ(node.run(), 0);
  EXPECT_EQ(log.writes.size(), 50u);
  EXPECT_EQ(node.heartbeat().timeouts(), 0);
}

TEST(HalNode, WithAOneTickDelayEachTickAppliesTheAnswerToTheStateBefore) {
  testing::MemqBus bus("hal");
  ControllerDouble controller(bus.lcm());
  RecordingBackend::Log log;
  HalConfig config = test_config(LoopMode::kLockstep);
  config.command_delay_ticks = 1;
  HalNode node(config, std::make_unique<RecordingBackend>(log), {0.05, "", ""}, bus.context());
  EXPECT_EQ(node.run(), 0);
  ASSERT_EQ(log.writes.size(), 50u);
  EXPECT_EQ(log.writes[0].tau_ff[0], 0.0) << "the first tick has only the answer to state 0";
  for (std::size_t k = 1; k < log.writes.size(); ++k) {
    EXPECT_EQ(log.writes[k].tau_ff[0], double(k - 1)) << "write " << k << " must apply the answer to state " << k - 1;
  }
  EXPECT_EQ(node.heartbeat().counter("missed_ticks"), 0);
  EXPECT_EQ(node.heartbeat().timeouts(), 0);
}

TEST(HalNode, ATickWithoutItsAnswerIsCountedAsMissedAndHoldsTheLastCommand) {
  testing::MemqBus bus("hal");
  ControllerDouble controller(bus.lcm());
  controller.answer = [](int64_t seq) { return seq != 10 && seq != 11; };
  RecordingBackend::Log log;
  HalConfig config = test_config(LoopMode::kLockstep);
  config.lockstep_timeout_ms = 2;
  HalNode node(config, std::make_unique<RecordingBackend>(log), {0.03, "", ""}, bus.context());
  EXPECT_EQ(node.run(), 0);
  EXPECT_EQ(node.heartbeat().counter("missed_ticks"), 2);
  EXPECT_EQ(node.heartbeat().timeouts(), 2);
  EXPECT_EQ(log.writes[10].tau_ff[0], 9.0) << "held: the answer to state 9";
  EXPECT_EQ(log.writes[11].tau_ff[0], 9.0);
  EXPECT_EQ(log.writes[12].tau_ff[0], 12.0);
  EXPECT_FALSE(node.watchdog_tripped()) << "2 ticks are well inside the watchdog's bound";
}

TEST(HalNode, DampingAskedForByTheControllerIsNamedInTheHeartbeat) {
  testing::MemqBus bus("hal");
  ControllerDouble controller(bus.lcm());
  controller.edit = [](qm::joint_command_t& c) {
    if (c.seq >= 20) c.mode = qm::joint_command_t::MODE_DAMPING;
  };
  testing::Recorder<qm::heartbeat_t> heartbeats(bus.lcm(), channel::kHeartbeat);
  RecordingBackend::Log log;
  HalNode node(test_config(LoopMode::kLockstep), std::make_unique<RecordingBackend>(log), {0.04, "", ""},
               bus.context());
  EXPECT_EQ(node.run(), 0);
  bus.drain();
  EXPECT_EQ(node.hal_state(), HalState::kDamping);
  bool named = false;
  for (const auto& h : heartbeats.messages()) {
    named = named || (h.state == qm::heartbeat_t::STATE_DEGRADED &&
                      h.status.find("the controller asked for it") != std::string::npos);
  }
  EXPECT_TRUE(named) << "a HAL in damping must say so: the supervisor reports the run as degraded";
}

}  // namespace
}  // namespace qm::hal
