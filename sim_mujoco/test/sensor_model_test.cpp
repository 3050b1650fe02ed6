// The simulated sensors' corruption (qm/sim/sensor_model.hpp): exact when ideal, each figure doing
// what it says (statistics over many ticks with a fixed seed), reproducible, and the profile
// file's errors named.
#include "qm/sim/sensor_model.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <vector>
#include <gtest/gtest.h>

#include "qm/sim/sim_backend.hpp"

namespace qm::sim {
namespace {

const std::string kSource = QM_SOURCE_DIR;
constexpr double kT = 0.001;

SensorSample still_sample() {
  SensorSample s;
  s.imu_linear_acceleration = {0, 0, 9.81};
  for (int i = 0; i < kNumJoints; ++i) s.q[i] = 0.1 * i + 0.01234;
  s.wrist_force = {1, 2, 3};
  return s;
}

struct Stats {
  double mean = 0, sigma = 0;
};
Stats stats(const std::vector<double>& v) {
  Stats s;
  s.mean = std::accumulate(v.begin(), v.end(), 0.0) / double(v.size());
  for (double x : v) s.sigma += (x - s.mean) * (x - s.mean);
  s.sigma = std::sqrt(s.sigma / double(v.size() - 1));
  return s;
}

TEST(SensorModel, TheIdealProfileChangesNothing) {
  SensorProfile p;
  EXPECT_TRUE(p.ideal());
  SensorModel m(p, kT);
  for (int k = 0; k < 10; ++k) {
    SensorSample s = still_sample();
    s.time = k * kT;
    const SensorSample before = s;
    m.apply(s);
    EXPECT_EQ(s.q, before.q);
    EXPECT_EQ(s.imu_orientation_wxyz, before.imu_orientation_wxyz);
    EXPECT_EQ(s.imu_linear_acceleration, before.imu_linear_acceleration);
    EXPECT_EQ(s.wrist_force, before.wrist_force);
  }
}

TEST(SensorModel, WhiteNoiseHasTheSigmaOfItsDensityAtTheTickRate) {
  SensorProfile p;
  p.gyro_noise_density = 2.4e-4;  // rad/s/sqrt(Hz)
  SensorModel m(p, kT);
  std::vector<double> w;
  for (int k = 0; k < 20000; ++k) {
    SensorSample s = still_sample();
    m.apply(s);
    w.push_back(s.imu_angular_velocity[0]);
  }
  const Stats st = stats(w);
  const double expected = 2.4e-4 * std::sqrt(1.0 / (2.0 * kT));  // bandwidth: the Nyquist frequency
  EXPECT_NEAR(st.sigma, expected, 0.03 * expected);
  EXPECT_NEAR(st.mean, 0.0, 4.0 * expected / std::sqrt(20000.0));
}

TEST(SensorModel, BiasesAreConstantWithinARunAndRedrawnFromTheSeed) {
  SensorProfile p;
  p.accel_bias_sigma = 0.1;
  p.torque_offset_sigma.fill(0.2);
  SensorModel m(p, kT);
  SensorSample a = still_sample(), b = still_sample();
  m.apply(a);
  m.apply(b);
  EXPECT_NE(a.imu_linear_acceleration[0], 0.0);
  EXPECT_EQ(a.imu_linear_acceleration, b.imu_linear_acceleration);  // no white noise: only the bias
  EXPECT_EQ(a.tau, b.tau);
  m.reset();
  SensorSample c = still_sample();
  m.apply(c);
  EXPECT_EQ(a.imu_linear_acceleration, c.imu_linear_acceleration);  // same seed, same draw
  p.seed = 2;
  SensorModel other(p, kT);
  SensorSample d = still_sample();
  other.apply(d);
  EXPECT_NE(a.imu_linear_acceleration, d.imu_linear_acceleration);
}

TEST(SensorModel, EncodersAreQuantised) {
  SensorProfile p;
  p.encoder_resolution.fill(1e-3);
  SensorModel m(p, kT);
  SensorSample s = still_sample();
  const SensorSample before = s;
  m.apply(s);
  for (int i = 0; i < kNumJoints; ++i) {
    EXPECT_NEAR(s.q[i], before.q[i], 0.5e-3 + 1e-12);
    EXPECT_NEAR(std::remainder(s.q[i], 1e-3), 0.0, 1e-12) << kJointNames[i];
  }
}

TEST(SensorModel, TheHeadingDriftsAndTheTiltLevelsOnTheAccelerometer) {
  SensorProfile p;
  p.yaw_drift_sigma = 0.01;  // rad/s
  p.attitude_time_constant = 0.5;
  SensorModel m(p, kT);
  double yaw_at_10s = 0, yaw_at_20s = 0;
  auto roll_pitch = [](const SensorSample& s) {
    const auto& q = s.imu_orientation_wxyz;
    return std::array<double, 2>{std::atan2(2 * (q[0] * q[1] + q[2] * q[3]), 1 - 2 * (q[1] * q[1] + q[2] * q[2])),
                                 std::asin(std::clamp(2 * (q[0] * q[2] - q[3] * q[1]), -1.0, 1.0))};
  };
  std::array<double, 2> at_rest{}, pulled{};
  for (int k = 0; k <= 20000; ++k) {
    SensorSample s = still_sample();
    s.time = k * kT;
    // From 15 s on the trunk accelerates forward at 0.5 m/s^2 (the reading leans forward).
    if (k >= 15000) s.imu_linear_acceleration[0] += 0.5;
    m.apply(s);
    const auto& q = s.imu_orientation_wxyz;
    const double yaw = std::atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] * q[2] + q[3] * q[3]));
    if (k == 10000) yaw_at_10s = yaw;
    if (k == 14999) at_rest = roll_pitch(s);
    if (k == 20000) yaw_at_20s = yaw, pulled = roll_pitch(s);
  }
  EXPECT_NE(yaw_at_10s, 0.0);
  EXPECT_NEAR(yaw_at_20s, 2.0 * yaw_at_10s, 0.05 * std::abs(yaw_at_10s) + 1e-3);  // a constant rate
  // An exact accelerometer at rest: the filter reports the true tilt.
  EXPECT_NEAR(at_rest[0], 0.0, 1e-9);
  EXPECT_NEAR(at_rest[1], 0.0, 1e-9);
  // After 5 s = 10 time constants of a forward acceleration the filter takes the leaning reading
  // for the vertical: its tilt is off by a / g (about the world's y axis; the heading has turned
  // 0.2 rad by then, so the Euler angles share it).
  EXPECT_NEAR(std::hypot(pulled[0], pulled[1]), 0.5 / 9.81, 0.002);
  EXPECT_GT(std::abs(pulled[1]), 4 * std::abs(pulled[0]));
}

TEST(SensorModel, AtRestTheTiltErrorIsTheAccelerometerOffsetOverG) {
  SensorProfile p;
  p.accel_bias_sigma = 0.1;
  p.attitude_time_constant = 10.0;
  SensorModel m(p, kT);
  SensorSample s;
  for (int k = 0; k < 100; ++k) {
    s = still_sample();
    s.time = k * kT;
    m.apply(s);
  }
  // The reported orientation turns the biased reading vertical: R_reported f = (0, 0, |f|).
  const auto& q = s.imu_orientation_wxyz;
  const auto& f = s.imu_linear_acceleration;
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  const double fx = (1 - 2 * (y * y + z * z)) * f[0] + 2 * (x * y - w * z) * f[1] + 2 * (x * z + w * y) * f[2];
  const double fy = 2 * (x * y + w * z) * f[0] + (1 - 2 * (x * x + z * z)) * f[1] + 2 * (y * z - w * x) * f[2];
  EXPECT_NEAR(fx, 0.0, 1e-6);
  EXPECT_NEAR(fy, 0.0, 1e-6);
  EXPECT_GT(std::hypot(f[0], f[1]), 1e-3);  // the offset was drawn: the test is not vacuous
}

TEST(SensorModel, ADelayedSampleIsTheOneOfDelayTicksBeforeWithTodaysTime) {
  SensorProfile p;
  p.delay_ticks = 2;
  SensorModel m(p, kT);
  std::vector<double> out;
  for (int k = 0; k < 6; ++k) {
    SensorSample s = still_sample();
    s.time = k * kT;
    s.q[0] = k;
    m.apply(s);
    EXPECT_DOUBLE_EQ(s.time, k * kT);
    out.push_back(s.q[0]);
  }
  EXPECT_EQ(out, (std::vector<double>{0, 0, 0, 1, 2, 3}));
}

TEST(SensorModel, TheShippedProfileLoadsThroughTheHalConfig) {
  const Config c = Config::load_layers({kSource + "/config/hal_sim.toml", kSource + "/config/sensors/datasheet.toml"});
  const SimHalConfig h = load_sim_hal_config(c);
  const SensorProfile& p = h.backend.sensors;
  EXPECT_FALSE(p.ideal());
  EXPECT_GT(p.gyro_noise_density, 0.0);
  EXPECT_GT(p.ft_force_noise_sigma, 0.0);
  EXPECT_EQ(p.delay_ticks, 1);
  // The shipped HAL config alone: ideal sensors, as every result before the profile existed.
  EXPECT_TRUE(load_sim_hal_config(Config::load(kSource + "/config/hal_sim.toml")).backend.sensors.ideal());
}

TEST(SensorModel, BadFiguresAreNamed) {
  auto load = [](const std::string& text) { return load_sensor_profile(Config::parse(text, "bad.toml")); };
  EXPECT_THROW(
      {
        try {
          load("[sensors]\ngyro_noise_density = -1.0\n");
        } catch (const ConfigError& e) {
          EXPECT_NE(std::string(e.what()).find("sensors.gyro_noise_density"), std::string::npos) << e.what();
          throw;
        }
      },
      ConfigError);
  EXPECT_THROW(load("[sensors]\ndelay_ticks = 1000\n"), ConfigError);
  EXPECT_THROW(load("[sensors]\nattitude_time_constant = -1.0\n"), ConfigError);
  EXPECT_THROW(load("[sensors]\nencoder_resolution = [1.0, 2.0]\n"), ConfigError);
  // A misspelled key is refused by the HAL config's loader, which reads the whole file.
  const std::string typo = (std::filesystem::temp_directory_path() / "qm_sensor_model_typo.toml").string();
  std::ofstream(typo) << "[sensors]\ngyro_noise_densty = 1.0\n";
  EXPECT_THROW(load_sim_hal_config(Config::load_layers({kSource + "/config/hal_sim.toml", typo})), ConfigError);
  std::filesystem::remove(typo);
}

}  // namespace
}  // namespace qm::sim
