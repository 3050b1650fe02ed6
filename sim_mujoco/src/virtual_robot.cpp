#include "qm/sim/virtual_robot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <poll.h>

#include "qm/common/clock.hpp"

namespace qm::sim {

using namespace qm::can;

namespace {
constexpr int64_t kMs = 1000000;
}

DeviceKill parse_device_kill(const std::string& spec) {
  auto at = spec.find('@');
  if (at == std::string::npos || at == 0)
    throw SimError("kill '" + spec + "': expected DEVICE@SECONDS (e.g. RF_KFE@1.5)");
  DeviceKill k;
  k.device = spec.substr(0, at);
  try {
    std::size_t used = 0;
    k.at = std::stod(spec.substr(at + 1), &used);
    if (used != spec.size() - at - 1 || !(k.at >= 0)) throw std::invalid_argument("");
  } catch (const std::exception&) {
    throw SimError("kill '" + spec + "': the time after '@' must be a non-negative number of seconds");
  }
  return k;
}

std::vector<Filter> VirtualRobot::receive_filters(int bus, const CanLayout& l) {
  if (bus < kNumLegBuses) {
    std::vector<Filter> f;
    for (uint32_t id : l.leg_motor_ids) f.push_back(Filter{id, 0x7FF});
    return f;
  }
  if (bus == kArmBus) return {Filter{kArmControlId, 0x7FF}, Filter{kArmTorqueBase, 0x780}};
  return {Filter{0x7FF, 0x7FF}};  // the IMU only talks
}

VirtualRobot::VirtualRobot(const VirtualRobotConfig& config, VirtualBuses buses)
    : config_(config), sim_(config.sim), buses_(std::move(buses)) {
  if (std::abs(sim_.timestep() - 0.001) > 1e-12) {
    throw SimError("the virtual robot steps 1 ms per exchange; the scene's timestep is " +
                   std::to_string(sim_.timestep()));
  }
  for (const Disturbance& d : config.disturbances) sim_.add_disturbance(d);
  for (const DeviceKill& k : config.kills) {
    int dev = -1;
    for (int j = 0; j < kNumJoints; ++j) {
      if (kJointNames[j] == k.device) dev = j;
    }
    if (k.device == "ft") dev = kNumJoints;
    if (k.device == "imu") dev = kNumJoints + 1;
    if (dev < 0) throw SimError("kill: no device '" + k.device + "' (a joint name, 'ft' or 'imu')");
    kill_device_.push_back(dev);
  }
  kill_done_.assign(config.kills.size(), false);
  sim_.forward();
  sim_.read_sensors(s_);
  next_step_ns_ = monotonic_ns() + kMs;
}

VirtualRobot::~VirtualRobot() = default;

void VirtualRobot::send(int bus, const Frame& f) {
  if (buses_[bus]->send(f) != IoStatus::kOk) ++c_send_fail_;
}

void VirtualRobot::reply_leg(int j) {
  const Motor& m = motors_[j];
  if (m.dead) return;
  MotorReply r{uint8_t(config_.layout.leg_motor_ids[j % 3]), s_.q[j] - m.offset, s_.qd[j], applied_[j]};
  send(leg_bus_of(j), encode_motor_reply(config_.layout.leg_reply_id, r, config_.layout.leg_models[j]));
  ++c_replies_;
}

void VirtualRobot::reply_arm(int j) {
  if (motors_[j].dead) return;
  send(kArmBus, encode_arm_feedback({uint8_t(j - kFirstArmJoint + 1), s_.q[j], s_.qd[j], applied_[j]}));
  ++c_replies_;
}

void VirtualRobot::send_status(int node) {
  NodeStatus st;
  st.node = uint8_t(node);
  st.counter = status_counter_;
  if (node == kFtNode) {
    if (ft_dead_) return;
    st.state = motors_[kFirstArmJoint].enabled ? NodeState::kOperational : NodeState::kDisabled;
  } else {
    const int j = kFirstArmJoint + node - 1;
    const Motor& m = motors_[j];
    if (m.dead) return;
    st.state = m.enabled ? NodeState::kOperational : NodeState::kDisabled;
    st.faults = m.timed_out ? kFaultCommandTimeout : 0;
    st.temperature_c = int8_t(30 + std::lround(10 * std::abs(applied_[j]) / sim_.effort_limits()[j]));
  }
  send(kArmBus, encode_status(st));
}

void VirtualRobot::send_sensors() {
  const uint8_t counter = uint8_t(steps_ & 0xFF);
  if (!ft_dead_) {
    send(kArmBus, encode_ft_force({{s_.wrist_force[0], s_.wrist_force[1], s_.wrist_force[2]}, counter, 0}));
    send(kArmBus, encode_ft_torque({{s_.wrist_torque[0], s_.wrist_torque[1], s_.wrist_torque[2]}, counter, 0}));
  }
  if (!imu_dead_) {
    ImuQuat q;
    for (int i = 0; i < 4; ++i) q.wxyz[i] = s_.imu_orientation_wxyz[i];
    send(kImuBus, encode_imu_quat(q));
    send(kImuBus,
         encode_imu_gyro(
             {{s_.imu_angular_velocity[0], s_.imu_angular_velocity[1], s_.imu_angular_velocity[2]}, counter, 0}));
    send(kImuBus,
         encode_imu_acc({{s_.imu_linear_acceleration[0], s_.imu_linear_acceleration[1], s_.imu_linear_acceleration[2]},
                         counter,
                         0}));
  }
}

void VirtualRobot::handle(int bus, const Frame& f) {
  if (bus < kNumLegBuses) {
    handle_leg_frame(bus, f);
  } else if (bus == kArmBus) {
    if (auto c = decode_arm_control(f)) {
      handle_arm_control(*c);
    } else if (auto c = decode_arm_torque(f)) {
      handle_arm_torque(*c);
    } else {
      ++c_malformed_;
    }
  }
}

void VirtualRobot::handle_leg_frame(int bus, const Frame& f) {
  const double t = sim_.time();
  int k = -1;
  for (int i = 0; i < 3; ++i) {
    if (config_.layout.leg_motor_ids[i] == f.id) k = i;
  }
  if (k < 0 || f.len != 8 || f.extended || f.rtr || f.error) {
    ++c_malformed_;
    return;
  }
  const int j = bus * 3 + k;
  Motor& m = motors_[j];
  switch (motor_special(f)) {
    case MotorSpecial::kEnterMotorMode:
      m.enabled = true;
      m.last_command_t = t;
      reply_leg(j);
      return;
    case MotorSpecial::kExitMotorMode:
      m.enabled = false;
      reply_leg(j);
      return;
    case MotorSpecial::kZero:
      m.offset = s_.q[j];
      reply_leg(j);
      return;
    case MotorSpecial::kNone: break;
  }
  auto c = decode_motor_command(f, config_.layout.leg_models[j]);
  ++c_commands_;
  if (!m.commanded && cycle_first_ns_ == 0) cycle_first_ns_ = monotonic_ns();
  m.commanded = true;
  if (m.dead) return;
  m.cmd = *c;
  m.last_command_t = t;
  m.timed_out = false;
  if (config_.lockstep) {
    ++m.pending_replies;
  } else {
    reply_leg(j);
  }
}

void VirtualRobot::handle_arm_control(const ArmControlFrame& c) {
  const double t = sim_.time();
  for (int n = 1; n <= kFtNode; ++n) {
    if (c.node != 0 && c.node != n) continue;
    if (n < kFtNode) {
      Motor& m = motors_[kFirstArmJoint + n - 1];
      if (c.command == ArmControl::kEnable) {
        m.enabled = true;
        m.last_command_t = t;
      } else if (c.command == ArmControl::kDisable) {
        m.enabled = false;
      } else {
        m.timed_out = false;
      }
    }
  }
  // The F/T node follows the arm's enable (it shares the actuators' power stage here).
  for (int n = 1; n <= kFtNode; ++n) {
    if (c.node != 0 && c.node != n) continue;
    send_status(n);
    if (n < kFtNode && c.command == ArmControl::kEnable) reply_arm(kFirstArmJoint + n - 1);
  }
  if (c.command == ArmControl::kEnable) send_sensors();
}

void VirtualRobot::handle_arm_torque(const ArmTorqueCommand& c) {
  const int j = kFirstArmJoint + c.node - 1;
  Motor& m = motors_[j];
  ++c_commands_;
  if (!m.commanded && cycle_first_ns_ == 0) cycle_first_ns_ = monotonic_ns();
  m.commanded = true;
  if (m.dead) return;
  m.torque_cmd = c.torque;
  m.drive = c.drive;
  m.last_command_t = sim_.time();
  m.timed_out = false;
  if (config_.lockstep) {
    ++m.pending_replies;
  } else {
    reply_arm(j);
  }
}

void VirtualRobot::drain(int bus) {
  Frame f;
  for (int n = 0; n < 4096 && buses_[bus]->receive(f) == IoStatus::kOk; ++n) {
    if (bus != kImuBus) handle(bus, f);
  }
}

bool VirtualRobot::step_due(int64_t now) const {
  if (!config_.lockstep) return now >= next_step_ns_;
  bool any = false, all = true;
  for (const Motor& m : motors_) {
    any = any || m.commanded;
    all = all && m.commanded;
  }
  return all || (any && now - cycle_first_ns_ >= config_.layout.lockstep_grace_ms * kMs);
}

void VirtualRobot::apply_kills() {
  for (std::size_t i = 0; i < config_.kills.size(); ++i) {
    if (kill_done_[i] || sim_.time() + 1e-9 < config_.kills[i].at) continue;
    kill_done_[i] = true;
    int dev = kill_device_[i];
    if (dev < kNumJoints) motors_[dev].dead = true;
    if (dev == kNumJoints) ft_dead_ = true;
    if (dev == kNumJoints + 1) imu_dead_ = true;
    char buf[160];
    std::snprintf(buf, sizeof buf, "device %s killed at %.3f s (step %lld)", config_.kills[i].device.c_str(),
                  sim_.time(), (long long)steps_);
    event_ = buf;
    std::fprintf(stderr, "qm_virtual_robot: %s\n", buf);
  }
}

void VirtualRobot::step() {
  bool all = true;
  for (const Motor& m : motors_) all = all && m.commanded;
  if (config_.lockstep && !all) ++c_partial_cycles_;
  const double t = sim_.time();
  const double timeout = config_.layout.motor_command_timeout_ms * 1e-3;
  const auto& limit = sim_.effort_limits();
  for (int j = 0; j < kNumJoints; ++j) {
    Motor& m = motors_[j];
    double tau = 0;
    const bool fresh = t - m.last_command_t <= timeout + 1e-9;
    if (m.enabled && !m.dead && !fresh && !m.timed_out) {
      m.timed_out = true;
      ++c_timeouts_;
    }
    if (m.enabled && !m.dead && fresh) {
      if (j < kNumLegJoints) {
        const MotorCommand& c = m.cmd;
        // A drive's effective gains may differ from the commanded ones (actuator truth, to identify).
        const ActuatorTruth& a = config_.sim.actuators;
        const double kp = a.enabled ? a.drive_kp_scale[j] * c.kp : c.kp,
                     kd = a.enabled ? a.drive_kd_scale[j] * c.kd : c.kd;
        tau = c.t + kp * (c.p - (s_.q[j] - m.offset)) + kd * (c.v - s_.qd[j]);
        const Range& r = config_.layout.leg_models[j].t;
        tau = std::clamp(tau, r.lo, r.hi);
      } else if (m.drive) {
        tau = m.torque_cmd;
      }
    }
    applied_[j] = std::clamp(tau, -limit[j], limit[j]);
  }
  sim_.set_joint_torques(applied_);
  sim_.step();
  sim_.forward();
  ++steps_;
  sim_.read_sensors(s_);
  apply_kills();
  for (int j = 0; j < kNumJoints; ++j) {
    Motor& m = motors_[j];
    for (; m.pending_replies > 0; --m.pending_replies) {
      if (j < kNumLegJoints) {
        reply_leg(j);
      } else {
        reply_arm(j);
      }
    }
    m.commanded = false;
  }
  cycle_first_ns_ = 0;
  send_sensors();
  if (steps_ % config_.layout.status_period_steps == 0) {
    ++status_counter_;
    for (int n = 1; n <= kFtNode; ++n) send_status(n);
  }
  last_stream_ns_ = monotonic_ns();
}

bool VirtualRobot::service(int64_t deadline_ns, int extra_fd, bool* extra_ready) {
  int64_t now = monotonic_ns();
  if (!config_.lockstep) deadline_ns = std::min(deadline_ns, next_step_ns_);
  if (config_.lockstep) deadline_ns = std::min(deadline_ns, last_stream_ns_ + config_.layout.idle_stream_ms * kMs);
  std::vector<pollfd> p;
  for (auto& b : buses_) p.push_back(pollfd{b->fd(), POLLIN, 0});
  if (extra_fd >= 0) p.push_back(pollfd{extra_fd, POLLIN, 0});
  int64_t left = std::max<int64_t>(0, deadline_ns - now);
  timespec ts{left / 1000000000, left % 1000000000};
  int n = ::ppoll(p.data(), p.size(), &ts, nullptr);
  if (extra_ready) *extra_ready = n > 0 && extra_fd >= 0 && (p.back().revents & POLLIN);
  for (int b = 0; b < kNumBuses; ++b) drain(b);
  now = monotonic_ns();
  bool stepped = false;
  if (step_due(now)) {
    step();
    stepped = true;
    if (!config_.lockstep) {
      next_step_ns_ += kMs;
      if (next_step_ns_ < now - 100 * kMs) next_step_ns_ = now + kMs;  // fell far behind: do not burst
    }
  } else if (config_.lockstep && now - last_stream_ns_ >= config_.layout.idle_stream_ms * kMs) {
    send_sensors();  // idle: the same sample again (same counter), and the status
    for (int node = 1; node <= kFtNode; ++node) send_status(node);
    last_stream_ns_ = now;
  }
  return stepped;
}

std::vector<std::pair<std::string, int64_t>> VirtualRobot::counters() const {
  return {{"commands", c_commands_},         {"replies", c_replies_},         {"malformed_frames", c_malformed_},
          {"command_timeouts", c_timeouts_}, {"send_failures", c_send_fail_}, {"partial_cycles", c_partial_cycles_}};
}

}  // namespace qm::sim
