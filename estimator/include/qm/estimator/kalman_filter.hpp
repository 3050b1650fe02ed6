#pragma once
// The linear Kalman filter of the base estimator, in the style of Bloesch et al. 2013 ("State
// estimation for legged robots") reduced to its linear part, as in the MIT Cheetah estimators:
// the orientation comes from the IMU, so with R known the model is linear.
//
// State x (18), all WORLD frame:
//   x[0:3]   trunk origin position p
//   x[3:6]   trunk origin velocity v
//   x[6+3i]  foot i position s_i (foot sphere centre), i in RF, LF, RH, LH
// Process (exact discretization of a white-acceleration model):
//   p+ = p + T v + T^2/2 a,   v+ = v + T a,   s_i+ = s_i
//   a = R f + g_world: the IMU specific force f (trunk frame; the IMU sits at the trunk origin)
//   rotated by the IMU orientation, plus gravity. Noise: acceleration white noise of density
//   accel_noise [m/s^2/sqrt(Hz)]; feet random walks of density stance_foot_noise (foot in
//   stance) or swing_foot_noise (foot in the air: its state is free to move) [m/sqrt(s)].
// Measurements of a stance foot i (world frame, from leg kinematics and the IMU):
//   s_i - p = r_i                       r_i = R fk_i(q): relative foot position (3 rows)
//   v      = -(w x r_i + R J_i(q) qd)   the trunk velocity the non-slipping foot implies (3 rows,
//                                        optional)
//   s_i,z  = foot_height                flat-ground pseudo-measurement, optional (1 row)
// Each stance foot is one sequential update (feet are independent given the state), in Joseph
// form so that the covariance stays symmetric positive definite.
#include <array>

#include <Eigen/Core>

namespace qm::estimator {

inline constexpr int kStateDim = 18;
using StateVector = Eigen::Matrix<double, kStateDim, 1>;
using StateMatrix = Eigen::Matrix<double, kStateDim, kStateDim>;

// config/estimator.toml [process] and [measurement] (no table of its own: fields table_key).
struct FilterNoise {
  double process_accel_noise_density = 0.5;              // [m/s^2/sqrt(Hz)]
  double process_stance_foot_noise_density = 0.002;      // [m/sqrt(s)]
  double process_swing_foot_noise_density = 1.0;         // [m/sqrt(s)]
  double measurement_kinematic_position_stddev = 0.003;  // [m] per axis, relative foot position
  double measurement_kinematic_velocity_stddev = 0.03;   // [m/s] per axis, trunk velocity from a foot; <= 0 disables
  double measurement_foot_height_stddev = 0.005;         // [m]; <= 0 disables the flat-ground measurement
  double measurement_foot_height = 0.0265;               // [m] height of a stance foot centre (ground + radius)
};

class LegKinematicsKF {
 public:
  explicit LegKinematicsKF(const FilterNoise& noise = {}) : noise_(noise) { reset(); }

  // State and covariance set from scratch: feet s_i = p + r_i[i], velocity v.
  void initialize(const Eigen::Vector3d& p, const std::array<Eigen::Vector3d, 4>& r, double position_stddev,
                  double velocity_stddev, double foot_stddev, const Eigen::Vector3d& v = Eigen::Vector3d::Zero());
  void reset();

  // Advances by dt [s] with the world acceleration a (gravity included).
  void predict(double dt, const Eigen::Vector3d& a_world, const std::array<bool, 4>& stance);
  // One stance foot's measurements. Returns false (and changes nothing) if the innovation
  // covariance is not positive definite or a value is not finite.
  // velocity_stddev > 0 overrides noise.kinematic_velocity_stddev for this update (e.g. to
  // re-anchor the velocity after a gap in the input even where the measurement is disabled).
  bool update_foot(int foot, const Eigen::Vector3d& r_world, const Eigen::Vector3d& v_from_foot,
                   double velocity_stddev = 0.0);
  // Adds var * I to the velocity covariance (the IMU integration was interrupted).
  void inflate_velocity(double var);

  const StateVector& state() const { return x_; }
  const StateMatrix& covariance() const { return P_; }
  Eigen::Vector3d position() const { return x_.segment<3>(0); }
  Eigen::Vector3d velocity() const { return x_.segment<3>(3); }
  Eigen::Vector3d foot(int i) const { return x_.segment<3>(6 + 3 * i); }
  const FilterNoise& noise() const { return noise_; }

 private:
  FilterNoise noise_;
  StateVector x_;
  StateMatrix P_;
};

}  // namespace qm::estimator
