// Fuzz target: every CAN frame decoder of can/ (qm/can/protocol.hpp), on any frame a bus can
// deliver and on some it cannot (a length beyond 8, error and remote frames).
// Properties: a decoder returns nothing or finite values inside the fields' ranges; what it
// returns encodes again into a frame that decodes to the same values (to the field's
// quantization); a frame longer than 8 bytes never decodes.
//
// Input: 4 bytes id (big-endian), 1 byte length, 1 byte flags (bit 0 extended, 1 remote,
// 2 error), then up to 8 data bytes (missing ones are 0).
#include <cmath>
#include <cstring>
#include <optional>

#include "fuzz_target.hpp"
#include "qm/can/protocol.hpp"

using namespace qm::can;

namespace {

const MotorModel kMotor{};

std::string frame_bytes(const Frame& f) {
  std::string s(14, '\0');
  for (int i = 0; i < 4; ++i) s[i] = char(f.id >> (8 * (3 - i)));
  s[4] = char(f.len);
  s[5] = char((f.extended ? 1 : 0) | (f.rtr ? 2 : 0) | (f.error ? 4 : 0));
  std::memcpy(&s[6], f.data.data(), 8);
  return s;
}

void check_in(double x, const Range& r, const char* what) {
  if (!std::isfinite(x) || x < r.lo - 1e-9 || x > r.hi + 1e-9) {
    qm::fuzz::fuzz_fail(std::string(what) + " = " + std::to_string(x) + " outside its range");
  }
}
void check_finite(double x, const char* what) {
  if (!std::isfinite(x)) qm::fuzz::fuzz_fail(std::string(what) + " is not finite");
}
void check_near(double a, double b, double tol, const char* what) {
  if (!(std::abs(a - b) <= tol)) {
    qm::fuzz::fuzz_fail(std::string(what) + ": " + std::to_string(a) + " decodes again as " + std::to_string(b));
  }
}
double q(const Range& r, int bits) {
  return quantization_error(r.lo, r.hi, bits) * 2 + 1e-12;
}

void motor_frames(const Frame& f) {
  if (const auto c = decode_motor_command(f, kMotor)) {
    check_in(c->p, kMotor.p, "command p");
    check_in(c->v, kMotor.v, "command v");
    check_in(c->kp, kMotor.kp, "command kp");
    check_in(c->kd, kMotor.kd, "command kd");
    check_in(c->t, kMotor.t, "command t");
    const auto again = decode_motor_command(encode_motor_command(f.id, *c, kMotor), kMotor);
    if (!again) qm::fuzz::fuzz_fail("a decoded motor command does not decode after encoding");
    check_near(c->p, again->p, q(kMotor.p, 16), "command p");
    check_near(c->v, again->v, q(kMotor.v, 12), "command v");
    check_near(c->kp, again->kp, q(kMotor.kp, 12), "command kp");
    check_near(c->kd, again->kd, q(kMotor.kd, 12), "command kd");
    check_near(c->t, again->t, q(kMotor.t, 12), "command t");
  }
  if (const auto r = decode_motor_reply(f, kMotor)) {
    check_in(r->p, kMotor.p, "reply p");
    check_in(r->v, kMotor.v, "reply v");
    check_in(r->t, kMotor.t, "reply t");
    const auto again = decode_motor_reply(encode_motor_reply(f.id, *r, kMotor), kMotor);
    if (!again || again->motor_id != r->motor_id) qm::fuzz::fuzz_fail("a decoded motor reply does not round-trip");
    check_near(r->p, again->p, q(kMotor.p, 16), "reply p");
    check_near(r->v, again->v, q(kMotor.v, 12), "reply v");
    check_near(r->t, again->t, q(kMotor.t, 12), "reply t");
  }
  const MotorSpecial s = motor_special(f);
  if (s != MotorSpecial::kNone && motor_special(encode_motor_special(f.id, s)) != s) {
    qm::fuzz::fuzz_fail("a motor special frame does not round-trip");
  }
}

void arm_frames(const Frame& f) {
  if (const auto c = decode_arm_control(f)) {
    const auto again = decode_arm_control(encode_arm_control(*c));
    if (!again || again->command != c->command || again->node != c->node) {
      qm::fuzz::fuzz_fail("an arm control frame does not round-trip");
    }
  }
  if (const auto t = decode_arm_torque(f)) {
    check_finite(t->torque, "arm torque");
    const auto again = decode_arm_torque(encode_arm_torque(*t));
    if (!again || again->node != t->node || again->counter != t->counter || again->drive != t->drive) {
      qm::fuzz::fuzz_fail("an arm torque frame does not round-trip");
    }
    check_near(t->torque, again->torque, kArmTorqueScale, "arm torque");
  }
  if (const auto fb = decode_arm_feedback(f)) {
    check_finite(fb->position, "arm position");
    check_finite(fb->velocity, "arm velocity");
    check_finite(fb->torque, "arm feedback torque");
    const auto again = decode_arm_feedback(encode_arm_feedback(*fb));
    if (!again || again->node != fb->node) qm::fuzz::fuzz_fail("an arm feedback frame does not round-trip");
    check_near(fb->position, again->position, kArmPositionScale, "arm position");
    check_near(fb->velocity, again->velocity, kArmVelocityScale, "arm velocity");
    check_near(fb->torque, again->torque, kArmTorqueScale, "arm feedback torque");
  }
  if (const auto h = decode_ft(f)) {
    for (double x : h->xyz) check_finite(x, "F/T value");
    const auto again = decode_ft(f.id == kFtForceId ? encode_ft_force(*h) : encode_ft_torque(*h));
    if (!again || again->counter != h->counter || again->status != h->status) {
      qm::fuzz::fuzz_fail("an F/T frame does not round-trip");
    }
    for (int i = 0; i < 3; ++i) check_near(h->xyz[i], again->xyz[i], kFtForceScale, "F/T value");
  }
  if (const auto st = decode_status(f)) {
    const auto again = decode_status(encode_status(*st));
    if (!again || again->node != st->node || again->state != st->state || again->faults != st->faults ||
        again->counter != st->counter || again->temperature_c != st->temperature_c) {
      qm::fuzz::fuzz_fail("a status frame does not round-trip");
    }
  }
}

void imu_frames(const Frame& f) {
  if (const auto qt = decode_imu_quat(f)) {
    for (double x : qt->wxyz) check_finite(x, "IMU quaternion");
    const auto again = decode_imu_quat(encode_imu_quat(*qt));
    if (!again) qm::fuzz::fuzz_fail("an IMU quaternion frame does not round-trip");
    for (int i = 0; i < 4; ++i) check_near(qt->wxyz[i], again->wxyz[i], kImuQuatScale, "IMU quaternion");
  }
  if (const auto v = decode_imu_vector(f)) {
    for (double x : v->xyz) check_finite(x, "IMU vector");
    const auto again = decode_imu_vector(f.id == kImuGyroId ? encode_imu_gyro(*v) : encode_imu_acc(*v));
    if (!again || again->counter != v->counter || again->status != v->status) {
      qm::fuzz::fuzz_fail("an IMU vector frame does not round-trip");
    }
    for (int i = 0; i < 3; ++i) check_near(v->xyz[i], again->xyz[i], kImuAccScale, "IMU vector");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  Frame f;
  for (std::size_t i = 0; i < 4 && i < size; ++i) f.id = (f.id << 8) | data[i];
  f.len = size > 4 ? data[4] : 0;
  const uint8_t flags = size > 5 ? data[5] : 0;
  f.extended = flags & 1;
  f.rtr = flags & 2;
  f.error = flags & 4;
  for (std::size_t i = 0; i < 8 && 6 + i < size; ++i) f.data[i] = data[6 + i];
  if (f.len > 8) {
    // No bus delivers this; a decoder must not read past the 8 data bytes to make sense of it.
    Frame probe = f;
    if (decode_motor_command(probe, kMotor) || decode_motor_reply(probe, kMotor) || decode_arm_torque(probe) ||
        decode_arm_feedback(probe) || decode_arm_control(probe) || decode_ft(probe) || decode_status(probe) ||
        decode_imu_quat(probe) || decode_imu_vector(probe) || motor_special(probe) != MotorSpecial::kNone) {
      qm::fuzz::fuzz_fail("a frame of length " + std::to_string(f.len) + " decoded");
    }
    return 0;
  }
  motor_frames(f);
  arm_frames(f);
  imu_frames(f);
  return 0;
}

std::vector<std::string> qm::fuzz::seeds() {
  MotorCommand c;
  c.p = 0.8;
  c.v = -1.5;
  c.kp = 60;
  c.kd = 2;
  c.t = 7.5;
  MotorReply r;
  r.motor_id = 2;
  r.p = -1.6;
  r.v = 0.3;
  r.t = -12;
  ArmTorqueCommand at;
  at.node = 3;
  at.torque = -4.2;
  at.counter = 17;
  ArmFeedback fb;
  fb.node = 5;
  fb.position = 2.9;
  fb.velocity = -0.7;
  fb.torque = 1.1;
  FtHalf h;
  h.xyz[0] = 12.5;
  h.xyz[1] = -3;
  h.xyz[2] = 40;
  h.counter = 9;
  NodeStatus st;
  st.node = 4;
  st.state = NodeState::kOperational;
  ImuQuat iq;
  iq.wxyz[0] = 0.99;
  iq.wxyz[3] = 0.1;
  ImuVector iv;
  iv.xyz[2] = 9.81;
  return {frame_bytes(encode_motor_command(1, c, kMotor)),
          frame_bytes(encode_motor_reply(0, r, kMotor)),
          frame_bytes(encode_motor_special(3, MotorSpecial::kEnterMotorMode)),
          frame_bytes(encode_arm_control({ArmControl::kEnable, 0})),
          frame_bytes(encode_arm_torque(at)),
          frame_bytes(encode_arm_feedback(fb)),
          frame_bytes(encode_ft_force(h)),
          frame_bytes(encode_ft_torque(h)),
          frame_bytes(encode_status(st)),
          frame_bytes(encode_imu_quat(iq)),
          frame_bytes(encode_imu_gyro(iv)),
          frame_bytes(encode_imu_acc(iv))};
}
