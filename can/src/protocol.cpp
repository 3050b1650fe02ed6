#include "qm/can/protocol.hpp"

#include <cmath>
#include <cstdio>
#include <limits>

namespace qm::can {

std::string to_string(const Frame& f) {
  char buf[64];
  int n = std::snprintf(buf, sizeof buf, f.extended ? "%08X#" : "%03X#", unsigned(f.id));
  if (f.rtr) {
    n += std::snprintf(buf + n, sizeof buf - n, "R");
  } else {
    for (int i = 0; i < f.len && i < 8; ++i) n += std::snprintf(buf + n, sizeof buf - n, "%02X", f.data[i]);
  }
  return std::string(buf, n);
}

uint32_t float_to_uint(double x, double lo, double hi, int bits, bool* saturated) {
  const uint32_t top = (1u << bits) - 1;
  bool sat = false;
  uint32_t u;
  if (std::isnan(x)) {
    sat = true;
    u = top / 2;
  } else if (x <= lo) {
    sat = x < lo;
    u = 0;
  } else if (x >= hi) {
    sat = x > hi;
    u = top;
  } else {
    double r = std::round((x - lo) * top / (hi - lo));
    u = r <= 0 ? 0 : r >= top ? top : uint32_t(r);
  }
  if (saturated && sat) *saturated = true;
  return u;
}

double uint_to_float(uint32_t u, double lo, double hi, int bits) {
  const uint32_t top = (1u << bits) - 1;
  return lo + double(u & top) * (hi - lo) / top;
}

namespace {
template <typename Int>
Int to_int(double x, double scale, bool* saturated) {
  constexpr double mn = double(std::numeric_limits<Int>::min()), mx = double(std::numeric_limits<Int>::max());
  if (std::isnan(x)) {
    if (saturated) *saturated = true;
    return 0;
  }
  double r = std::round(x / scale);
  if (r < mn || r > mx) {
    if (saturated) *saturated = true;
    return r < mn ? Int(mn) : Int(mx);
  }
  return Int(r);
}
void put16(Frame& f, int at, int16_t v) {
  f.data[at] = uint8_t(uint16_t(v) & 0xFF);
  f.data[at + 1] = uint8_t(uint16_t(v) >> 8);
}
int16_t get16(const Frame& f, int at) {
  return int16_t(uint16_t(f.data[at] | (f.data[at + 1] << 8)));
}
void put32(Frame& f, int at, int32_t v) {
  for (int i = 0; i < 4; ++i) f.data[at + i] = uint8_t(uint32_t(v) >> (8 * i));
}
int32_t get32(const Frame& f, int at) {
  uint32_t u = 0;
  for (int i = 0; i < 4; ++i) u |= uint32_t(f.data[at + i]) << (8 * i);
  return int32_t(u);
}
Frame make(uint32_t id, uint8_t len) {
  Frame f;
  f.id = id;
  f.len = len;
  return f;
}
bool plain(const Frame& f, uint8_t len) {
  return !f.error && !f.rtr && !f.extended && f.len == len;
}
}  // namespace

int16_t to_int16(double x, double scale, bool* saturated) {
  return to_int<int16_t>(x, scale, saturated);
}
int32_t to_int32(double x, double scale, bool* saturated) {
  return to_int<int32_t>(x, scale, saturated);
}

// ---- leg motors ----------------------------------------------------------------------------
// Command: p[15:8] p[7:0] v[11:4] v[3:0]|kp[11:8] kp[7:0] kd[11:4] kd[3:0]|t[11:8] t[7:0]
Frame encode_motor_command(uint32_t motor_id, const MotorCommand& c, const MotorModel& m, uint8_t* saturated) {
  bool sp = false, sv = false, skp = false, skd = false, st = false;
  uint32_t p = float_to_uint(c.p, m.p.lo, m.p.hi, 16, &sp);
  uint32_t v = float_to_uint(c.v, m.v.lo, m.v.hi, 12, &sv);
  uint32_t kp = float_to_uint(c.kp, m.kp.lo, m.kp.hi, 12, &skp);
  uint32_t kd = float_to_uint(c.kd, m.kd.lo, m.kd.hi, 12, &skd);
  uint32_t t = float_to_uint(c.t, m.t.lo, m.t.hi, 12, &st);
  Frame f = make(motor_id, 8);
  f.data = {uint8_t(p >> 8),
            uint8_t(p),
            uint8_t(v >> 4),
            uint8_t(((v & 0xF) << 4) | (kp >> 8)),
            uint8_t(kp),
            uint8_t(kd >> 4),
            uint8_t(((kd & 0xF) << 4) | (t >> 8)),
            uint8_t(t)};
  // All-ones in bytes 0..6 with FC..FE last is a special frame: a command at the top of every
  // range would read as one, so its torque moves one LSB down (documented in CAN_PROTOCOL.md).
  bool ones = true;
  for (int i = 0; i < 7; ++i) ones = ones && f.data[i] == 0xFF;
  if (ones && f.data[7] >= 0xFC && f.data[7] <= 0xFE) f.data[7] = 0xFB;
  if (saturated) {
    *saturated = (sp ? kSatP : 0) | (sv ? kSatV : 0) | (skp ? kSatKp : 0) | (skd ? kSatKd : 0) | (st ? kSatT : 0);
  }
  return f;
}

std::optional<MotorCommand> decode_motor_command(const Frame& f, const MotorModel& m) {
  if (!plain(f, 8) || motor_special(f) != MotorSpecial::kNone) return std::nullopt;
  const auto& d = f.data;
  uint32_t p = (uint32_t(d[0]) << 8) | d[1];
  uint32_t v = (uint32_t(d[2]) << 4) | (d[3] >> 4);
  uint32_t kp = (uint32_t(d[3] & 0xF) << 8) | d[4];
  uint32_t kd = (uint32_t(d[5]) << 4) | (d[6] >> 4);
  uint32_t t = (uint32_t(d[6] & 0xF) << 8) | d[7];
  MotorCommand c;
  c.p = uint_to_float(p, m.p.lo, m.p.hi, 16);
  c.v = uint_to_float(v, m.v.lo, m.v.hi, 12);
  c.kp = uint_to_float(kp, m.kp.lo, m.kp.hi, 12);
  c.kd = uint_to_float(kd, m.kd.lo, m.kd.hi, 12);
  c.t = uint_to_float(t, m.t.lo, m.t.hi, 12);
  return c;
}

Frame encode_motor_special(uint32_t motor_id, MotorSpecial s) {
  Frame f = make(motor_id, 8);
  f.data = {0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, uint8_t(s)};
  return f;
}

MotorSpecial motor_special(const Frame& f) {
  if (!plain(f, 8)) return MotorSpecial::kNone;
  for (int i = 0; i < 7; ++i) {
    if (f.data[i] != 0xFF) return MotorSpecial::kNone;
  }
  switch (f.data[7]) {
    case 0xFC: return MotorSpecial::kEnterMotorMode;
    case 0xFD: return MotorSpecial::kExitMotorMode;
    case 0xFE: return MotorSpecial::kZero;
    default: return MotorSpecial::kNone;
  }
}

// Reply: id p[15:8] p[7:0] v[11:4] v[3:0]|t[11:8] t[7:0]
Frame encode_motor_reply(uint32_t reply_id, const MotorReply& r, const MotorModel& m) {
  uint32_t p = float_to_uint(r.p, m.p.lo, m.p.hi, 16);
  uint32_t v = float_to_uint(r.v, m.v.lo, m.v.hi, 12);
  uint32_t t = float_to_uint(r.t, m.t.lo, m.t.hi, 12);
  Frame f = make(reply_id, 6);
  f.data = {
      r.motor_id, uint8_t(p >> 8), uint8_t(p), uint8_t(v >> 4), uint8_t(((v & 0xF) << 4) | (t >> 8)), uint8_t(t), 0, 0};
  return f;
}

std::optional<MotorReply> decode_motor_reply(const Frame& f, const MotorModel& m) {
  if (!plain(f, 6)) return std::nullopt;
  const auto& d = f.data;
  MotorReply r;
  r.motor_id = d[0];
  r.p = uint_to_float((uint32_t(d[1]) << 8) | d[2], m.p.lo, m.p.hi, 16);
  r.v = uint_to_float((uint32_t(d[3]) << 4) | (d[4] >> 4), m.v.lo, m.v.hi, 12);
  r.t = uint_to_float((uint32_t(d[4] & 0xF) << 8) | d[5], m.t.lo, m.t.hi, 12);
  return r;
}

// ---- arm bus -------------------------------------------------------------------------------
Frame encode_arm_control(const ArmControlFrame& c) {
  Frame f = make(kArmControlId, 2);
  f.data[0] = uint8_t(c.command);
  f.data[1] = c.node;
  return f;
}

std::optional<ArmControlFrame> decode_arm_control(const Frame& f) {
  if (f.id != kArmControlId || !plain(f, 2)) return std::nullopt;
  if (f.data[0] < 1 || f.data[0] > 3 || f.data[1] > kFtNode) return std::nullopt;
  return ArmControlFrame{ArmControl(f.data[0]), f.data[1]};
}

Frame encode_arm_torque(const ArmTorqueCommand& c, bool* saturated) {
  Frame f = make(kArmTorqueBase + c.node, 4);
  put16(f, 0, to_int16(c.torque, kArmTorqueScale, saturated));
  f.data[2] = c.counter;
  f.data[3] = c.drive ? 1 : 0;
  return f;
}

std::optional<ArmTorqueCommand> decode_arm_torque(const Frame& f) {
  if (f.id <= kArmTorqueBase || f.id > kArmTorqueBase + kArmNodes || !plain(f, 4)) return std::nullopt;
  if (f.data[3] > 1) return std::nullopt;
  ArmTorqueCommand c;
  c.node = uint8_t(f.id - kArmTorqueBase);
  c.torque = get16(f, 0) * kArmTorqueScale;
  c.counter = f.data[2];
  c.drive = f.data[3] == 1;
  return c;
}

Frame encode_arm_feedback(const ArmFeedback& fb) {
  Frame f = make(kArmFeedbackBase + fb.node, 8);
  put32(f, 0, to_int32(fb.position, kArmPositionScale));
  put16(f, 4, to_int16(fb.velocity, kArmVelocityScale));
  put16(f, 6, to_int16(fb.torque, kArmTorqueScale));
  return f;
}

std::optional<ArmFeedback> decode_arm_feedback(const Frame& f) {
  if (f.id <= kArmFeedbackBase || f.id > kArmFeedbackBase + kArmNodes || !plain(f, 8)) return std::nullopt;
  ArmFeedback fb;
  fb.node = uint8_t(f.id - kArmFeedbackBase);
  fb.position = get32(f, 0) * kArmPositionScale;
  fb.velocity = get16(f, 4) * kArmVelocityScale;
  fb.torque = get16(f, 6) * kArmTorqueScale;
  return fb;
}

namespace {
Frame encode_ft(uint32_t id, double scale, const FtHalf& h) {
  Frame f = make(id, 8);
  bool sat = false;
  for (int i = 0; i < 3; ++i) put16(f, 2 * i, to_int16(h.xyz[i], scale, &sat));
  f.data[6] = h.counter;
  f.data[7] = uint8_t(h.status | (sat ? kFtSaturated : 0));
  return f;
}
}  // namespace

Frame encode_ft_force(const FtHalf& h) {
  return encode_ft(kFtForceId, kFtForceScale, h);
}
Frame encode_ft_torque(const FtHalf& h) {
  return encode_ft(kFtTorqueId, kFtTorqueScale, h);
}

std::optional<FtHalf> decode_ft(const Frame& f) {
  if ((f.id != kFtForceId && f.id != kFtTorqueId) || !plain(f, 8)) return std::nullopt;
  double scale = f.id == kFtForceId ? kFtForceScale : kFtTorqueScale;
  FtHalf h;
  for (int i = 0; i < 3; ++i) h.xyz[i] = get16(f, 2 * i) * scale;
  h.counter = f.data[6];
  h.status = f.data[7];
  return h;
}

Frame encode_status(const NodeStatus& s) {
  Frame f = make(kStatusBase + s.node, 4);
  f.data[0] = uint8_t(s.state);
  f.data[1] = s.faults;
  f.data[2] = uint8_t(s.temperature_c);
  f.data[3] = s.counter;
  return f;
}

std::optional<NodeStatus> decode_status(const Frame& f) {
  if (f.id <= kStatusBase || f.id > kStatusBase + kFtNode || !plain(f, 4)) return std::nullopt;
  if (f.data[0] > uint8_t(NodeState::kFault)) return std::nullopt;
  NodeStatus s;
  s.node = uint8_t(f.id - kStatusBase);
  s.state = NodeState(f.data[0]);
  s.faults = f.data[1];
  s.temperature_c = int8_t(f.data[2]);
  s.counter = f.data[3];
  return s;
}

// ---- IMU -------------------------------------------------------------------------------------
Frame encode_imu_quat(const ImuQuat& q) {
  Frame f = make(kImuQuatId, 8);
  for (int i = 0; i < 4; ++i) put16(f, 2 * i, to_int16(q.wxyz[i], kImuQuatScale));
  return f;
}

std::optional<ImuQuat> decode_imu_quat(const Frame& f) {
  if (f.id != kImuQuatId || !plain(f, 8)) return std::nullopt;
  ImuQuat q;
  double n = 0;
  for (int i = 0; i < 4; ++i) {
    q.wxyz[i] = get16(f, 2 * i) * kImuQuatScale;
    n += q.wxyz[i] * q.wxyz[i];
  }
  if (n < 0.5) return std::nullopt;  // not a unit quaternion: a corrupt frame
  n = std::sqrt(n);
  for (double& c : q.wxyz) c /= n;
  return q;
}

namespace {
Frame encode_vec(uint32_t id, double scale, const ImuVector& v) {
  Frame f = make(id, 8);
  bool sat = false;
  for (int i = 0; i < 3; ++i) put16(f, 2 * i, to_int16(v.xyz[i], scale, &sat));
  f.data[6] = v.counter;
  f.data[7] = uint8_t(v.status | (sat ? 1 : 0));
  return f;
}
}  // namespace

Frame encode_imu_gyro(const ImuVector& v) {
  return encode_vec(kImuGyroId, kImuGyroScale, v);
}
Frame encode_imu_acc(const ImuVector& v) {
  return encode_vec(kImuAccId, kImuAccScale, v);
}

std::optional<ImuVector> decode_imu_vector(const Frame& f) {
  if ((f.id != kImuGyroId && f.id != kImuAccId) || !plain(f, 8)) return std::nullopt;
  double scale = f.id == kImuGyroId ? kImuGyroScale : kImuAccScale;
  ImuVector v;
  for (int i = 0; i < 3; ++i) v.xyz[i] = get16(f, 2 * i) * scale;
  v.counter = f.data[6];
  v.status = f.data[7];
  return v;
}

}  // namespace qm::can
