// The wire codecs: round trips within the stated quantization error, saturation (never wrap),
// refusal of malformed frames.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "qm/can/protocol.hpp"

using namespace qm::can;

namespace {
MotorModel hip() {
  MotorModel m;
  m.p = {-12.5, 12.5};
  m.v = {-30, 30};
  m.kp = {0, 1000};
  m.kd = {0, 50};
  m.t = {-35.278, 35.278};
  return m;
}
}  // namespace

TEST(CanFixedPoint, QuantizationErrorIsHalfAStep) {
  // 16 bits over 25 rad: step 3.815e-4 rad, error at most 1.907e-4 rad.
  EXPECT_NEAR(quantization_error(-12.5, 12.5, 16), 25.0 / 65535 / 2, 1e-12);
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-12.5, 12.5);
  for (int i = 0; i < 10000; ++i) {
    double x = u(rng);
    double y = uint_to_float(float_to_uint(x, -12.5, 12.5, 16), -12.5, 12.5, 16);
    ASSERT_LE(std::abs(x - y), quantization_error(-12.5, 12.5, 16) + 1e-12);
  }
}

TEST(CanFixedPoint, SaturatesNeverWraps) {
  bool sat = false;
  EXPECT_EQ(float_to_uint(1e9, -1, 1, 12, &sat), 4095u);
  EXPECT_TRUE(sat);
  sat = false;
  EXPECT_EQ(float_to_uint(-1e9, -1, 1, 12, &sat), 0u);
  EXPECT_TRUE(sat);
  sat = false;
  EXPECT_EQ(float_to_uint(1.0, -1, 1, 12, &sat), 4095u);
  EXPECT_FALSE(sat) << "the end of the range is inside it";
  sat = false;
  EXPECT_EQ(float_to_uint(std::nan(""), -1, 1, 12, &sat), 2047u);
  EXPECT_TRUE(sat);
  sat = false;
  EXPECT_EQ(to_int16(400.0, 0.01, &sat), 32767);
  EXPECT_TRUE(sat);
  EXPECT_EQ(to_int16(-400.0, 0.01), -32768);
}

TEST(LegMotorCodec, CommandRoundTripWithinQuantization) {
  MotorModel m = hip();
  std::mt19937 rng(2);
  auto in = [&](Range r) { return std::uniform_real_distribution<double>(r.lo, r.hi)(rng); };
  for (int i = 0; i < 5000; ++i) {
    MotorCommand c{in(m.p), in(m.v), in(m.kp), in(m.kd), in(m.t)};
    uint8_t sat = 0xFF;
    Frame f = encode_motor_command(2, c, m, &sat);
    ASSERT_EQ(f.id, 2u);
    ASSERT_EQ(f.len, 8);
    ASSERT_EQ(sat, 0);
    auto d = decode_motor_command(f, m);
    ASSERT_TRUE(d);
    EXPECT_LE(std::abs(d->p - c.p), quantization_error(m.p.lo, m.p.hi, 16) + 1e-12);
    EXPECT_LE(std::abs(d->v - c.v), quantization_error(m.v.lo, m.v.hi, 12) + 1e-12);
    EXPECT_LE(std::abs(d->kp - c.kp), quantization_error(m.kp.lo, m.kp.hi, 12) + 1e-12);
    EXPECT_LE(std::abs(d->kd - c.kd), quantization_error(m.kd.lo, m.kd.hi, 12) + 1e-12);
    EXPECT_LE(std::abs(d->t - c.t), quantization_error(m.t.lo, m.t.hi, 12) + 1e-12);
  }
}

TEST(LegMotorCodec, KnownBitLayout) {
  MotorModel m;
  m.p = {0, 65535};
  m.v = {0, 4095};
  m.kp = {0, 4095};
  m.kd = {0, 4095};
  m.t = {0, 4095};
  Frame f = encode_motor_command(1, {0x1234, 0xABC, 0xDEF, 0x123, 0x456}, m);
  std::array<uint8_t, 8> want = {0x12, 0x34, 0xAB, 0xCD, 0xEF, 0x12, 0x34, 0x56};
  EXPECT_EQ(f.data, want);
  Frame r = encode_motor_reply(0, {3, 0x1234, 0xABC, 0x456}, m);
  EXPECT_EQ(r.len, 6);
  std::array<uint8_t, 8> want_r = {0x03, 0x12, 0x34, 0xAB, 0xC4, 0x56, 0, 0};
  EXPECT_EQ(r.data, want_r);
}

TEST(LegMotorCodec, OutOfRangeCommandSaturatesPerField) {
  MotorModel m = hip();
  uint8_t sat = 0;
  Frame f = encode_motor_command(1, {100.0, -100.0, 5000.0, 10.0, -1000.0}, m, &sat);
  EXPECT_EQ(sat, kSatP | kSatV | kSatKp | kSatT);
  auto d = decode_motor_command(f, m);
  ASSERT_TRUE(d);
  EXPECT_DOUBLE_EQ(d->p, 12.5);
  EXPECT_DOUBLE_EQ(d->v, -30);
  EXPECT_DOUBLE_EQ(d->kp, 1000);
  EXPECT_DOUBLE_EQ(d->t, -35.278);  // the end of the range, not a wrapped positive torque
  EXPECT_NEAR(d->kd, 10.0, quantization_error(0, 50, 12));
}

TEST(LegMotorCodec, SpecialFramesAndNoAccidentalOnes) {
  EXPECT_EQ(motor_special(encode_motor_special(1, MotorSpecial::kEnterMotorMode)), MotorSpecial::kEnterMotorMode);
  EXPECT_EQ(motor_special(encode_motor_special(1, MotorSpecial::kExitMotorMode)), MotorSpecial::kExitMotorMode);
  EXPECT_EQ(motor_special(encode_motor_special(1, MotorSpecial::kZero)), MotorSpecial::kZero);
  EXPECT_FALSE(decode_motor_command(encode_motor_special(1, MotorSpecial::kZero), hip()));
  // A command at the top of every range (torque a hair below its top) must not read as a special frame.
  MotorModel m = hip();
  for (double t : {m.t.hi, m.t.hi - 2 * (m.t.hi - m.t.lo) / 4095, m.t.hi - 3 * (m.t.hi - m.t.lo) / 4095}) {
    Frame f = encode_motor_command(1, {m.p.hi, m.v.hi, m.kp.hi, m.kd.hi, t}, m);
    EXPECT_EQ(motor_special(f), MotorSpecial::kNone);
    ASSERT_TRUE(decode_motor_command(f, m));
  }
}

TEST(LegMotorCodec, ReplyRoundTripAndLengthCheck) {
  MotorModel m = hip();
  MotorReply r{3, 0.8123, -4.2, 12.34};
  Frame f = encode_motor_reply(0, r, m);
  auto d = decode_motor_reply(f, m);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->motor_id, 3);
  EXPECT_NEAR(d->p, r.p, quantization_error(m.p.lo, m.p.hi, 16));
  EXPECT_NEAR(d->v, r.v, quantization_error(m.v.lo, m.v.hi, 12));
  EXPECT_NEAR(d->t, r.t, quantization_error(m.t.lo, m.t.hi, 12));
  f.len = 5;
  EXPECT_FALSE(decode_motor_reply(f, m));
  f.len = 8;
  EXPECT_FALSE(decode_motor_reply(f, m));
}

TEST(ArmCodec, TorqueFeedbackControlStatusRoundTrips) {
  bool sat = false;
  Frame t = encode_arm_torque({4, -12.345, 77, true}, &sat);
  EXPECT_FALSE(sat);
  EXPECT_EQ(t.id, kArmTorqueBase + 4);
  auto td = decode_arm_torque(t);
  ASSERT_TRUE(td);
  EXPECT_EQ(td->node, 4);
  EXPECT_NEAR(td->torque, -12.345, kArmTorqueScale / 2);
  EXPECT_EQ(td->counter, 77);
  EXPECT_TRUE(td->drive);
  Frame big = encode_arm_torque({1, 1e6, 0, true}, &sat);
  EXPECT_TRUE(sat);
  EXPECT_NEAR(decode_arm_torque(big)->torque, 327.67, 1e-9);

  Frame fb = encode_arm_feedback({6, 5.4321, -0.4567, 3.21});
  auto fd = decode_arm_feedback(fb);
  ASSERT_TRUE(fd);
  EXPECT_EQ(fd->node, 6);
  EXPECT_NEAR(fd->position, 5.4321, kArmPositionScale / 2);
  EXPECT_NEAR(fd->velocity, -0.4567, kArmVelocityScale / 2);
  EXPECT_NEAR(fd->torque, 3.21, kArmTorqueScale / 2);
  fb.id = kArmFeedbackBase + 7;  // no actuator 7
  EXPECT_FALSE(decode_arm_feedback(fb));

  auto c = decode_arm_control(encode_arm_control({ArmControl::kClearFaults, 3}));
  ASSERT_TRUE(c);
  EXPECT_EQ(c->command, ArmControl::kClearFaults);
  EXPECT_EQ(c->node, 3);

  auto s = decode_status(encode_status({7, NodeState::kFault, kFaultSensor, 41, 9}));
  ASSERT_TRUE(s);
  EXPECT_EQ(s->node, 7);
  EXPECT_EQ(s->state, NodeState::kFault);
  EXPECT_EQ(s->faults, kFaultSensor);
  EXPECT_EQ(s->temperature_c, 41);
}

TEST(ArmCodec, WrenchFramesRoundTripAndFlagSaturation) {
  FtHalf f{{12.3, -45.6, 78.9}, 200, 0};
  auto d = decode_ft(encode_ft_force(f));
  ASSERT_TRUE(d);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(d->xyz[i], f.xyz[i], kFtForceScale / 2);
  EXPECT_EQ(d->counter, 200);
  EXPECT_EQ(d->status, 0);
  FtHalf t{{1.234, -40.0, 0.0}, 5, 0};
  auto dt = decode_ft(encode_ft_torque(t));
  ASSERT_TRUE(dt);
  EXPECT_NEAR(dt->xyz[0], 1.234, kFtTorqueScale / 2);
  EXPECT_NEAR(dt->xyz[1], -32.768, 1e-9);  // saturated at the end of int16
  EXPECT_EQ(dt->status & kFtSaturated, kFtSaturated);
}

TEST(ImuCodec, RoundTrips) {
  ImuQuat q{{0.9238795, 0.0, 0.3826834, 0.0}};
  auto qd = decode_imu_quat(encode_imu_quat(q));
  ASSERT_TRUE(qd);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(qd->wxyz[i], q.wxyz[i], 2 * kImuQuatScale);
  ImuVector a{{0.01, -0.2, 9.81}, 17, 0};
  auto ad = decode_imu_vector(encode_imu_acc(a));
  ASSERT_TRUE(ad);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(ad->xyz[i], a.xyz[i], kImuAccScale / 2);
  EXPECT_EQ(ad->counter, 17);
  Frame zero = encode_imu_quat(ImuQuat{{0, 0, 0, 0}});
  EXPECT_FALSE(decode_imu_quat(zero)) << "an all-zero quaternion is a corrupt frame";
}
