#pragma once
// The whole-body controller of docs/algorithm.md ("Hierarchical QP"; paper Table I, eq. 11-17) and
// the cI baseline, as two modes of one controller with the same gains.
//
// Decision variable xi = [vdot (24, v order of robot_model.hpp); F_st (3 per stance foot, world)].
// Levels, highest first (Table I's priority 1 is solved as 1a then 1b, so the equations of
// motion hold exactly even when a limit cannot be met):
//   1a floating-base equations of motion (top 6 rows, with the measured wrist wrench F_e);
//      stance feet not accelerating
//   1b leg and arm torque limits (eq. 15); friction pyramids with the controller's mu, normal
//      force >= 0 and <= the gait's cap (the load hand-over, docs/gait.md)
//   2  ours: the 12 admittance coordinates track the proxy (eq. 11):
//             yddot = u' + Ms^-1 Ds (u - ydot) + Ms^-1 Ks (p - y),  yddot = T vdot + Tdot v
//            except an arm proxy the admittance saturated on the applied torque: its joint
//            applies the bound
//      cI:   the trunk tracks its reference q0 (moving under velocity commands) by PD with the
//            same Ms, Ks, Ds (no proxy)
//      both: swing feet track their trajectory with kP, kD (eq. 16)
//   3a force, arm: the arm's joint-space dynamics give the arm part of tau (eq. 12b)
//   3b force, trunk: the stance wrench on the trunk equals the trunk part of tau (eq. 12a)
//      ours: tau = the bounded PROXY tau; cI: tau = the unbounded impedance command tau_d.
//      (Table I's priority 3 is split so that the trunk wrench cannot be bought with arm
//      accelerations where level 2 leaves them free, as it does in cI.)
//   4  regularization: small accelerations and forces (uniqueness)
// In mode cI, 3a comes before 2: cI has no arm task at level 2, and where two stance feet cannot
// turn the trunk about their support line, level 2 would otherwise swing the arm as a reaction
// wheel (slot() in the source says what was measured).
// Torques (eq. 17): tau_j = M_j vdot + n_j - J_st,j^T F_st - J_e,j^T F_e.
#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "qm/admittance/admittance_bank.hpp"
#include "qm/admittance/commanded_force.hpp"
#include "qm/common/config.hpp"
#include "qm/gait/locomotion_planner.hpp"
#include "qm/robot_model/robot_model.hpp"
#include "qm/wbc/hierarchical_qp.hpp"

namespace qm::wbc {

enum class Mode { kOurs, kCi };
Mode parse_mode(const std::string& text);  // "ours" | "ci"; throws ConfigError
const char* mode_name(Mode m);

// config/wbc.toml (its own table: [wbc]; config.hpp, naming rule) and config/admittance.toml.
struct WbcConfig {
  Mode mode = Mode::kOurs;                        // wbc.mode: "ours" | "ci"
  double mu = 0.1;                                // wbc.mu (required): friction coefficient the controller assumes
  std::array<double, kNumJoints> torque_limit{};  // legs from the robot, arm: limits.arm_torque_limit [N m]
  std::array<admittance::Gains, admittance::kNumCoordinates>
      tracking;                                                      // admittance.toml [gains.*]: Ms, Ks, Ds used here
  std::array<double, 6> impedance_stiffness{}, impedance_damping{};  // admittance.toml: cI's impedance command
  // admittance.toml bounds: with arm_limit_on = "applied_torque" an arm proxy saturated by the
  // admittance makes its joint apply that bound, arm_bound (ours; fill_tracking says why).
  bool saturated_arm_applies_bound = true;
  std::array<double, 6> arm_bound{};  // bounds.arm_torque_limit [N m]
  // admittance.joint_velocity_cutoff_hz and admittance.period: the joint velocities qm_wbc feeds
  // back pass the same low-pass as qm_admittance's (qm/common/joint_velocity_filter.hpp).
  double joint_velocity_cutoff_hz = 0, velocity_filter_period = 0.001;
  // The cutoff of the mode: the one above in ours, none in cI (its impedance acts on the wrist as
  // torque, a loop the filter's lag destabilizes: wbc_node.cpp's comment has the figures).
  double arm_velocity_cutoff_hz() const { return mode == Mode::kOurs ? joint_velocity_cutoff_hz : 0.0; }
  double swing_kp = 350, swing_kd = 37;  // swing.kp [1/s^2], swing.kd [1/s] (eq. 16)
  double regularization_weight = 1e-6;   // wbc.regularization_weight: level 4
  int failure_max_in_a_row = 5;          // QP failures in a row, then damping
  std::array<double, kNumJoints>
      failure_fallback_kd{};  // (required) damping added to the last valid command [N m s/rad]
  // gait.swing_height, gait.freeze_fraction, gait.ground_height,
  // gait.step_reach (docs/gait.md); the feet's nominal points are the node's, from
  // the model.
  gait::LocomotionConfig locomotion;
};

// From config/wbc.toml (mode, mu, limits, swing gains, failure policy) and
// config/admittance.toml (tracking gains and impedance, shared with the admittance), with the
// leg effort limits of the robot description. Bad values are refused naming them.
WbcConfig load_wbc_config(const Config& wbc, const Config& admittance,
                          const std::array<double, kNumJoints>& effort_limits);

struct WbcInputs {
  std::array<bool, kNumFeet> stance{true, true, true, true};
  // Cap on each stance foot's normal force [N] (the gait's hand-over at touch-down and lift-off,
  // docs/gait.md); the default never binds.
  std::array<double, kNumFeet> normal_force_cap{1e4, 1e4, 1e4, 1e4};
  model::Vector6 ee_wrench_world = model::Vector6::Zero();  // F_e at the end-effector point, world
  // ours: the PROXY outputs
  admittance::Vector12 p{}, u{}, u_dot{}, tau{};
  std::array<int8_t, admittance::kNumCoordinates> saturated{};  // PROXY's: -1 at lo, +1 at hi, 0 inside
  // cI: references
  admittance::Vector12 q0{};                              // trunk reference (first 6 used)
  admittance::Vector12 q0_velocity{}, q0_acceleration{};  // its rates (rpy rates for the angles)
  admittance::EndEffectorTarget ee_target;
  // swing feet: desired position, velocity, acceleration (world) for feet not in stance
  std::array<Eigen::Vector3d, kNumFeet> swing_position = zeros(), swing_velocity = zeros(),
                                        swing_acceleration = zeros();
  // Eigen's default constructor leaves values uninitialized; {} would not zero them.
  static std::array<Eigen::Vector3d, kNumFeet> zeros() {
    return {Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  }
};

struct WbcOutput {
  bool ok = false;
  std::array<double, kNumJoints> tau{};  // joint torques (eq. 17)
  model::VectorNv vdot = model::VectorNv::Zero();
  std::array<Eigen::Vector3d, kNumFeet> foot_force = WbcInputs::zeros();  // world [N], zero for swing feet
  model::Vector6 stance_wrench = model::Vector6::Zero();                  // J_st,b^T F_st
  // Ms_j (T v' + Tdot v)_j of each arm coordinate: the tracking force the solution realizes [N m]
  std::array<double, 6> arm_tracking_force{};
  admittance::Vector12 tau_d{};  // cI: the impedance command used (ours: unused)
  double solve_time_us = 0;
};

class WholeBodyController {
 public:
  explicit WholeBodyController(const WbcConfig& config);
  // `model` must be updated (RobotModel::update) with the current state. Does not allocate on
  // the heap after the first ticks (outside qpOASES, see hierarchical_qp.hpp).
  WbcOutput compute(const model::RobotModel& model, const WbcInputs& in);
  const HierarchicalQp& hqp() const { return hqp_; }
  const std::vector<Level>& levels() const { return *levels_; }  // of the last compute
  // The last compute's solution x = (vdot, the stance feet's forces), the columns of levels()
  // (level_rows.hpp says what each row got of it).
  const Eigen::VectorXd& solution() const { return *solution_; }
  const WbcConfig& config() const { return config_; }
  void set_mode(Mode m) { config_.mode = m; }

 private:
  struct Contacts;  // the stance feet of a tick and what the levels need of them
  // compute(), level by level (the header's comment lists them).
  static void find_contacts(const model::RobotModel& m, const WbcInputs& in, Contacts& c);
  void fill_dynamics(const model::RobotModel& m, const Contacts& c, std::vector<Level>& levels);
  void fill_limits(const model::RobotModel& m, const WbcInputs& in, const Contacts& c, std::vector<Level>& levels);
  void fill_tracking(const model::RobotModel& m, const WbcInputs& in, const Contacts& c, std::vector<Level>& levels);
  void apply_saturated_arm_bounds(const model::RobotModel& m, const WbcInputs& in, const Contacts& c,
                                  Task& track) const;
  void fill_swing_feet(const model::RobotModel& m, const WbcInputs& in, std::vector<Level>& levels);
  void fill_force_tracking(const model::RobotModel& m, const WbcInputs& in, const Contacts& c,
                           std::vector<Level>& levels, WbcOutput& out);
  void fill_regularization(std::vector<Level>& levels);
  static void read_solution(const model::RobotModel& m, const Contacts& c, const Eigen::VectorXd& xi, WbcOutput& out);

  WbcConfig config_;
  HierarchicalQp hqp_;
  // The levels with their tasks sized, for each mode and number of stance feet: made once and
  // filled every tick, so that neither a tick nor a change of the stance set allocates.
  std::array<std::array<std::vector<Level>, kNumFeet + 1>, 2> level_sets_;
  std::array<Eigen::VectorXd, kNumFeet + 1> xi_;  // the solution, per number of stance feet
  const std::vector<Level>* levels_ = nullptr;
  const Eigen::VectorXd* solution_ = &xi_[0];
};

}  // namespace qm::wbc
