#include "qm/sim/sensor_model.hpp"

#include <algorithm>
#include <cmath>

#include "qm/sim/per_joint_config.hpp"

namespace qm::sim {

namespace {

using Quat = std::array<double, 4>;        // w, x, y, z
constexpr double kStandardGravity = 9.81;  // [m/s^2], as the estimator and the controllers use it

Quat multiply(const Quat& a, const Quat& b) {
  return {a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3], a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
          a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1], a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]};
}

// The rotation by the vector r (axis times angle [rad]).
Quat from_rotation_vector(const std::array<double, 3>& r) {
  const double angle = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
  if (angle < 1e-15) return {1, 0, 0, 0};
  const double s = std::sin(0.5 * angle) / angle;
  return {std::cos(0.5 * angle), r[0] * s, r[1] * s, r[2] * s};
}

}  // namespace

bool SensorProfile::ideal() const {
  auto zero = [](const std::array<double, kNumJoints>& a) {
    for (double v : a)
      if (v != 0) return false;
    return true;
  };
  return gyro_noise_density == 0 && gyro_bias_sigma == 0 && accel_noise_density == 0 && accel_bias_sigma == 0 &&
         attitude_time_constant == 0 && yaw_drift_sigma == 0 && zero(encoder_resolution) &&
         zero(velocity_noise_sigma) && zero(torque_noise_sigma) && zero(torque_offset_sigma) &&
         ft_force_noise_sigma == 0 && ft_force_offset_sigma == 0 && ft_torque_noise_sigma == 0 &&
         ft_torque_offset_sigma == 0 && delay_ticks == 0;
}

SensorProfile load_sensor_profile(const Config& c) {
  SensorProfile p;
  auto figure = [&](const char* name, double& field) {
    const std::string key = std::string("sensors.") + name;
    field = c.get_double(key, field);
    if (!std::isfinite(field) || field < 0)
      throw ConfigError(c.origin_of(key) + ": " + key + " = " + std::to_string(field) +
                        ": expected a finite figure >= 0");
  };
  auto per_joint_figure = [&](const char* name, std::array<double, kNumJoints>& field) {
    const std::string key = std::string("sensors.") + name;
    field = per_joint(c, key, 0.0);
    for (int i = 0; i < kNumJoints; ++i)
      if (!std::isfinite(field[i]) || field[i] < 0)
        throw ConfigError(c.origin_of(key) + ": " + key + ", joint " + std::string(kJointNames[i]) + " = " +
                          std::to_string(field[i]) + ": expected a finite figure >= 0");
  };
  p.description = c.get_string("sensors.description", p.description);
  figure("gyro_noise_density", p.gyro_noise_density);
  figure("gyro_bias_sigma", p.gyro_bias_sigma);
  figure("accel_noise_density", p.accel_noise_density);
  figure("accel_bias_sigma", p.accel_bias_sigma);
  figure("attitude_time_constant", p.attitude_time_constant);
  figure("yaw_drift_sigma", p.yaw_drift_sigma);
  per_joint_figure("encoder_resolution", p.encoder_resolution);
  per_joint_figure("velocity_noise_sigma", p.velocity_noise_sigma);
  per_joint_figure("torque_noise_sigma", p.torque_noise_sigma);
  per_joint_figure("torque_offset_sigma", p.torque_offset_sigma);
  figure("ft_force_noise_sigma", p.ft_force_noise_sigma);
  figure("ft_force_offset_sigma", p.ft_force_offset_sigma);
  figure("ft_torque_noise_sigma", p.ft_torque_noise_sigma);
  figure("ft_torque_offset_sigma", p.ft_torque_offset_sigma);
  const int64_t delay = c.get_int("sensors.delay_ticks", p.delay_ticks);
  if (delay < 0 || delay > 100)
    throw ConfigError(c.origin_of("sensors.delay_ticks") + ": sensors.delay_ticks = " + std::to_string(delay) +
                      ": expected 0..100 control ticks");
  p.delay_ticks = int(delay);
  p.seed = uint64_t(c.get_int("sensors.seed", int64_t(p.seed)));
  return p;
}

SensorModel::SensorModel(const SensorProfile& profile, double control_period)
    : profile_(profile),
      period_(control_period),
      white_scale_(std::sqrt(1.0 / (2.0 * control_period))),
      attitude_gain_(
          profile.attitude_time_constant > 0 ? 1.0 - std::exp(-control_period / profile.attitude_time_constant) : 0.0) {
  reset();
}

void SensorModel::reset() {
  rng_.seed(profile_.seed);
  unit_.reset();
  for (int a = 0; a < 3; ++a) {
    gyro_bias_[a] = gaussian(profile_.gyro_bias_sigma);
    accel_bias_[a] = gaussian(profile_.accel_bias_sigma);
    ft_force_offset_[a] = gaussian(profile_.ft_force_offset_sigma);
    ft_torque_offset_[a] = gaussian(profile_.ft_torque_offset_sigma);
  }
  for (int i = 0; i < kNumJoints; ++i) torque_offset_[i] = gaussian(profile_.torque_offset_sigma[i]);
  tilt_error_ = {0.0, 0.0};
  tilt_started_ = false;
  yaw_drift_rate_ = gaussian(profile_.yaw_drift_sigma);
  delay_line_.assign(std::size_t(profile_.delay_ticks) + 1, SensorSample{});
  next_ = filled_ = 0;
}

// The tilt the attitude filter would settle on: the one that makes the accelerometer's reading f
// (trunk frame, rotated by the true orientation q) point up; followed with the filter's lag. At
// the first sample the filter is taken to have run at rest (the robot may still be landing on its
// feet): it starts from the tilt its offset alone gives, that of the reading R^T g_up + b_a.
void SensorModel::level_on_accelerometer(const SensorSample& s) {
  const Quat& q = s.imu_orientation_wxyz;
  const Quat q_inv{q[0], -q[1], -q[2], -q[3]};
  auto rotate = [](const Quat& r, const Quat& v, const Quat& r_inv) { return multiply(multiply(r, v), r_inv); };
  Quat f{0.0, s.imu_linear_acceleration[0], s.imu_linear_acceleration[1], s.imu_linear_acceleration[2]};
  if (!tilt_started_) {
    f = rotate(q_inv, Quat{0.0, 0.0, 0.0, kStandardGravity}, q);  // R^T g_up
    for (int a = 0; a < 3; ++a) f[1 + a] += accel_bias_[a];
  }
  const Quat u = rotate(q, f, q_inv);  // R f
  const double norm = std::sqrt(u[1] * u[1] + u[2] * u[2] + u[3] * u[3]);
  if (!(norm > 1.0)) return;  // near free fall the reading says nothing of the vertical: hold
  const std::array<double, 2> target{u[2] / norm, -u[1] / norm};
  for (int a = 0; a < 2; ++a) {
    tilt_error_[a] = tilt_started_ ? tilt_error_[a] + attitude_gain_ * (target[a] - tilt_error_[a]) : target[a];
  }
  tilt_started_ = true;
}

void SensorModel::apply(SensorSample& s) {
  const double gyro_sigma = profile_.gyro_noise_density * white_scale_;
  const double accel_sigma = profile_.accel_noise_density * white_scale_;
  for (int a = 0; a < 3; ++a) {
    s.imu_angular_velocity[a] += gyro_bias_[a] + gaussian(gyro_sigma);
    s.imu_linear_acceleration[a] += accel_bias_[a] + gaussian(accel_sigma);
  }
  if (profile_.attitude_time_constant > 0) level_on_accelerometer(s);
  if (profile_.attitude_time_constant > 0 || profile_.yaw_drift_sigma > 0) {
    const Quat err = from_rotation_vector({tilt_error_[0], tilt_error_[1], yaw_drift_rate_ * s.time});
    Quat q = multiply(err, s.imu_orientation_wxyz);
    const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (double& v : q) v /= n;
    s.imu_orientation_wxyz = q;
  }
  for (int i = 0; i < kNumJoints; ++i) {
    const double res = profile_.encoder_resolution[i];
    if (res > 0) s.q[i] = res * std::round(s.q[i] / res);
    s.qd[i] += gaussian(profile_.velocity_noise_sigma[i]);
    s.tau[i] += torque_offset_[i] + gaussian(profile_.torque_noise_sigma[i]);
  }
  for (int a = 0; a < 3; ++a) {
    s.wrist_force[a] += ft_force_offset_[a] + gaussian(profile_.ft_force_noise_sigma);
    s.wrist_torque[a] += ft_torque_offset_[a] + gaussian(profile_.ft_torque_noise_sigma);
  }
  if (profile_.delay_ticks == 0) return;
  // The ring holds the last delay_ticks + 1 samples; until it is full, the first one stands in.
  const std::size_t size = delay_line_.size();
  delay_line_[next_] = s;
  next_ = (next_ + 1) % size;
  filled_ = std::min(filled_ + 1, size);
  const double now = s.time;
  s = delay_line_[filled_ < size ? 0 : next_];  // the oldest held
  s.time = now;
}

}  // namespace qm::sim
