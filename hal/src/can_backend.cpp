#include "qm/hal/can_backend.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include <linux/can/error.h>

#include "qm/common/clock.hpp"
#include "qm/common/robot_config.hpp"
#include "qm/hal/joint_control.hpp"

namespace qm::hal {

using namespace qm::can;

namespace {
constexpr int64_t kMs = 1000000;

std::string percentiles_json(WindowStats& w) {
  Percentiles p = w.summarize();
  char buf[160];
  std::snprintf(buf, sizeof buf, "{\"p50\": %.3f, \"p99\": %.3f, \"max\": %.3f, \"count\": %zu}", p.p50, p.p99, p.max,
                p.count);
  return buf;
}
}  // namespace

std::vector<Filter> CanBackend::receive_filters(int bus, const CanLayout& l) {
  if (bus < kNumLegBuses) return {Filter{0x000, 0x700}};                    // replies (and junk) in 0x000..0x0FF
  if (bus == kArmBus) return {Filter{0x180, 0x780}, Filter{0x700, 0x780}};  // feedback, F/T; status
  return {Filter{0x200, 0x780}};                                            // IMU
}

CanBackend::CanBackend(const CanBackendConfig& config, BusOpener opener)
    : config_(config), opener_(std::move(opener)), buses_(kNumBuses) {
  if (!opener_) {
    opener_ = [this](int b, const std::string& iface) {
      return open_socketcan(iface, receive_filters(b, config_.layout), true);
    };
  }
  for (int j = 0; j < kNumJoints; ++j) {
    devices_[j].name = joint_device_name(config_.layout, j);
    devices_[j].bus = j < kNumLegJoints ? leg_bus_of(j) : kArmBus;
  }
  devices_[kFtDevice].name = ft_device_name(config_.layout);
  devices_[kFtDevice].bus = kArmBus;
  devices_[kImuDevice].name = imu_device_name(config_.layout);
  devices_[kImuDevice].bus = kImuBus;
}

CanBackend::~CanBackend() = default;

void CanBackend::open_buses() {
  for (int b = 0; b < kNumBuses; ++b) {
    try {
      buses_[b].bus = opener_(b, config_.layout.interfaces[b]);
    } catch (const std::exception& e) {
      throw std::runtime_error(std::string("bus ") + kBusNames[b] + ": " + e.what());
    }
  }
}

void CanBackend::latch_fault(const std::string& what) {
  std::fprintf(stderr, "qm_hal: can: %s\n", what.c_str());
  if (fault_.empty()) {
    fault_ = what + "; safe state (damping)";
  } else if (fault_.size() < 400) {
    fault_ = what + "; " + fault_;
  }
}

void CanBackend::bus_down(int b, const std::string& why) {
  Bus& bus = buses_[b];
  if (bus.down) return;
  bus.down = true;
  bus.next_retry_ns = monotonic_ns() + config_.layout.bus_retry_ms * kMs;
  ++c_bus_down_;
  latch_fault(std::string("bus ") + kBusNames[b] + " (" + config_.layout.interfaces[b] + ") down: " + why +
              "; retrying every " + std::to_string(config_.layout.bus_retry_ms) + " ms");
}

void CanBackend::retry_buses() {
  const int64_t now = monotonic_ns();
  for (int b = 0; b < kNumBuses; ++b) {
    Bus& bus = buses_[b];
    if (!bus.down || now < bus.next_retry_ns) continue;
    bus.next_retry_ns = now + config_.layout.bus_retry_ms * kMs;
    if (!bus.bus->reopen()) continue;
    bus.down = false;
    std::fprintf(stderr, "qm_hal: can: bus %s (%s) reopened\n", kBusNames[b], config_.layout.interfaces[b].c_str());
    if (b < kNumLegBuses) {
      for (int k = 0; k < 3; ++k)
        send(b, encode_motor_special(config_.layout.leg_motor_ids[k], MotorSpecial::kEnterMotorMode));
    } else if (b == kArmBus) {
      send(b, encode_arm_control({ArmControl::kEnable, 0}));
    }
  }
}

void CanBackend::send(int b, const Frame& f) {
  Bus& bus = buses_[b];
  if (bus.down) return;
  IoStatus s = bus.bus->send(f);
  if (s == IoStatus::kDown) {
    bus_down(b, bus.bus->last_error());
  } else if (s != IoStatus::kOk) {
    ++c_error_frames_;  // a full transmit queue or an I/O error: the frame is lost, the reply will be missed
  }
}

void CanBackend::drain(int b) {
  Bus& bus = buses_[b];
  if (bus.down) return;
  Frame f;
  for (int n = 0; n < 4096; ++n) {
    IoStatus s = bus.bus->receive(f);
    if (s == IoStatus::kOk) {
      handle(b, f);
      continue;
    }
    if (s == IoStatus::kDown) bus_down(b, bus.bus->last_error());
    if (s == IoStatus::kError) ++c_error_frames_;
    return;
  }
}

void CanBackend::handle(int b, const Frame& f) {
  if (f.error) {
    ++c_error_frames_;
    if (f.id & CAN_ERR_BUSOFF) bus_down(b, "bus-off error frame");
    return;
  }
  if (b < kNumLegBuses) {
    handle_leg_reply(b, f);
  } else if (b == kArmBus) {
    handle_arm_frame(f);
  } else {
    handle_imu_frame(f);
  }
  note_round_trip(b);
}

void CanBackend::mark_replied(int dev) {
  Device& d = devices_[dev];
  d.replied = true;
  d.misses = 0;
}

void CanBackend::handle_leg_reply(int b, const Frame& f) {
  const CanLayout& l = config_.layout;
  if (f.id != l.leg_reply_id || f.len != 6 || f.rtr || f.extended) {
    ++c_malformed_;
    return;
  }
  int k = -1;
  for (int i = 0; i < 3; ++i) {
    if (l.leg_motor_ids[i] == f.data[0]) k = i;
  }
  if (k < 0) {
    ++c_malformed_;
    return;
  }
  const int j = b * 3 + k;
  auto r = decode_motor_reply(f, l.leg_models[j]);
  sample_.q[j] = r->p + (l.zero_at_start ? l.zero_position[j] : 0.0);
  sample_.qd[j] = r->v;
  sample_.tau[j] = r->t;
  mark_replied(j);
}

void CanBackend::handle_arm_frame(const Frame& f) {
  const CanLayout& l = config_.layout;
  if (auto fb = decode_arm_feedback(f)) {
    const int j = kFirstArmJoint + fb->node - 1;
    sample_.q[j] = fb->position;
    sample_.qd[j] = fb->velocity;
    sample_.tau[j] = fb->torque;
    mark_replied(j);
  } else if (auto h = decode_ft(f)) {
    auto& dst = f.id == kFtForceId ? ft_pending_force_ : ft_pending_torque_;
    for (int i = 0; i < 3; ++i) dst[i] = h->xyz[i];
    (f.id == kFtForceId ? ft_force_counter_ : ft_torque_counter_) = h->counter;
    // Force and torque of one sample carry the same counter: take the pair once both are in.
    if (ft_force_counter_ == ft_torque_counter_ && ft_force_counter_ != ft_taken_) {
      ft_taken_ = ft_force_counter_;
      for (int i = 0; i < 3; ++i) {
        sample_.wrist_force[i] = ft_pending_force_[i];
        sample_.wrist_torque[i] = ft_pending_torque_[i];
      }
      mark_replied(kFtDevice);
    }
  } else if (auto s = decode_status(f)) {
    const bool was_fault = node_status_seen_[s->node] && node_status_[s->node].state == NodeState::kFault;
    node_status_[s->node] = *s;
    node_status_seen_[s->node] = true;
    if (s->state == NodeState::kFault && !was_fault) {
      ++c_node_faults_;
      char bits[8];
      std::snprintf(bits, sizeof bits, "0x%02X", s->faults);
      latch_fault((s->node == kFtNode ? ft_device_name(l) : joint_device_name(l, kFirstArmJoint + s->node - 1)) +
                  " reports a fault (bits " + bits + ")");
    }
  } else {
    ++c_malformed_;
  }
}

void CanBackend::handle_imu_frame(const Frame& f) {
  if (auto q = decode_imu_quat(f)) {
    for (int i = 0; i < 4; ++i) imu_pending_quat_[i] = q->wxyz[i];
    imu_quat_seen_ = true;
  } else if (auto v = decode_imu_vector(f)) {
    auto& dst = f.id == kImuGyroId ? imu_pending_gyro_ : imu_pending_acc_;
    for (int i = 0; i < 3; ++i) dst[i] = v->xyz[i];
    (f.id == kImuGyroId ? imu_gyro_counter_ : imu_acc_counter_) = v->counter;
    if (imu_quat_seen_ && imu_gyro_counter_ == imu_acc_counter_ && imu_acc_counter_ != imu_taken_) {
      imu_taken_ = imu_acc_counter_;
      sample_.imu_orientation_wxyz = imu_pending_quat_;
      sample_.imu_angular_velocity = imu_pending_gyro_;
      sample_.imu_linear_acceleration = imu_pending_acc_;
      mark_replied(kImuDevice);
    }
  } else {
    ++c_malformed_;
  }
}

// Round trip of a bus: from its first command to the last reply it owed.
void CanBackend::note_round_trip(int b) {
  Bus& bus = buses_[b];
  if (bus.sent_ns <= 0) return;
  for (const Device& d : devices_) {
    if (d.bus == b && d.expected && !d.replied) return;
  }
  bus.rtt_us.add((monotonic_ns() - bus.sent_ns) * 1e-3);
  bus.sent_ns = 0;
}

bool CanBackend::all_replied() const {
  for (const Device& d : devices_) {
    if (d.expected && !d.replied && !buses_[d.bus].down) return false;
  }
  return true;
}

void CanBackend::wait_replies(int64_t deadline_ns) {
  std::vector<CanBus*> polled;
  for (;;) {
    for (int b = 0; b < kNumBuses; ++b) drain(b);
    if (all_replied()) return;
    polled.clear();
    for (Bus& b : buses_) {
      if (!b.down) polled.push_back(b.bus.get());
    }
    if (monotonic_ns() >= deadline_ns || wait_readable(polled, deadline_ns) == 0) {
      for (int b = 0; b < kNumBuses; ++b) drain(b);
      return;
    }
  }
}

void CanBackend::wait_bringup(const std::function<bool()>& done, const std::string& what,
                              const std::function<void()>& resend) {
  const int64_t give_up = monotonic_ns() + config_.layout.bringup_timeout_ms * kMs;
  int64_t next_resend = monotonic_ns() + 200 * kMs;
  std::vector<CanBus*> polled;
  for (Bus& b : buses_) polled.push_back(b.bus.get());
  for (;;) {
    for (int b = 0; b < kNumBuses; ++b) drain(b);
    for (int b = 0; b < kNumBuses; ++b) {
      if (buses_[b].down) {
        throw std::runtime_error(std::string("bring-up: bus ") + kBusNames[b] + " (" + config_.layout.interfaces[b] +
                                 ") is down: " + buses_[b].bus->last_error());
      }
    }
    if (done()) return;
    if (monotonic_ns() > give_up) {
      throw std::runtime_error("bring-up: no answer from " + what + " within " +
                               std::to_string(config_.layout.bringup_timeout_ms) + " ms");
    }
    if (resend && monotonic_ns() >= next_resend) {
      resend();  // the device may have come up after our first frame
      next_resend += 200 * kMs;
    }
    wait_readable(polled, std::min(give_up, monotonic_ns() + 20 * kMs));
  }
}

void CanBackend::activate() {
  const CanLayout& l = config_.layout;
  open_buses();
  fault_.clear();
  for (Device& d : devices_) d = Device{d.name, d.bus};
  // 1. leg motors in order: enter motor mode, then zero where configured
  for (int j = 0; j < kNumLegJoints; ++j) {
    const int b = leg_bus_of(j);
    const uint32_t id = l.leg_motor_ids[j % 3];
    devices_[j].replied = false;
    auto enter = [&] { send(b, encode_motor_special(id, MotorSpecial::kEnterMotorMode)); };
    enter();
    wait_bringup([&] { return devices_[j].replied; }, devices_[j].name + " to 'enter motor mode'", enter);
    if (l.zero_at_start) {
      devices_[j].replied = false;
      send(b, encode_motor_special(id, MotorSpecial::kZero));
      wait_bringup([&] { return devices_[j].replied; }, devices_[j].name + " to 'zero position'");
    }
    motor_enabled_[j] = true;
  }
  // 2. arm actuators and F/T sensor: enable every node, then each must report operational
  for (int j = kFirstArmJoint; j < kNumJoints; ++j) devices_[j].replied = false;
  devices_[kFtDevice].replied = false;
  ft_taken_ = imu_taken_ = -1;  // any complete sample counts at bring-up
  auto enable = [&] { send(kArmBus, encode_arm_control({ArmControl::kEnable, 0})); };
  enable();
  for (int n = 1; n <= kFtNode; ++n) {
    std::string who = n == kFtNode ? ft_device_name(l) : joint_device_name(l, kFirstArmJoint + n - 1);
    wait_bringup([&] { return node_status_seen_[n] && node_status_[n].state == NodeState::kOperational; },
                 who + " (status 'operational' after enable)", enable);
    if (n < kFtNode)
      wait_bringup([&] { return devices_[kFirstArmJoint + n - 1].replied; }, who + " (feedback)", enable);
  }
  wait_bringup([&] { return devices_[kFtDevice].replied; }, ft_device_name(l) + " (wrench frames)");
  // 3. IMU: a complete sample
  wait_bringup([&] { return devices_[kImuDevice].replied; }, imu_device_name(l) + " (a complete sample)");
  for (Device& d : devices_) d.replied = false;
  ticks_ = 0;
  sample_.time = 0;
  activated_ = true;
}

bool CanBackend::read(RobotSample& out) {
  out = sample_;
  return activated_;
}

WriteResult CanBackend::write(const JointCommand& requested) {
  WriteResult result;
  retry_buses();
  JointCommand safe;  // damping with the default gains
  const JointCommand& c = fault_.empty() ? requested : safe;
  const TorqueResult t =
      compute_joint_torques(c, sample_.q, sample_.qd, config_.effort_limits, config_.default_damping);
  result.clamped_mask = t.clamped_mask;

  for (int i = 0; i < kNumDevices; ++i) {
    Device& d = devices_[i];
    d.replied = false;
    d.expected = !d.dead && !buses_[d.bus].down && (i < kNumJoints || config_.lockstep);
  }
  const int64_t start = monotonic_ns();
  for (int b = 0; b < kNumBuses; ++b) buses_[b].sent_ns = buses_[b].down ? 0 : start;
  send_leg_commands(c);
  send_arm_torques(c, t);
  const int64_t timeout_ns = config_.lockstep ? config_.layout.lockstep_reply_timeout_ms * kMs
                                              : config_.layout.realtime_reply_timeout_us * 1000LL;
  wait_replies(start + timeout_ns);
  count_missed_replies();
  ++ticks_;
  sample_.time = ticks_ * config_.control_period;
  result.fault = fault_;
  return result;
}

// Legs: the motors run the PD from the packed fields.
void CanBackend::send_leg_commands(const JointCommand& c) {
  const CanLayout& l = config_.layout;
  for (int j = 0; j < kNumLegJoints; ++j) {
    const MotorModel& m = l.leg_models[j];
    const double zero = l.zero_at_start ? l.zero_position[j] : 0.0;
    MotorCommand mc;
    switch (c.mode) {
      case CommandMode::kTorque: mc = {c.q_des[j] - zero, c.qd_des[j], c.kp[j], c.kd[j], c.tau_ff[j]}; break;
      case CommandMode::kDamping:
        mc = {sample_.q[j] - zero, 0.0, 0.0, c.kd[j] > 0 ? c.kd[j] : config_.default_damping[j], 0.0};
        break;
      case CommandMode::kOff: mc = {sample_.q[j] - zero, 0.0, 0.0, 0.0, 0.0}; break;
    }
    uint8_t sat = 0;
    send(leg_bus_of(j), encode_motor_command(l.leg_motor_ids[j % 3], mc, m, &sat));
    if (sat) ++c_saturated_;
  }
}

// Arm: torque commands from the joint law evaluated here (the arm takes torques).
void CanBackend::send_arm_torques(const JointCommand& c, const TorqueResult& t) {
  ++arm_counter_;
  for (int n = 1; n <= kArmNodes; ++n) {
    const int j = kFirstArmJoint + n - 1;
    bool sat = false;
    send(kArmBus, encode_arm_torque({uint8_t(n), t.tau[j], arm_counter_, c.mode != CommandMode::kOff}, &sat));
    if (sat) ++c_saturated_;
  }
}

void CanBackend::count_missed_replies() {
  for (int i = 0; i < kNumDevices; ++i) {
    Device& d = devices_[i];
    const bool owed =
        i < kNumJoints ? d.expected : (!d.dead && !buses_[d.bus].down);  // realtime sensors: owe a fresh sample too
    if (!owed || d.replied) continue;
    ++d.misses;
    ++c_missed_;
    if (d.misses >= config_.layout.missed_replies_fault && !d.dead) {
      d.dead = true;
      ++c_dead_;
      latch_fault("device " + d.name + " stopped answering (" + std::to_string(d.misses) + " missed replies)");
    }
  }
}

void CanBackend::deactivate() {
  if (!activated_) return;
  activated_ = false;
  for (int j = 0; j < kNumLegJoints; ++j) {
    send(leg_bus_of(j), encode_motor_special(config_.layout.leg_motor_ids[j % 3], MotorSpecial::kExitMotorMode));
  }
  send(kArmBus, encode_arm_control({ArmControl::kDisable, 0}));
  std::string line = "qm_hal: can exchange round trip [us] p50/p99:";
  for (int b = 0; b < kNumBuses; ++b) {
    Percentiles p = buses_[b].rtt_us.summarize();
    char buf[96];
    std::snprintf(buf, sizeof buf, " %s %.0f/%.0f", kBusNames[b], p.p50, p.p99);
    line += buf;
  }
  std::fprintf(stderr, "%s; malformed %lld, error frames %lld, missed replies %lld, dead devices %lld\n", line.c_str(),
               (long long)c_malformed_, (long long)c_error_frames_, (long long)c_missed_, (long long)c_dead_);
}

std::vector<std::pair<std::string, int64_t>> CanBackend::counters() const {
  return {{"malformed_frames", c_malformed_},  {"error_frames", c_error_frames_}, {"missed_replies", c_missed_},
          {"dead_devices", c_dead_},           {"bus_down_events", c_bus_down_},  {"node_faults", c_node_faults_},
          {"saturated_commands", c_saturated_}};
}

std::string CanBackend::stats_json() {
  std::string s = "{\"exchange_rtt_us\": {";
  for (int b = 0; b < kNumBuses; ++b) {
    s += std::string(b ? ", " : "") + "\"" + kBusNames[b] + "\": " + percentiles_json(buses_[b].rtt_us);
  }
  s += "}";
  for (auto& [name, value] : counters()) s += ", \"" + name + "\": " + std::to_string(value);
  s += "}";
  return s;
}

CanBackendConfig load_can_backend_config(const Config& c, const HalConfig& h) {
  CanBackendConfig b;
  load_hal_loop_config(c);  // the rest of the file (read for `h`), known here for reject_unknown_keys
  const std::string layout_path = resolve_path(c.get_string("can.layout"), c.origin_of("can.layout"));
  b.layout = can::load_can_layout(Config::load(layout_path));
  b.control_period = h.control_period;
  b.lockstep = h.mode == LoopMode::kLockstep;
  b.default_damping = h.damping_kd;
  const auto e = c.get_doubles("can.effort_limits", kNumJoints);
  for (int i = 0; i < kNumJoints; ++i) {
    if (!(e[i] > 0)) c.fail("can.effort_limits", "limits must be positive");
    b.effort_limits[i] = e[i];
  }
  c.reject_unknown_keys();
  return b;
}

}  // namespace qm::hal
