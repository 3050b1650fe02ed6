#pragma once
// The robot on CAN buses (can/CAN_PROTOCOL.md): Aliengo leg motors on four buses, the Kinova-style
// arm and the wrist F/T sensor on a fifth, the trunk IMU on a sixth. One exchange per control
// tick: write() sends every command and waits for the replies; read() returns the sample they
// assembled. Faults latch the safe state (damping on every device still answering):
//   a device that misses `missed_replies_fault` replies in a row is dead, named in fault();
//   a bus that goes down is reported and reopened every `bus_retry_ms`;
//   malformed frames (wrong length, unknown id) are counted and dropped.
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "qm/common/window_stats.hpp"
#include "qm/can/can_bus.hpp"
#include "qm/can/layout.hpp"
#include "qm/hal/hal_config.hpp"
#include "qm/hal/hardware_interface.hpp"
#include "qm/hal/joint_control.hpp"

namespace qm::hal {

struct CanBackendConfig {
  can::CanLayout layout;
  double control_period = 0.001;
  bool lockstep = true;          // wait for every reply and a fresh sensor sample each tick
  JointArray default_damping{};  // damping mode / safe state gains
  JointArray effort_limits{};    // [N m], the HAL's clamp (as the sim backend's)
};

// config/hal_can.toml's [can]: the bus layout file and the effort limits, with the loop settings.
// Reads the whole file (the loop settings too, which it also checks): refuses unknown keys.
CanBackendConfig load_can_backend_config(const Config& config, const HalConfig& loop);

using BusOpener = std::function<std::unique_ptr<can::CanBus>(int bus_index, const std::string& interface)>;

class CanBackend final : public HardwareBackend {
 public:
  // `opener` defaults to SocketCAN with the receive filters of each bus.
  explicit CanBackend(const CanBackendConfig& config, BusOpener opener = {});
  ~CanBackend() override;

  std::string name() const override { return "can"; }
  double control_period() const override { return config_.control_period; }
  const JointArray& effort_limits() const override { return config_.effort_limits; }
  void activate() override;
  bool read(RobotSample& out) override;
  WriteResult write(const JointCommand& command) override;
  void deactivate() override;
  std::vector<std::pair<std::string, int64_t>> counters() const override;
  std::string stats_json() override;

  const std::string& fault() const { return fault_; }
  static std::vector<can::Filter> receive_filters(int bus_index, const can::CanLayout& layout);

 private:
  struct Device {
    std::string name;
    int bus = 0;
    bool expected = false;  // a reply is due in this exchange
    bool replied = false;
    int misses = 0;
    bool dead = false;
  };
  struct Bus {
    std::unique_ptr<can::CanBus> bus;
    bool down = false;
    int64_t next_retry_ns = 0;
    int64_t sent_ns = 0;
    WindowStats rtt_us{1 << 16};
  };
  enum : int { kFtDevice = kNumJoints, kImuDevice = kNumJoints + 1, kNumDevices = kNumJoints + 2 };

  void open_buses();
  void send(int bus, const can::Frame& f);
  void drain(int bus);
  void handle(int bus, const can::Frame& f);
  void handle_leg_reply(int bus, const can::Frame& f);
  void send_leg_commands(const JointCommand& c);
  void send_arm_torques(const JointCommand& c, const TorqueResult& t);
  void count_missed_replies();
  void handle_arm_frame(const can::Frame& f);
  void handle_imu_frame(const can::Frame& f);
  void mark_replied(int device);
  void note_round_trip(int bus);  // the bus's round trip, once every reply it owed is in
  void bus_down(int bus, const std::string& why);
  void retry_buses();
  void latch_fault(const std::string& what);
  bool all_replied() const;
  void wait_replies(int64_t deadline_ns);
  void wait_bringup(const std::function<bool()>& done, const std::string& what,
                    const std::function<void()>& resend = {});
  void send_leg_commands(const JointCommand& c, const JointArray& tau_arm);

  CanBackendConfig config_;
  BusOpener opener_;
  std::vector<Bus> buses_;
  std::array<Device, kNumDevices> devices_;
  RobotSample sample_;
  int64_t ticks_ = 0;
  std::string fault_;
  uint8_t arm_counter_ = 0;
  // sensor freshness: the sample counter of the last complete F/T and IMU sample taken
  int ft_force_counter_ = -1, ft_torque_counter_ = -1, ft_taken_ = -1;
  int imu_gyro_counter_ = -1, imu_acc_counter_ = -1, imu_taken_ = -1;
  bool imu_quat_seen_ = false;
  std::array<double, 3> ft_pending_force_{}, ft_pending_torque_{}, imu_pending_gyro_{}, imu_pending_acc_{};
  std::array<double, 4> imu_pending_quat_{1, 0, 0, 0};
  std::array<can::NodeStatus, can::kFtNode + 1> node_status_{};
  std::array<bool, can::kFtNode + 1> node_status_seen_{};
  std::array<bool, kNumLegJoints> motor_enabled_{};
  int64_t c_malformed_ = 0, c_error_frames_ = 0, c_missed_ = 0, c_bus_down_ = 0, c_dead_ = 0, c_node_faults_ = 0,
          c_saturated_ = 0;
  bool activated_ = false;
};

}  // namespace qm::hal
