#pragma once
// The linear Kalman filter of the base estimator, in the style of Bloesch et al. 2013 ("State
// estimation for legged robots") reduced to a linear time-varying filter, as in the MIT Cheetah
// estimators: the orientation is the IMU's, and what the filter estimates of it is a small
// correction, so with the IMU's rotation R known every model below is linear in the state.
//
// State x (24), all WORLD frame unless said:
//   x[0:3]    trunk origin position p
//   x[3:6]    trunk origin velocity v
//   x[6+3i]   foot i position s_i (foot sphere centre), i in RF, LF, RH, LH
//   x[18:21]  theta: the IMU orientation's error as a small world-frame rotation vector: the true
//             trunk rotation is Exp(theta) R (R: the IMU's). An onboard attitude filter levels on
//             its accelerometer (roll and pitch off by its offset over g) and integrates the gyro
//             in heading; the stance feet, fixed on flat ground, observe all three.
//   x[21:24]  b: the accelerometer's offset, TRUNK frame (it rotates with the sensor)
// Process (exact discretization of a white-acceleration model):
//   p+ = p + T v + T^2/2 a,   v+ = v + T a,   s_i+ = s_i + T u_i,   theta+ = theta,   b+ = b
//   u_i: the velocity of foot i's centre the caller knows (a sphere foot rolling on the ground
//   moves its centre without slipping: BaseEstimator's foot_rolling_radius), zero otherwise
//   a = Exp(theta) R (f - b) + g ~= R f + g + theta x (R f) - R b: the IMU specific force f
//   (trunk frame; the IMU sits at the trunk origin) rotated, plus gravity, corrected by theta and
//   b to first order. Noise: acceleration white noise of density accel_noise [m/s^2/sqrt(Hz)];
//   feet random walks of density stance_foot_noise (foot in stance) or swing_foot_noise (foot in
//   the air: its state is free to move) [m/sqrt(s)]; theta and b random walks
//   (tilt_error_noise for its x, y, yaw_error_noise for z [rad/sqrt(s)], accel_bias_noise
//   [m/s^2/sqrt(s)]).
// Measurements of a stance foot i (world frame, from leg kinematics and the IMU's R):
//   r_i = s_i - p + r_i x theta         r_i = R fk_i(q): relative foot position (3 rows); the
//                                        true one is Exp(theta) r_i ~= r_i + theta x r_i
//   v_i = v + v_i x theta               v_i = -(w x r_i + R J_i(q) qd): the trunk velocity the
//                                        non-slipping foot implies (3 rows, optional)
// Each stance foot is one sequential update (feet are independent given the state). Then the
// flat-ground pseudo-measurement, optional (one row per stance foot, one update):
//   s_i,z = h_i = foot_height - foot_compliance * F_z,i
// It makes the height observable, and with it the tilt: rotating the trunk and all feet together
// about the trunk leaves every kinematic measurement unchanged, but not the feet's heights. A
// loaded foot sinks into the ground (MuJoCo's soft contact; a robot's rubber foot), in
// proportion to its normal force F_z,i: when a push shifts the load to the front feet they sink
// millimetres deeper than the hind ones, and a fixed height would read that as a tilt of the
// trunk (measured: 11 mrad of pitch error within 0.3 s of a 50 N end-effector push, with an
// exact IMU). The caller gives h_i.
#include <array>

#include <Eigen/Core>

namespace qm::estimator {

inline constexpr int kStateDim = 24;
inline constexpr int kThetaIndex = 18;      // x[18:21], the IMU orientation error
inline constexpr int kAccelBiasIndex = 21;  // x[21:24], the accelerometer offset (trunk frame)
using StateVector = Eigen::Matrix<double, kStateDim, 1>;
using StateMatrix = Eigen::Matrix<double, kStateDim, kStateDim>;

// config/estimator.toml [process] and [measurement] (no table of its own: fields table_key).
struct FilterNoise {
  double process_accel_noise_density = 0.5;              // [m/s^2/sqrt(Hz)]
  double process_stance_foot_noise_density = 0.002;      // [m/sqrt(s)]
  double process_swing_foot_noise_density = 1.0;         // [m/sqrt(s)]
  double process_tilt_error_noise_density = 0.0;         // [rad/sqrt(s)], theta x and y
  double process_yaw_error_noise_density = 0.0;          // [rad/sqrt(s)], theta z
  double process_accel_bias_noise_density = 0.0;         // [m/s^2/sqrt(s)]
  double measurement_kinematic_position_stddev = 0.003;  // [m] per axis, relative foot position
  double measurement_kinematic_velocity_stddev = 0.03;   // [m/s] per axis, trunk velocity from a foot; <= 0 disables
  double measurement_foot_height_stddev = 0.005;         // [m]; <= 0 disables the flat-ground measurement
  double measurement_foot_height = 0.0265;   // [m] height of an unloaded stance foot's centre (ground + radius)
  double measurement_foot_compliance = 0.0;  // [m/N] how far a foot sinks per newton of its normal force
};

// The initial uncertainty of the IMU's errors (theta, b); 0 keeps a state at 0 for good.
struct ImuErrorStddev {
  double tilt = 0.0;        // [rad], theta x and y
  double yaw = 0.0;         // [rad], theta z
  double accel_bias = 0.0;  // [m/s^2] per axis
};

// What the prediction needs of the IMU sample to apply and propagate theta and b: its specific
// force rotated to the world, R f, and R. Absent (a prediction not made from the IMU, e.g. over
// a gap in the input), theta and b do not enter it.
struct ImuSample {
  Eigen::Vector3d specific_force_world = Eigen::Vector3d::Zero();
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
};

class LegKinematicsKF {
 public:
  explicit LegKinematicsKF(const FilterNoise& noise = {}) : noise_(noise) { reset(); }

  // State and covariance set from scratch: feet s_i = p + r_i[i], velocity v.
  void initialize(const Eigen::Vector3d& p, const std::array<Eigen::Vector3d, 4>& r, double position_stddev,
                  double velocity_stddev, double foot_stddev, const Eigen::Vector3d& v = Eigen::Vector3d::Zero(),
                  const ImuErrorStddev& imu = {});
  void reset();

  // Advances by dt [s] with the world acceleration a (gravity included): R f + g of the IMU
  // sample imu, to which theta and b add their correction, or (imu null) one measured otherwise.
  // foot_velocity: u_i above (null: zero).
  void predict(double dt, const Eigen::Vector3d& a_world, const std::array<bool, 4>& stance,
               const ImuSample* imu = nullptr, const std::array<Eigen::Vector3d, 4>* foot_velocity = nullptr);
  // Whether the updates correct theta and b. False: they are consider states (their uncertainty
  // counts, their estimate is held). The caller decides: BaseEstimator only with all four feet
  // in stance.
  void set_imu_errors_observed(bool observed) { imu_errors_observed_ = observed; }
  // One stance foot's measurements. Returns false (and changes nothing) if the innovation
  // covariance is not positive definite or a value is not finite.
  // velocity_stddev > 0 overrides noise.kinematic_velocity_stddev for this update (e.g. to
  // re-anchor the velocity after a gap in the input even where the measurement is disabled).
  bool update_foot(int foot, const Eigen::Vector3d& r_world, const Eigen::Vector3d& v_from_foot,
                   double velocity_stddev = 0.0);
  // The flat-ground pseudo-measurement of the stance feet's heights h_i (foot_height() of their
  // normal forces); false if it is disabled (measurement.foot_height_stddev = 0), there is no
  // stance foot, or the update failed.
  bool update_ground_height(const std::array<bool, 4>& stance, const std::array<double, 4>& height);
  // h_i = foot_height - foot_compliance * max(F_z, 0) [m].
  double foot_height(double normal_force) const;
  // Adds var * I to the velocity covariance (the IMU integration was interrupted).
  void inflate_velocity(double var);

  const StateVector& state() const { return x_; }
  const StateMatrix& covariance() const { return P_; }
  Eigen::Vector3d position() const { return x_.segment<3>(0); }
  Eigen::Vector3d velocity() const { return x_.segment<3>(3); }
  Eigen::Vector3d foot(int i) const { return x_.segment<3>(6 + 3 * i); }
  Eigen::Vector3d orientation_error() const { return x_.segment<3>(kThetaIndex); }
  Eigen::Vector3d accel_bias() const { return x_.segment<3>(kAccelBiasIndex); }
  const FilterNoise& noise() const { return noise_; }

 private:
  FilterNoise noise_;
  bool imu_errors_observed_ = true;
  StateVector x_;
  StateMatrix P_;
};

}  // namespace qm::estimator
