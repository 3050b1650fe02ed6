#include "qm/can/layout.hpp"

#include <map>

namespace qm::can {

namespace {
Range range(const Config& c, const std::string& key) {
  auto v = c.get_doubles(key, 2);
  if (!(v[0] < v[1])) c.fail(key, "must be [low, high] with low < high");
  return Range{v[0], v[1]};
}
}  // namespace

CanLayout load_can_layout(const Config& c) {
  CanLayout l;
  for (int b = 0; b < kNumBuses; ++b) {
    std::string key = std::string("buses.") + kBusNames[b];
    l.interfaces[b] = c.get_string(key);
    if (l.interfaces[b].empty() || l.interfaces[b].size() > 15)
      c.fail(key, "must be an interface name of 1..15 characters");
    for (int a = 0; a < b; ++a) {
      if (l.interfaces[a] == l.interfaces[b])
        c.fail(key, "interface '" + l.interfaces[b] + "' is already bus " + kBusNames[a]);
    }
  }
  l.leg_reply_id = uint32_t(c.get_int("legs.reply_id", l.leg_reply_id));
  auto ids = c.get_doubles("legs.motor_ids", 3);
  for (int i = 0; i < 3; ++i) {
    if (ids[i] < 1 || ids[i] > 0x7F || ids[i] != int(ids[i]))
      c.fail("legs.motor_ids", "ids must be whole numbers in 1..127");
    l.leg_motor_ids[i] = uint32_t(ids[i]);
    if (l.leg_motor_ids[i] == l.leg_reply_id) c.fail("legs.motor_ids", "a motor id equals legs.reply_id");
  }
  if (l.leg_motor_ids[0] == l.leg_motor_ids[1] || l.leg_motor_ids[1] == l.leg_motor_ids[2] ||
      l.leg_motor_ids[0] == l.leg_motor_ids[2]) {
    c.fail("legs.motor_ids", "ids must differ");
  }
  auto models = c.get_strings("legs.models");
  if (models.size() != 3) c.fail("legs.models", "needs 3 model names (HAA, HFE, KFE)");
  l.zero_at_start = c.get_bool("legs.zero_at_start", l.zero_at_start);
  // The zero pose is checked when given, used only with zero_at_start.
  std::vector<double> zero(3, 0.0);
  if (l.zero_at_start || c.has("legs.zero_position")) {
    std::vector<double> z = c.get_doubles("legs.zero_position", 3);
    if (l.zero_at_start) zero = z;
  }
  // Every [motor_model.*] is read and checked, also those no joint uses.
  std::map<std::string, MotorModel> motor_models;
  for (const std::string& name : c.keys("motor_model")) {
    std::string base = "motor_model." + name;
    MotorModel m;
    m.p = range(c, base + ".position");
    m.v = range(c, base + ".velocity");
    m.kp = range(c, base + ".kp");
    m.kd = range(c, base + ".kd");
    m.t = range(c, base + ".torque");
    if (m.kp.lo != 0 || m.kd.lo != 0) c.fail(base, "kp and kd ranges must start at 0");
    motor_models[name] = m;
  }
  for (int j = 0; j < kNumLegJoints; ++j) {
    const std::string& name = models[j % 3];
    auto model = motor_models.find(name);
    if (model == motor_models.end()) c.fail("legs.models", "no [motor_model." + name + "] table");
    l.leg_models[j] = model->second;
    l.leg_model_names[j] = name;
    l.zero_position[j] = zero[j % 3];
  }
  auto pos = [&](const char* key, int fallback, int lo) {
    int v = int(c.get_int(key, fallback));
    if (v < lo) c.fail(key, "must be at least " + std::to_string(lo));
    return v;
  };
  l.lockstep_reply_timeout_ms = pos("exchange.lockstep_reply_timeout_ms", l.lockstep_reply_timeout_ms, 1);
  l.realtime_reply_timeout_us = pos("exchange.realtime_reply_timeout_us", l.realtime_reply_timeout_us, 50);
  l.missed_replies_fault = pos("exchange.missed_replies_fault", l.missed_replies_fault, 1);
  l.bringup_timeout_ms = pos("exchange.bringup_timeout_ms", l.bringup_timeout_ms, 1);
  l.bus_retry_ms = pos("exchange.bus_retry_ms", l.bus_retry_ms, 1);
  l.motor_command_timeout_ms = c.get_double("virtual_robot.motor_command_timeout_ms", l.motor_command_timeout_ms);
  if (!(l.motor_command_timeout_ms > 0)) c.fail("virtual_robot.motor_command_timeout_ms", "must be positive");
  l.lockstep_grace_ms = pos("virtual_robot.lockstep_grace_ms", l.lockstep_grace_ms, 1);
  l.idle_stream_ms = pos("virtual_robot.idle_stream_ms", l.idle_stream_ms, 1);
  l.status_period_steps = pos("virtual_robot.status_period_steps", l.status_period_steps, 1);
  c.reject_unknown_keys();
  return l;
}

std::string joint_device_name(const CanLayout& l, int joint) {
  if (joint < kNumLegJoints) {
    int b = leg_bus_of(joint);
    return std::string(kJointNames[joint]) + " (motor " + std::to_string(l.leg_motor_ids[joint % 3]) + " on " +
           kBusNames[b] + "/" + l.interfaces[b] + ")";
  }
  return std::string(kJointNames[joint]) + " (node " + std::to_string(joint - kFirstArmJoint + 1) + " on arm/" +
         l.interfaces[kArmBus] + ")";
}
std::string ft_device_name(const CanLayout& l) {
  return "wrist F/T (node 7 on arm/" + l.interfaces[kArmBus] + ")";
}
std::string imu_device_name(const CanLayout& l) {
  return "IMU (imu/" + l.interfaces[kImuBus] + ")";
}

}  // namespace qm::can
