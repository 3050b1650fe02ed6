#pragma once
// qm::estimator::BaseEstimator — trunk position/velocity and foot positions from the IMU and the
// leg kinematics (LegKinematicsKF), with IMU sample validation and stance detection. No LCM:
// qm_estimator (estimator_main.cpp) feeds it ROBOT_STATE / OPERATOR_CMD and publishes the result.
//
// Per step (one ROBOT_STATE):
//  1. IMU validation: a sample with a non-finite value, |f| > imu.max_acceleration,
//     |w| > imu.max_angular_velocity, a quaternion norm off 1 by more than
//     imu.quaternion_norm_tolerance, or an orientation more than imu.max_orientation_jump away
//     from the last accepted one is REJECTED: the step uses the last accepted sample instead
//     (zero-order hold), and the rejection is counted and its reason returned. After
//     imu.max_consecutive_rejections jump-only rejections in a row, the new orientation is
//     accepted (the reference itself was wrong, or the robot really turned).
//  2. Stance: from the gait of the latest OPERATOR_CMD (GAIT_STAND: all four feet; GAIT_TROT:
//     the diagonal pairs of trot_schedule below); with no gait known (no OPERATOR_CMD yet, or an
//     unknown gait), from the foot forces estimated from the leg joint torques,
//     F_i = J_i^-T (g_i - tau_i) (quasi-static leg), with hysteresis on its world z component.
//  3. Kalman predict with a = R f + g (corrected by the filter's theta and b), then one update
//     per stance foot and one of the stance feet's heights, each foot's height following its
//     estimated normal force (kalman_filter.hpp). theta and b are corrected only while all four
//     feet stand.
//  Non-finite joint data: predict only (counted). Lost samples (a step > timing.gap_dt): the
//  prediction bridges the gap with the legs' kinematic velocity change (EstimatorConfig::timing_gap_dt).
// Output orientation: the IMU's, corrected by the filter's estimate of its error (theta);
// angular velocity: the gyro's.
#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "qm/common/config.hpp"
#include "qm/common/joint_order.hpp"
#include "qm/estimator/kalman_filter.hpp"
#include "qm/robot_model/robot_model.hpp"

namespace qm::estimator {

// config/estimator.toml; its own table is [estimator], noise holds [process] and [measurement]
// (config.hpp, naming rule).
struct EstimatorConfig {
  std::string model;  // MJCF for the RobotModel (robots/scene.xml), resolved against the file's directory
  FilterNoise noise;
  // Initialization at the first valid sample: x, y given; z from the leg kinematics with all
  // feet at noise.measurement_foot_height (the robot starts standing on flat ground).
  Eigen::Vector2d initial_base_xy = Eigen::Vector2d::Zero();
  double initial_position_stddev = 0.005;  // [m]
  double initial_velocity_stddev = 0.05;   // [m/s]
  double initial_foot_stddev = 0.005;      // [m]
  // Radius of the sphere feet [m]: a stance foot rolls on the ground as its shank turns, so its
  // centre (the point the kinematics give) moves by w_shank x (0, 0, radius) without slipping.
  // The filter moves the stance feet so instead of taking them for fixed. 0: point feet.
  double foot_rolling_radius = 0.0;
  // The IMU's errors at start (the filter's theta and b, kalman_filter.hpp); 0 keeps one at 0.
  ImuErrorStddev initial_imu_error;
  // For this long after initialization [s] the stance feet's kinematic velocity is a measurement
  // (with this stddev) whatever measurement.kinematic_velocity_stddev says: the estimator may
  // start while the robot still settles, and a wrong initial velocity would otherwise last.
  double initial_kinematic_velocity_time = 1.0;
  double initial_kinematic_velocity_stddev = 0.02;
  // IMU sample validation.
  double imu_max_acceleration = 100.0;     // [m/s^2] norm of the specific force
  double imu_max_angular_velocity = 30.0;  // [rad/s]
  double imu_quaternion_norm_tolerance = 0.01;
  double imu_max_orientation_jump = 0.1;  // [rad] between consecutive samples
  int imu_max_consecutive_rejections = 200;
  // Foot-force contact fallback, world z component of F_i [N]; hysteresis on > off.
  double contact_force_on = 30.0;
  double contact_force_off = 15.0;
  // Steps longer than this [s] (a gap in the input) are clamped to it.
  double timing_max_dt = 0.05;
  // A step longer than timing_gap_dt [s] means samples were lost: the held IMU acceleration is wrong for
  // the gap. The prediction over a gap uses instead the change of the stance feet's kinematic
  // velocity across it (v_kin now - v_kin before the gap) / dt: exact for the trunk's own motion,
  // and blind to a slide of all feet at constant speed (the kinematics' bias cancels in the
  // difference, unlike a re-anchoring on v_kin itself). timing_gap_velocity_stddev^2 is added to the
  // velocity covariance. Counted as a time gap.
  double timing_gap_dt = 0.0015;
  double timing_gap_velocity_stddev = 0.02;
};

// Reads config/estimator.toml; every bad or missing value is refused naming file and key.
// Relative paths are resolved against the config file's directory.
EstimatorConfig load_estimator_config(const Config& c);

// kScheduled: the stance set is given with the command, tick by tick (qm_estimator passes the
// shared gait plan's, gait/gait_plan.hpp); kTrot: this estimator's own 50 % diagonal trot from
// period and phase (offline use and tests).
enum class Gait : int8_t { kUnknown = -1, kStand = 0, kTrot = 1, kScheduled = 2 };

struct GaitCommand {
  Gait gait = Gait::kUnknown;
  int64_t utime = 0;                                          // robot time the command refers to [us]
  double period = 0.5;                                        // full cycle [s]
  double phase_offset = 0;                                    // phase at utime, [0, 1)
  std::array<bool, kNumFeet> stance{true, true, true, true};  // kScheduled: the stance set
};

// Trot: phase in [0, 0.5) -> RF and LH in stance, [0.5, 1) -> LF and RH. (Assumption of this
// estimator until the gait generator defines its schedule; see the README.)
std::array<bool, kNumFeet> trot_schedule(const GaitCommand& g, int64_t utime);

struct EstimatorInput {
  int64_t utime = 0;  // [us]
  std::array<double, kNumJoints> q{}, qd{}, tau{};
  std::array<double, 4> imu_orientation_wxyz{1, 0, 0, 0};
  std::array<double, 3> imu_angular_velocity{}, imu_linear_acceleration{};
};

struct Estimate {
  bool valid = false;  // false until the first step with usable IMU and joint data
  int64_t utime = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();               // world
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  // trunk w.r.t. world
  Eigen::Vector3d linear_velocity = Eigen::Vector3d::Zero();        // world
  Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();       // trunk frame
  std::array<Eigen::Vector3d, kNumFeet> foot_position{};            // world
  std::array<bool, kNumFeet> contact{};
  std::array<Eigen::Vector3d, kNumFeet> foot_force{};  // fallback estimate, world [N]
  Eigen::Vector3d position_stddev = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity_stddev = Eigen::Vector3d::Zero();
};

enum class StanceSource { kGait, kFootForce };

struct StepReport {
  bool imu_rejected = false;
  const char* imu_reject_reason = "";  // static string
  bool joints_rejected = false;
  bool time_gap = false;
  StanceSource stance_source = StanceSource::kFootForce;
};

class BaseEstimator {
 public:
  explicit BaseEstimator(const EstimatorConfig& config);  // throws model::ModelError

  void set_gait(const GaitCommand& g) { gait_ = g; }
  // One step; returns what happened (the estimate is estimate()).
  StepReport step(const EstimatorInput& in);
  const Estimate& estimate() const { return est_; }
  const LegKinematicsKF& filter() const { return kf_; }
  const EstimatorConfig& config() const { return config_; }

 private:
  // step(), in its order (the header's comment numbers them).
  void accept_imu(const EstimatorInput& in, StepReport& rep);
  const char* check_imu(const EstimatorInput& in, Eigen::Quaterniond& q);  // why a sample is refused, or null
  static bool joints_finite(const EstimatorInput& in);
  void update_legs(const EstimatorInput& in);
  void contacts_from_force(const std::array<double, kNumJoints>& tau);
  std::array<bool, kNumFeet> stance_feet(int64_t utime, StepReport& rep) const;
  void initialize(int64_t utime);
  void filter(int64_t utime, bool joints_ok, const std::array<bool, kNumFeet>& stance, StepReport& rep);
  double step_dt(int64_t utime, StepReport& rep);
  Eigen::Vector3d rolling_velocity(int foot, const Eigen::Matrix3d& R) const;
  Eigen::Vector3d stance_velocity(bool joints_ok, const std::array<bool, kNumFeet>& stance, int& n_stance) const;
  void write_estimate(const std::array<bool, kNumFeet>& stance);

  EstimatorConfig config_;
  model::RobotModel model_;
  LegKinematicsKF kf_;
  GaitCommand gait_;
  Estimate est_;
  bool initialized_ = false;
  int64_t last_utime_ = 0;
  bool have_imu_ = false;
  Eigen::Quaterniond imu_q_ = Eigen::Quaterniond::Identity();
  Eigen::Vector3d imu_w_ = Eigen::Vector3d::Zero(), imu_f_ = Eigen::Vector3d::Zero();
  int consecutive_jump_rejections_ = 0;
  Eigen::Vector3d v_kin_prev_ = Eigen::Vector3d::Zero();
  bool have_v_kin_prev_ = false;
  int64_t init_utime_ = 0;
  std::array<bool, kNumFeet> force_contact_{};
  model::GeneralizedState kin_state_;
};

}  // namespace qm::estimator
