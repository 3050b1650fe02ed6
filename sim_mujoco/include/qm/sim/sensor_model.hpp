#pragma once
// Sensors as a robot has them: the simulator's readings (exact by construction) corrupted the way
// real parts corrupt them, before the HAL publishes them. Off by default (every figure 0: the
// sample passes unchanged); a profile file sets the figures (config/sensors/; docs/experiments.md,
// "Sensors as a robot has them").
//
// Per control tick (period T), in this order:
//   gyro       w + b_w + n_w          b_w ~ N(0, gyro_bias_sigma^2) per axis, drawn at reset;
//                                     n_w white, sigma = gyro_noise_density * sqrt(1 / (2 T))
//   accel      a + b_a + n_a          the same with the accelerometer's figures
//   orientation  q_err * q            what an onboard attitude filter reports: q_err is a rotation
//                                     about the world axes by (e_roll, e_pitch, r_yaw t).
//                                     Tilt: the filter levels on its accelerometer (the reading
//                                     above, offset and noise included) with the time constant
//                                     attitude_time_constant: e follows the tilt that would make
//                                     the reading vertical, u = R f / |R f|, e* = (u_y, -u_x),
//                                     through a first-order lag (e = e* at the first sample: a
//                                     filter that has run at rest). So at rest the tilt error is
//                                     the accelerometer's offset over g, and an acceleration a of
//                                     the trunk pulls it towards a / g. Heading: r_yaw ~ N(0,
//                                     yaw_drift_sigma^2) drawn at reset (no magnetometer: the
//                                     heading integrates the gyro's residual offset)
//   q          res * round(q / res)   the encoder's quantisation step, per joint
//   qd         qd + n                 white, per joint
//   tau        tau + o + n            o ~ N(0, torque_offset_sigma^2) per joint, drawn at reset
//   wrist F/T  f + o + n              the same per axis, force and torque
//   delay      every field of the sample is delay_ticks ticks old (the time stamp is not)
// The noise is reproducible: one generator seeded with `seed`, reseeded at reset().
#include <array>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "qm/common/config.hpp"
#include "qm/common/joint_order.hpp"
#include "qm/sim/mujoco_sim.hpp"

namespace qm::sim {

struct SensorProfile {
  std::string description;
  double gyro_noise_density = 0;                                 // [rad/s/sqrt(Hz)]
  double gyro_bias_sigma = 0;                                    // [rad/s]
  double accel_noise_density = 0;                                // [m/s^2/sqrt(Hz)]
  double accel_bias_sigma = 0;                                   // [m/s^2]
  double attitude_time_constant = 0;                             // [s]; 0: the reported tilt is exact
  double yaw_drift_sigma = 0;                                    // [rad/s]
  std::array<double, kNumJoints> encoder_resolution{};           // [rad]; 0: not quantised
  std::array<double, kNumJoints> velocity_noise_sigma{};         // [rad/s]
  std::array<double, kNumJoints> torque_noise_sigma{};           // [N m]
  std::array<double, kNumJoints> torque_offset_sigma{};          // [N m]
  double ft_force_noise_sigma = 0, ft_force_offset_sigma = 0;    // [N]
  double ft_torque_noise_sigma = 0, ft_torque_offset_sigma = 0;  // [N m]
  int delay_ticks = 0;
  uint64_t seed = 1;

  bool ideal() const;  // every figure 0: the model changes nothing
};

// Reads the [sensors] table of `c` (absent keys keep the struct's defaults; the table absent: the
// ideal profile). Refuses negative or non-finite figures, a delay outside
// [0, 100] ticks, naming the file and key. Does not reject unknown keys: the caller's loader does.
SensorProfile load_sensor_profile(const Config& c);

class SensorModel {
 public:
  SensorModel(const SensorProfile& profile, double control_period);

  // Redraws the biases, offsets and drift from the seed and empties the delay line.
  void reset();
  // Corrupts `s` in place (see the top of this file). Call once per control tick.
  void apply(SensorSample& s);

  const SensorProfile& profile() const { return profile_; }

 private:
  double gaussian(double sigma) { return sigma > 0 ? sigma * unit_(rng_) : 0.0; }
  void level_on_accelerometer(const SensorSample& s);

  SensorProfile profile_;
  double period_;
  double white_scale_;    // sqrt(1 / (2 T)): noise density to a sample's sigma
  double attitude_gain_;  // 1 - exp(-T / tau): the attitude filter's lag per tick
  std::mt19937_64 rng_;
  std::normal_distribution<double> unit_{0.0, 1.0};
  std::array<double, 3> gyro_bias_{}, accel_bias_{}, ft_force_offset_{}, ft_torque_offset_{};
  std::array<double, kNumJoints> torque_offset_{};
  std::array<double, 2> tilt_error_{};
  bool tilt_started_ = false;
  double yaw_drift_rate_ = 0;
  // The last delay_ticks + 1 samples, a ring sized once (no allocation per tick); next_ is where
  // this tick's goes, filled_ how many it holds.
  std::vector<SensorSample> delay_line_;
  std::size_t next_ = 0, filled_ = 0;
};

}  // namespace qm::sim
