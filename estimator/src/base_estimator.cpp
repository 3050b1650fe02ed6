#include "qm/estimator/base_estimator.hpp"

#include <cmath>

#include <Eigen/LU>

#include "qm/common/robot_config.hpp"

namespace qm::estimator {

namespace {

double positive(const Config& c, const std::string& key, bool allow_zero = false) {
  double v = c.get_double(key);
  if (allow_zero ? !(v >= 0) : !(v > 0)) {
    c.fail(key, std::string("must be ") + (allow_zero ? ">= 0" : "> 0") + ", got " + std::to_string(v));
  }
  return v;
}

// An optional figure >= 0: absent, the struct's default (0 for the estimator's optional parts:
// off), so that a config written before a part existed keeps its meaning.
double optional_figure(const Config& c, const std::string& key, double fallback) {
  double v = c.get_double(key, fallback);
  if (!(v >= 0)) c.fail(key, "must be >= 0, got " + std::to_string(v));
  return v;
}

}  // namespace

EstimatorConfig load_estimator_config(const Config& c) {
  EstimatorConfig e;
  e.model = resolve_path(c.get_string("estimator.model"), c.origin_of("estimator.model"));
  FilterNoise& n = e.noise;
  n.process_accel_noise_density = positive(c, "process.accel_noise_density");
  n.process_stance_foot_noise_density = positive(c, "process.stance_foot_noise_density");
  n.process_swing_foot_noise_density = positive(c, "process.swing_foot_noise_density");
  if (n.process_swing_foot_noise_density < n.process_stance_foot_noise_density) {
    c.fail("process.swing_foot_noise_density", "must be >= process.stance_foot_noise_density");
  }
  n.process_tilt_error_noise_density =
      optional_figure(c, "process.tilt_error_noise_density", n.process_tilt_error_noise_density);
  n.process_yaw_error_noise_density =
      optional_figure(c, "process.yaw_error_noise_density", n.process_yaw_error_noise_density);
  n.process_accel_bias_noise_density =
      optional_figure(c, "process.accel_bias_noise_density", n.process_accel_bias_noise_density);
  n.measurement_kinematic_position_stddev = positive(c, "measurement.kinematic_position_stddev");
  n.measurement_kinematic_velocity_stddev = positive(c, "measurement.kinematic_velocity_stddev", true);
  n.measurement_foot_height_stddev = positive(c, "measurement.foot_height_stddev", true);
  n.measurement_foot_height = c.get_double("measurement.foot_height");
  n.measurement_foot_compliance = optional_figure(c, "measurement.foot_compliance", n.measurement_foot_compliance);
  e.foot_rolling_radius = optional_figure(c, "measurement.foot_rolling_radius", e.foot_rolling_radius);
  auto xy = c.get_doubles("initial.base_xy", 2);
  e.initial_base_xy = Eigen::Vector2d(xy[0], xy[1]);
  e.initial_position_stddev = positive(c, "initial.position_stddev");
  e.initial_velocity_stddev = positive(c, "initial.velocity_stddev");
  e.initial_foot_stddev = positive(c, "initial.foot_stddev");
  e.initial_imu_error.tilt = optional_figure(c, "initial.tilt_error_stddev", e.initial_imu_error.tilt);
  e.initial_imu_error.yaw = optional_figure(c, "initial.yaw_error_stddev", e.initial_imu_error.yaw);
  e.initial_imu_error.accel_bias = optional_figure(c, "initial.accel_bias_stddev", e.initial_imu_error.accel_bias);
  e.initial_kinematic_velocity_time = positive(c, "initial.kinematic_velocity_time", true);
  e.initial_kinematic_velocity_stddev = positive(c, "initial.kinematic_velocity_stddev");
  e.imu_max_acceleration = positive(c, "imu.max_acceleration");
  if (e.imu_max_acceleration < 9.81 * 1.5) {
    c.fail("imu.max_acceleration",
           "must be well above gravity (>= 14.7 m/s^2), got " + std::to_string(e.imu_max_acceleration));
  }
  e.imu_max_angular_velocity = positive(c, "imu.max_angular_velocity");
  e.imu_quaternion_norm_tolerance = positive(c, "imu.quaternion_norm_tolerance");
  e.imu_max_orientation_jump = positive(c, "imu.max_orientation_jump");
  int64_t mcr = c.get_int("imu.max_consecutive_rejections");
  if (mcr < 1 || mcr > 1000000) c.fail("imu.max_consecutive_rejections", "must be in [1, 1000000]");
  e.imu_max_consecutive_rejections = int(mcr);
  e.contact_force_on = positive(c, "contact.force_on");
  e.contact_force_off = positive(c, "contact.force_off", true);
  if (!(e.contact_force_off < e.contact_force_on)) {
    c.fail("contact.force_off", "must be below contact.force_on (hysteresis)");
  }
  e.timing_max_dt = positive(c, "timing.max_dt");
  e.timing_gap_dt = positive(c, "timing.gap_dt");
  if (!(e.timing_gap_dt < e.timing_max_dt)) c.fail("timing.gap_dt", "must be below timing.max_dt");
  e.timing_gap_velocity_stddev = positive(c, "timing.gap_velocity_stddev");
  c.reject_unknown_keys();
  return e;
}

std::array<bool, kNumFeet> trot_schedule(const GaitCommand& g, int64_t utime) {
  double phase = g.phase_offset + (utime - g.utime) * 1e-6 / g.period;
  phase -= std::floor(phase);
  const bool first = phase < 0.5;         // RF + LH
  return {first, !first, !first, first};  // RF, LF, RH, LH
}

BaseEstimator::BaseEstimator(const EstimatorConfig& config)
    : config_(config), model_(config.model), kf_(config.noise) {}

const char* BaseEstimator::check_imu(const EstimatorInput& in, Eigen::Quaterniond& q) {
  const auto& o = in.imu_orientation_wxyz;
  const auto& w = in.imu_angular_velocity;
  const auto& f = in.imu_linear_acceleration;
  for (double x : o)
    if (!std::isfinite(x)) return "non-finite orientation";
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(w[i])) return "non-finite angular velocity";
    if (!std::isfinite(f[i])) return "non-finite acceleration";
  }
  q = Eigen::Quaterniond(o[0], o[1], o[2], o[3]);
  if (std::abs(q.norm() - 1.0) > config_.imu_quaternion_norm_tolerance) return "orientation not a unit quaternion";
  q.normalize();
  if (Eigen::Vector3d(f[0], f[1], f[2]).norm() > config_.imu_max_acceleration)
    return "acceleration beyond imu.max_acceleration";
  if (Eigen::Vector3d(w[0], w[1], w[2]).norm() > config_.imu_max_angular_velocity)
    return "angular velocity beyond imu.max_angular_velocity";
  if (have_imu_ && q.angularDistance(imu_q_) > config_.imu_max_orientation_jump) {
    if (++consecutive_jump_rejections_ <= config_.imu_max_consecutive_rejections) {
      return "orientation jump beyond imu.max_orientation_jump";
    }
  }
  consecutive_jump_rejections_ = 0;
  return nullptr;
}

void BaseEstimator::contacts_from_force(const std::array<double, kNumJoints>& tau) {
  const model::VectorNv& g = model_.gravity();
  for (int f = 0; f < kNumFeet; ++f) {
    const Eigen::Matrix3d J = model_.foot_jacobian(f).block<3, 3>(0, 6 + 3 * f);
    Eigen::Vector3d rhs;
    for (int k = 0; k < 3; ++k) rhs[k] = g[6 + 3 * f + k] - tau[3 * f + k];
    // Quasi-static leg: tau + J^T F = g  =>  F = J^-T (g - tau). Near a singular leg (straight
    // knee) the estimate is meaningless: keep the previous contact state.
    if (std::abs(J.determinant()) < 1e-4) continue;
    const Eigen::Vector3d F = J.transpose().partialPivLu().solve(rhs);
    est_.foot_force[f] = F;
    if (force_contact_[f] && F.z() < config_.contact_force_off)
      force_contact_[f] = false;
    else if (!force_contact_[f] && F.z() > config_.contact_force_on)
      force_contact_[f] = true;
  }
}

StepReport BaseEstimator::step(const EstimatorInput& in) {
  StepReport rep;
  accept_imu(in, rep);  // 1. IMU
  const bool joints_ok = joints_finite(in);
  rep.joints_rejected = !joints_ok;
  est_.utime = in.utime;
  if (!have_imu_) return rep;
  if (joints_ok) update_legs(in);
  const std::array<bool, kNumFeet> stance = stance_feet(in.utime, rep);  // 2. stance
  if (!initialized_) {
    if (!joints_ok) return rep;
    initialize(in.utime);
  } else {
    filter(in.utime, joints_ok, stance, rep);  // 3. predict, correct
  }
  write_estimate(stance);
  return rep;
}

// A sample that fails check_imu is not used: the last accepted one is held (zero-order hold).
void BaseEstimator::accept_imu(const EstimatorInput& in, StepReport& rep) {
  Eigen::Quaterniond q;
  if (const char* why = check_imu(in, q)) {
    rep.imu_rejected = true;
    rep.imu_reject_reason = why;
  } else {
    imu_q_ = q;
    imu_w_ = Eigen::Vector3d(in.imu_angular_velocity[0], in.imu_angular_velocity[1], in.imu_angular_velocity[2]);
    imu_f_ =
        Eigen::Vector3d(in.imu_linear_acceleration[0], in.imu_linear_acceleration[1], in.imu_linear_acceleration[2]);
    have_imu_ = true;
  }
}

bool BaseEstimator::joints_finite(const EstimatorInput& in) {
  bool joints_ok = true;
  for (int i = 0; i < kNumJoints; ++i) {
    if (!std::isfinite(in.q[i]) || !std::isfinite(in.qd[i]) || !std::isfinite(in.tau[i])) joints_ok = false;
  }
  return joints_ok;
}

// Leg kinematics with the trunk at the origin, oriented by the IMU: the foot positions are then
// r_i = R fk_i(q), and the foot velocities (trunk linear velocity zero) w x r_i + R J_i qd.
// Then the foot-force contacts of those kinematics.
void BaseEstimator::update_legs(const EstimatorInput& in) {
  kin_state_.base_position.setZero();
  kin_state_.base_orientation = imu_q_;
  kin_state_.base_linear_velocity.setZero();
  kin_state_.base_angular_velocity = imu_w_;
  for (int i = 0; i < kNumJoints; ++i) {
    kin_state_.q[i] = in.q[i];
    kin_state_.qd[i] = in.qd[i];
  }
  model_.update_kinematics(kin_state_);
  contacts_from_force(in.tau);
}

// From the gait when one is known, else from the foot forces.
std::array<bool, kNumFeet> BaseEstimator::stance_feet(int64_t utime, StepReport& rep) const {
  std::array<bool, kNumFeet> stance = force_contact_;
  if (gait_.gait == Gait::kStand) {
    stance = {true, true, true, true};
    rep.stance_source = StanceSource::kGait;
  } else if (gait_.gait == Gait::kScheduled) {
    stance = gait_.stance;
    rep.stance_source = StanceSource::kGait;
  } else if (gait_.gait == Gait::kTrot && gait_.period > 0) {
    stance = trot_schedule(gait_, utime);
    rep.stance_source = StanceSource::kGait;
  }
  return stance;
}

// At the first sample with IMU and joints: x, y from the config, z from the legs with every
// foot on the ground.
void BaseEstimator::initialize(int64_t utime) {
  std::array<Eigen::Vector3d, kNumFeet> r;
  double z = 0;
  for (int f = 0; f < kNumFeet; ++f) {
    r[f] = model_.foot_position(f);
    z += kf_.foot_height(est_.foot_force[f].z()) - r[f].z();
  }
  const Eigen::Vector3d p0(config_.initial_base_xy.x(), config_.initial_base_xy.y(), z / kNumFeet);
  // The initial velocity is the one the feet imply (all feet on the ground at start): the
  // estimator may start while the robot is still settling, and with the accelerometer trusted
  // as it is (config/estimator.toml) a wrong initial velocity would be slow to decay.
  Eigen::Vector3d v0 = Eigen::Vector3d::Zero();
  for (int f = 0; f < kNumFeet; ++f) v0 -= model_.foot_jacobian(f) * model_.velocity();
  v0 /= kNumFeet;
  kf_.initialize(p0, r, config_.initial_position_stddev, config_.initial_velocity_stddev, config_.initial_foot_stddev,
                 v0, config_.initial_imu_error);
  v_kin_prev_ = v0;
  have_v_kin_prev_ = true;
  init_utime_ = utime;
  initialized_ = true;
  last_utime_ = utime;
}

// Predict with the world acceleration (over a time gap: the change of the legs' kinematic
// velocity), then correct with each stance foot.
void BaseEstimator::filter(int64_t utime, bool joints_ok, const std::array<bool, kNumFeet>& stance, StepReport& rep) {
  const double dt = step_dt(utime, rep);
  int n_stance = 0;
  const Eigen::Vector3d v_kin = stance_velocity(joints_ok, stance, n_stance);
  ImuSample imu;
  imu.rotation = imu_q_.toRotationMatrix();
  imu.specific_force_world = imu.rotation * imu_f_;
  std::array<Eigen::Vector3d, kNumFeet> rolling{};
  for (int f = 0; f < kNumFeet; ++f) {
    rolling[f] = joints_ok && stance[f] ? rolling_velocity(f, imu.rotation) : Eigen::Vector3d::Zero();
  }
  if (rep.time_gap && n_stance > 0 && have_v_kin_prev_ && dt > 0) {
    // Not from the IMU: its errors do not enter.
    kf_.predict(dt, (v_kin - v_kin_prev_) / dt, stance, nullptr, &rolling);
  } else {
    kf_.predict(dt, imu.specific_force_world + Eigen::Vector3d(0, 0, -9.81), stance, &imu, &rolling);
  }
  if (rep.time_gap) kf_.inflate_velocity(config_.timing_gap_velocity_stddev * config_.timing_gap_velocity_stddev);
  const bool settling = (utime - init_utime_) * 1e-6 < config_.initial_kinematic_velocity_time;
  // The legs correct the IMU's errors (theta, b) only while all four feet stand: with two (trot)
  // a touchdown's placement error and the feet's slip turn into heading error (measured: 2.9 deg
  // after trot_turn with an exact IMU) and accelerometer offset (the pushed trot fell), larger
  // than the IMU's own. In between they are held.
  kf_.set_imu_errors_observed(stance[0] && stance[1] && stance[2] && stance[3]);
  if (joints_ok) {
    for (int f = 0; f < kNumFeet; ++f) {
      if (!stance[f]) continue;
      const Eigen::Vector3d v_foot = model_.foot_jacobian(f) * model_.velocity();
      kf_.update_foot(f, model_.foot_position(f), rolling[f] - v_foot,
                      settling ? config_.initial_kinematic_velocity_stddev : 0.0);
    }
    std::array<double, kNumFeet> height{};
    for (int f = 0; f < kNumFeet; ++f) height[f] = kf_.foot_height(est_.foot_force[f].z());
    kf_.update_ground_height(stance, height);
  }
  have_v_kin_prev_ = n_stance > 0;
  v_kin_prev_ = v_kin;
}

// The velocity of a stance foot's centre as the sphere rolls without slipping (world):
// w_shank x (0, 0, rho). The shank's rate: the trunk's, the hip ab/adduction's about the trunk x
// axis and the hip and knee flexion's about their common axis, the trunk y axis turned by the
// ab/adduction (the legs of robots/aliengo_kinova.xml).
Eigen::Vector3d BaseEstimator::rolling_velocity(int foot, const Eigen::Matrix3d& R) const {
  if (!(config_.foot_rolling_radius > 0)) return Eigen::Vector3d::Zero();
  const int j = 3 * foot;
  const double abad = kin_state_.q[j];
  const Eigen::Vector3d w_shank =
      imu_w_ + kin_state_.qd[j] * Eigen::Vector3d::UnitX() +
      (kin_state_.qd[j + 1] + kin_state_.qd[j + 2]) * Eigen::Vector3d(0, std::cos(abad), std::sin(abad));
  return (R * w_shank).cross(Eigen::Vector3d(0, 0, config_.foot_rolling_radius));
}

// The time since the last step [s], clamped to [0, max_dt]; a gap (or time going back) is
// reported.
double BaseEstimator::step_dt(int64_t utime, StepReport& rep) {
  double dt = (utime - last_utime_) * 1e-6;
  last_utime_ = utime;
  if (dt > config_.timing_gap_dt) rep.time_gap = true;
  if (dt > config_.timing_max_dt) dt = config_.timing_max_dt;
  if (dt < 0) {
    rep.time_gap = true;
    dt = 0;
  }
  return dt;
}

// Trunk velocity implied by the stance feet (their mean), for bridging a time gap; n_stance
// feet contribute (none without joint data).
Eigen::Vector3d BaseEstimator::stance_velocity(bool joints_ok, const std::array<bool, kNumFeet>& stance,
                                               int& n_stance) const {
  Eigen::Vector3d v_kin = Eigen::Vector3d::Zero();
  if (joints_ok) {
    for (int f = 0; f < kNumFeet; ++f) {
      if (!stance[f]) continue;
      v_kin -= model_.foot_jacobian(f) * model_.velocity();
      ++n_stance;
    }
  }
  if (n_stance > 0) v_kin /= n_stance;
  return v_kin;
}

void BaseEstimator::write_estimate(const std::array<bool, kNumFeet>& stance) {
  est_.valid = true;
  est_.position = kf_.position();
  est_.linear_velocity = kf_.velocity();
  // The IMU's orientation corrected by the filter's estimate of its error: Exp(theta) R.
  const Eigen::Vector3d theta = kf_.orientation_error();
  const double angle = theta.norm();
  const Eigen::Quaterniond correction =
      angle > 0 ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, theta / angle)) : Eigen::Quaterniond::Identity();
  est_.orientation = (correction * imu_q_).normalized();
  est_.angular_velocity = imu_w_;
  for (int f = 0; f < kNumFeet; ++f) {
    est_.foot_position[f] = kf_.foot(f);
    est_.contact[f] = stance[f];
  }
  const StateMatrix& P = kf_.covariance();
  for (int k = 0; k < 3; ++k) {
    est_.position_stddev[k] = std::sqrt(std::max(0.0, P(k, k)));
    est_.velocity_stddev[k] = std::sqrt(std::max(0.0, P(3 + k, 3 + k)));
  }
}

}  // namespace qm::estimator
