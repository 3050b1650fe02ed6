#pragma once
// The HAL node (the logic of qm_hal): publishes ROBOT_STATE (and, simulated, SIM_TRUTH) every
// control tick, applies the JOINT_CMD answering it, and keeps the robot safe when commands stop.
// Loop modes (docs/architecture.md, "Loop modes"): lockstep waits for the command answering seq
// k before the physics advances; realtime ticks on absolute monotonic time and applies the
// latest command. In both, a command older than the watchdog bound latches damping.
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <qm/disturbance_t.hpp>
#include <qm/joint_command_t.hpp>
#include <qm/robot_state_t.hpp>
#include <qm/sim_truth_t.hpp>

#include "qm/common/node.hpp"
#include "qm/common/window_stats.hpp"
#include "qm/hal/command_arbiter.hpp"
#include "qm/hal/hal_config.hpp"
#include "qm/hal/hardware_interface.hpp"
#include "qm/sim/mujoco_sim.hpp"

namespace qm::hal {

// What qm_hal's flags choose; make_backend turns it into a configuration and a backend.
struct HalNodeOptions {
  std::string backend = "sim";            // sim | can
  std::vector<std::string> config_paths;  // config/hal_sim.toml or hal_can.toml, then overlays
  std::vector<std::string> robot_paths;   // sim: the start pose instead of sim.robot_config's file
  std::string mode;                       // lockstep | realtime | "": the config's
  int command_delay_ticks = -1;           // 0 | 1, -1: the config's (hal.command_delay_ticks)
  double friction = 0;                    // sim: floor friction instead of the config's (> 0)
  std::string scene;                      // sim: MJCF scene instead of the config's
  std::string disturbances;               // sim: a scenario whose [[disturbance]] tables are applied
};

struct HalRun {
  HalConfig config;
  std::unique_ptr<HardwareBackend> backend;
};

// Loads the configuration layers and builds the backend; throws with the file and key at fault.
HalRun make_backend(const HalNodeOptions& options);

struct HalRunLimits {
  double duration_s = 0;   // stop after this much robot time [s]; 0: until stopped
  std::string stats_path;  // write run-wide loop figures as JSON here at exit; "": none
  // The one source (joint_command_t.source, the controller's process name) whose JOINT_CMDs are
  // taken; the others are refused and counted ("foreign_commands"). "": any source, with a
  // warning at start. The launch files name it. A name is not an authentication: LCM has none,
  // so this guards against a second controller or a tool left running, not against an attacker.
  std::string controller;
};

class HalNode {
 public:
  HalNode(const HalConfig& config, std::unique_ptr<HardwareBackend> backend, const HalRunLimits& limits,
          const NodeContext& ctx);
  // Runs until ctx.stop, the duration, or a backend failure. Exit codes: 0 done, 3 no first
  // command, 4 backend write failed.
  int run();

  const HeartbeatPublisher& heartbeat() const { return heartbeat_; }
  int64_t seq() const { return seq_; }
  HalState hal_state() const { return hal_state_; }
  bool watchdog_tripped() const { return arbiter_.watchdog_tripped(); }

 private:
  bool tick();                     // one control tick after the wait; false: stop with exit code 4
  bool answered_for_tick() const;  // the command this tick applies is in
  void count_realtime_overrun(int64_t work_end, int64_t period_ns, int64_t& deadline);
  void report(const std::string& what, int8_t state);
  void update_backend_counters();
  void publish_state(int64_t seq);
  void check_for_fall(int64_t seq);
  bool wait_for_first_command();
  // Lockstep: handles LCM until the answer to state `seq` is in, a stop, or the lockstep timeout
  // (counted).
  void wait_lockstep(int64_t seq);
  void wait_realtime(int64_t deadline);
  void on_command(const lcm::ReceiveBuffer*, const std::string&, const qm::joint_command_t* m);
  void on_disturbance(const lcm::ReceiveBuffer*, const std::string&, const qm::disturbance_t* m);
  int stop(int code);
  void write_stats(const Percentiles& lat);

  const NodeContext& ctx_;
  HalConfig config_;
  std::string stats_path_;
  std::string controller_;  // HalRunLimits::controller
  int64_t loop_start_ns_ = 0;
  std::unique_ptr<HardwareBackend> backend_;
  HeartbeatPublisher heartbeat_;
  DecodingSubscriber subscriber_;  // after heartbeat_, which it counts in
  CommandArbiter arbiter_;
  JointCommand compensated_;  // the command with the friction compensation applied (no allocation)
  int64_t duration_ticks_;
  int64_t seq_ = 0;
  uint32_t clamped_ = 0;
  HalState hal_state_ = HalState::kDamping;
  std::array<int64_t, 64> state_published_us_{};  // by seq % 64: when each recent state went out (wall, us)
  qm::robot_state_t state_msg_{};
  qm::sim_truth_t truth_msg_{};
  sim::TruthSample truth_;
  WindowStats latency_run_;
  int64_t applied_seq() const { return seq_ - config_.command_delay_ticks; }  // whose answer this tick applies
  static constexpr double kFallHeightFraction = 0.5;
  double start_height_ = 0;
  bool fallen_ = false;
  int c_falls_;
  int c_missed_, c_clamped_, c_rejected_, c_foreign_, c_watchdog_, c_dist_ok_, c_dist_bad_, c_faults_;
  std::vector<int> backend_counters_;
  std::string fault_;
};

}  // namespace qm::hal
