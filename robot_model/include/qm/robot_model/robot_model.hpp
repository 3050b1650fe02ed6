#pragma once
// qm::model::RobotModel — the rigid-body model of the Aliengo + Kinova robot for the controllers
// and the estimator, computed by MuJoCo (its own mjModel/mjData, never the simulator's).
//
// Usage: construct once (loads the MJCF, allocates everything), then per tick
//     model.update(state);          // everything below
//     model.mass_matrix(), model.bias(), model.ee_jacobian(), ...   (const references)
// update_kinematics(state) computes only the kinematic part (poses, Jacobians, Jdot*v, CoM,
// admittance coordinates) and the gravity vector g (cheap) for users that need no other
// dynamics (the estimator). Neither allocates.
//
// ---------------------------------------------------------------------------------------------
// CONVENTIONS (every quantity of this class)
//
// World frame: inertial, z up, gravity (0, 0, -9.81) (from the scene's <option>).
// Trunk frame: MuJoCo body `base` (robots/README.md): origin at the trunk box centre, x forward,
//   y left, z up. The IMU site coincides with it.
//
// Generalized velocity v (nv = 24), THE ORDER OF EVERY nv-VECTOR AND EVERY Jacobian COLUMN:
//   v[0:3]   trunk origin linear velocity, WORLD frame            (MuJoCo free joint qvel[0:3])
//   v[3:6]   trunk angular velocity, TRUNK (body) frame            (MuJoCo free joint qvel[3:6])
//   v[6:24]  joint velocities in the stack's joint order (qm/common/joint_order.hpp): 12 leg
//            joints RF, LF, RH, LH x HAA, HFE, KFE, then j2n6s300_joint_1..6.
// The mapping to MuJoCo's dof order is made by joint name at construction (it happens to be the
// identity for robots/aliengo_kinova.xml, but nothing relies on that).
// Generalized coordinates: trunk position (world), trunk orientation (unit quaternion, trunk
//   w.r.t. world), 18 joint angles in joint order. MuJoCo layout qpos (25) = x y z qw qx qy qz,
//   joints; see to_mujoco()/from_mujoco().
//
// Dynamics:  M(q) vdot + n(q, v) = tau_generalized (+ J^T F_ext), all in the v order above.
//   M    24x24 joint-space inertia (symmetric positive definite), incl. any MJCF armature.
//   n    bias: Coriolis + centrifugal + gravity (MuJoCo qfrc_bias).
//   g    gravity part of n alone (n at v = 0). Passive forces (joint damping, friction loss)
//        and contacts are NOT part of M, n or g.
// Jacobians (all w.r.t. v, rows WORLD-aligned):
//   6-row Jacobians are [linear (3); angular (3)]: linear = world velocity of the point,
//   angular = world angular velocity of the body. Foot Jacobians are 3 x nv (linear only).
//   Points: end-effector = site `end_effector`; feet = sites `<RF|LF|RH|LH>_foot` (foot sphere
//   centres); trunk = origin of body `base` (= trunk position above).
//   Jdot*v: d/dt(J(q) v) at constant v, i.e. the classical (not spatial) acceleration of the
//   point when vdot = 0: linear rows include the centripetal term w x (w x r).
// End-effector operational space (6-D, same [linear; angular] world-aligned rows):
//   Lambda = (J_e M^-1 J_e^T)^-1 (6x6 SPD; the floating base makes J_e full row rank).
//   ee_coriolis() = mu(q, v) * xdot = Lambda (J_e M^-1 (n - g) - Jdot_e v), the operational-space
//   Coriolis/centrifugal force at the current velocity (the mu_c * xdot term of docs/algorithm.md,
//   "Commanded force"; the standard dynamically consistent form; with a constant target
//   xdot_d = 0 and it drops out).
// Mass: total_mass() of the whole robot; com() its centre of mass, world frame.
//
// Admittance coordinates y (12; docs/algorithm.md, "Admittance coordinates"), order:
//   y[0:3]  trunk origin position x, y, z, world frame
//   y[3:6]  trunk roll, pitch, yaw: ZYX Euler angles, R = Rz(yaw) Ry(pitch) Rx(roll), world;
//           yaw, roll in (-pi, pi], pitch in [-pi/2, pi/2] (singular at |pitch| = pi/2)
//   y[6:12] the 6 arm joint angles
//   ydot = T v with T (12 x 24) = admittance_jacobian(): identity on the trunk linear and arm
//   columns, E^-1(roll, pitch) on the trunk angular (body-frame) columns, zero on the legs.
//   yddot = T vdot + Tdot v, Tdot v = admittance_bias(). A generalized force tau_y on the
//   admittance coordinates corresponds to tau_v = T^T tau_y (same power).
// ---------------------------------------------------------------------------------------------
#include <array>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "qm/common/joint_order.hpp"
#include "qm/common/robot_config.hpp"

struct mjModel_;
struct mjData_;

namespace qm::model {

inline constexpr int kNv = 6 + kNumJoints;  // 24
inline constexpr int kNq = 7 + kNumJoints;  // 25 (MuJoCo qpos layout)
inline constexpr int kNumAdmittance = 12;

using VectorNv = Eigen::Matrix<double, kNv, 1>;
using MatrixNv = Eigen::Matrix<double, kNv, kNv>;
using Matrix6Nv = Eigen::Matrix<double, 6, kNv>;
using Matrix3Nv = Eigen::Matrix<double, 3, kNv>;
using Vector6 = Eigen::Matrix<double, 6, 1>;
using Matrix6 = Eigen::Matrix<double, 6, 6>;
using JointVector = Eigen::Matrix<double, kNumJoints, 1>;
using VectorAdm = Eigen::Matrix<double, kNumAdmittance, 1>;
using MatrixAdmNv = Eigen::Matrix<double, kNumAdmittance, kNv>;
using VectorQ = Eigen::Matrix<double, kNq, 1>;

class ModelError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The robot's configuration and velocity in the stack's conventions (see the header comment):
// the content of BASE_STATE + ROBOT_STATE.
struct GeneralizedState {
  Eigen::Vector3d base_position = Eigen::Vector3d::Zero();               // world [m]
  Eigen::Quaterniond base_orientation = Eigen::Quaterniond::Identity();  // trunk w.r.t. world
  Eigen::Vector3d base_linear_velocity = Eigen::Vector3d::Zero();        // world [m/s]
  Eigen::Vector3d base_angular_velocity = Eigen::Vector3d::Zero();       // TRUNK frame [rad/s]
  JointVector q = JointVector::Zero();                                   // joint order [rad]
  JointVector qd = JointVector::Zero();                                  // [rad/s]

  VectorNv velocity() const;  // v in the order of the header comment
};

// The nominal standing configuration of config/robot.toml, at rest.
GeneralizedState standing_state(const NominalPose& pose);

class RobotModel {
 public:
  // Loads an MJCF file (robots/scene.xml, or robots/aliengo_kinova.xml). Throws ModelError
  // naming the file when it cannot be loaded or lacks a joint, site or body the stack needs.
  explicit RobotModel(const std::string& mjcf_path);
  ~RobotModel();
  RobotModel(const RobotModel&) = delete;
  RobotModel& operator=(const RobotModel&) = delete;

  // Full update: kinematics + dynamics + operational space. The quaternion is normalized here.
  // A call with the state of the last full update (bit for bit) does nothing: every output is a
  // function of the state alone, so nodes that share one model in a process (the admittance
  // and the WBC in qm_controller) pay for one update per tick.
  void update(const GeneralizedState& s);
  // Kinematics only: poses, Jacobians, Jdot*v, CoM, admittance coordinates, and g. The other
  // dynamic quantities (M, n, Lambda, ee_coriolis) keep their previous values. Also skipped
  // when the state is the last update's.
  void update_kinematics(const GeneralizedState& s);
  // Updates skipped because the state was the last one's (for tests and a process's counters).
  int64_t reused_updates() const { return reused_updates_; }

  // --- dynamics (valid after update) ---
  const MatrixNv& mass_matrix() const { return M_; }
  const VectorNv& bias() const { return n_; }
  const VectorNv& gravity() const { return g_; }  // also after update_kinematics
  const Matrix6& ee_lambda() const { return lambda_; }
  const Vector6& ee_coriolis() const { return mu_xdot_; }

  // --- kinematics (valid after update or update_kinematics) ---
  const Matrix6Nv& ee_jacobian() const { return J_ee_; }
  const Vector6& ee_jdot_v() const { return Jdv_ee_; }
  const Eigen::Vector3d& ee_position() const { return p_ee_; }
  const Eigen::Matrix3d& ee_rotation() const { return R_ee_; }  // site frame w.r.t. world
  Vector6 ee_velocity() const { return J_ee_ * v_; }            // [linear; angular], world

  const Matrix3Nv& foot_jacobian(int foot) const { return J_foot_[foot]; }
  const Eigen::Vector3d& foot_jdot_v(int foot) const { return Jdv_foot_[foot]; }
  const Eigen::Vector3d& foot_position(int foot) const { return p_foot_[foot]; }  // world

  const Matrix6Nv& trunk_jacobian() const { return J_trunk_; }
  const Vector6& trunk_jdot_v() const { return Jdv_trunk_; }

  double total_mass() const { return mass_; }
  const Eigen::Vector3d& com() const { return com_; }  // world

  const VectorAdm& admittance_position() const { return y_; }
  const VectorAdm& admittance_velocity() const { return ydot_; }
  const MatrixAdmNv& admittance_jacobian() const { return T_; }
  const VectorAdm& admittance_bias() const { return Tdot_v_; }

  const VectorNv& velocity() const { return v_; }

  // --- conversions (static: no model state involved) ---
  // ZYX Euler angles (roll, pitch, yaw) of a rotation, and back.
  static Eigen::Vector3d rpy_from_rotation(const Eigen::Matrix3d& R);
  static Eigen::Matrix3d rotation_from_rpy(const Eigen::Vector3d& rpy);
  // Trunk-frame angular velocity = E(rpy) * rpy_dot, and the inverse map.
  static Eigen::Matrix3d body_rate_from_rpy_rate(const Eigen::Vector3d& rpy);
  static Eigen::Matrix3d rpy_rate_from_body_rate(const Eigen::Vector3d& rpy);
  // Generalized state -> admittance coordinates and rates (y, ydot).
  static void to_admittance(const GeneralizedState& s, VectorAdm& y, VectorAdm& ydot);
  // Admittance coordinates and rates -> generalized state. The legs are not admittance
  // coordinates: their q, qd are taken from `legs` (its base and arm fields are ignored).
  static GeneralizedState from_admittance(const VectorAdm& y, const VectorAdm& ydot, const GeneralizedState& legs);

  // Generalized state <-> MuJoCo qpos/qvel of THIS model's layout (for tests and tools).
  void to_mujoco(const GeneralizedState& s, double* qpos, double* qvel) const;
  GeneralizedState from_mujoco(const double* qpos, const double* qvel) const;

  // The underlying MuJoCo model (read-only; e.g. to look up names).
  const mjModel_* mujoco_model() const { return m_; }

 private:
  void load_state(const GeneralizedState& s);
  void kinematics_at(const GeneralizedState& s);  // loads s, the kinematic steps; computed_ = kKinematics
  void compute_kinematics();                      // the steps below, in this order
  void compute_body_accelerations();
  void compute_end_effector();
  void compute_feet();
  void compute_trunk();
  void compute_gravity();
  void compute_admittance_coordinates();
  void compute_dynamics();
  void point_jdot_v(int body, const double* point, double* lin, double* ang) const;

  // Whether the outputs belong to last_: nothing yet, kinematics only, or everything.
  enum class Computed { kNothing, kKinematics, kAll };
  bool is_last_state(const GeneralizedState& s) const;

  mjModel_* m_ = nullptr;
  mjData_* d_ = nullptr;
  std::string path_;
  GeneralizedState last_;
  Computed computed_ = Computed::kNothing;
  int64_t reused_updates_ = 0;

  // Canonical index i (v order) -> MuJoCo dof / qpos address.
  std::array<int, kNv> dof_of_{};
  std::array<int, kNumJoints> qpos_of_joint_{};
  int base_body_ = -1, ee_site_ = -1, ee_body_ = -1, root_qpos_ = 0, root_dof_ = 0;
  std::array<int, kNumFeet> foot_site_{}, foot_body_{};

  // Scratch in MuJoCo layout (row-major), sized at construction.
  std::vector<double> jacp_, jacr_, fullM_, bias_mj_, cacc_, ee_rows_, minv_rows_;

  VectorNv v_ = VectorNv::Zero();
  MatrixNv M_ = MatrixNv::Identity();
  VectorNv n_ = VectorNv::Zero(), g_ = VectorNv::Zero();
  Matrix6Nv J_ee_ = Matrix6Nv::Zero(), J_trunk_ = Matrix6Nv::Zero();
  Vector6 Jdv_ee_ = Vector6::Zero(), Jdv_trunk_ = Vector6::Zero();
  std::array<Matrix3Nv, kNumFeet> J_foot_{};
  std::array<Eigen::Vector3d, kNumFeet> Jdv_foot_{}, p_foot_{};
  Eigen::Vector3d p_ee_ = Eigen::Vector3d::Zero(), com_ = Eigen::Vector3d::Zero();
  Eigen::Matrix3d R_ee_ = Eigen::Matrix3d::Identity();
  Matrix6 lambda_ = Matrix6::Identity();
  Vector6 mu_xdot_ = Vector6::Zero();
  double mass_ = 0;
  VectorAdm y_ = VectorAdm::Zero(), ydot_ = VectorAdm::Zero(), Tdot_v_ = VectorAdm::Zero();
  MatrixAdmNv T_ = MatrixAdmNv::Zero();
};

}  // namespace qm::model
