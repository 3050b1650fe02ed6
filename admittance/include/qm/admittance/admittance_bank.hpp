#pragma once
// The 12 admittance coordinates (docs/algorithm.md, "The bank of 12 coordinates and the set F"),
// each an independent set-valued admittance:
//   index 0..5   trunk x, y, z [m], roll, pitch, yaw [rad] (world frame, ZYX Euler)
//   index 6..11  arm joints 1..6 [rad]
// Generalized forces are [N] for x, y, z and [N m] for the rest. Bounds (the set F):
//   arm joint i:  [-tau_max_i, tau_max_i]
//   trunk x, y:   [-mu fz, mu fz], fz the z-component of the stance force on the trunk
//   trunk z, roll, pitch, yaw: constant, from configuration
#include <array>
#include <cstdint>
#include <string>

#include "qm/admittance/set_valued_admittance.hpp"
#include "qm/common/config.hpp"
#include "qm/gait/trunk_reference.hpp"

namespace qm::admittance {

inline constexpr int kNumCoordinates = 12;
inline constexpr int kFirstArmCoordinate = 6;
using Vector12 = std::array<double, kNumCoordinates>;

// Where the trunk's tau_f comes from (docs/algorithm.md, "The bank of 12 coordinates and the set
// F": the force on the trunk is not measurable, so it is 0 unless an estimate exists). tau_d
// includes gravity, so with kZero the trunk proxy is pushed by the robot's weight; kStance uses
// the stance wrench of the WBC's latest solution, the force the ground is asked to carry
// (falling back to kGravity before the first one); kGravity uses the model's generalized
// gravity, i.e. assumes the ground carries exactly the weight; kGravityAndWrist adds the wrench the
// wrist F/T sensor measures on the end-effector, through the end-effector's Jacobian (g - J_e^T F_e):
// the trunk rows then see the same external force the arm's joint torques already carry
// (docs/algorithm.md, "The bank of 12 coordinates and the set F", inputs).
enum class TrunkForceEstimate { kZero, kGravity, kStance, kGravityAndWrist };

// What an arm joint's bound [-tau_max, tau_max] limits. kTrackingForce: the coordinate's own
// tau, the PID's tracking force S (p - q*), which carries neither gravity nor the rest of the
// torque the WBC applies (the paper's literal set F). kAppliedTorque: the joint torque the robot
// applies; the bound on the tracking force is the limit minus the rest, the measured joint
// torque (tau_f) less the tracking force that produced it (the last tick's tau):
//   [-tau_max - r, tau_max - r],   r = tau_f[k] - tau[k-1]
// so that the proxy saturates exactly when the applied torque reaches its limit
// (docs/algorithm.md, "The bank of 12 coordinates and the set F").
enum class ArmLimitOn { kTrackingForce, kAppliedTorque };

// config/admittance.toml; its own tables are [admittance] and [bounds] (config.hpp, naming rule).
struct AdmittanceConfig {
  double period = 0.001;                     // admittance.period: T [s]
  std::array<Gains, kNumCoordinates> gains;  // [gains.trunk] and [gains.arm], one value per coordinate (required)
  std::array<double, 6> arm_torque_limit{};  // bounds.arm_torque_limit: tau_max per arm joint [N m] (required)
  ArmLimitOn arm_limit_on = ArmLimitOn::kAppliedTorque;  // bounds.arm_limit_on: "applied_torque", "tracking_force"
  double mu = 0.1;  // admittance.mu (required): friction coefficient the controller assumes
  // admittance.joint_velocity_cutoff_hz [Hz]: the low-pass of the measured joint velocities that
  // qm_admittance and qm_wbc feed back (qm/common/joint_velocity_filter.hpp); 0: unfiltered.
  double joint_velocity_cutoff_hz = 0;
  std::array<double, 4> trunk_lo{}, trunk_hi{};  // bounds.trunk_z [N], bounds.trunk_rotation [N m] (required)
  TrunkForceEstimate trunk_force_estimate = TrunkForceEstimate::kGravity;
  std::array<double, 6> impedance_stiffness{}, impedance_damping{};  // K_d, D_d (required)
  // trot.position_gain_per_step, trot.max_position_velocity: the trot's position loop, shared
  // with the WBC's foot placement (qm/gait/trunk_reference.hpp).
  gait::PositionLoop position_loop;
};

// Reads config/admittance.toml; refuses lo > hi, T <= 0, negative masses or gains, naming the
// value.
AdmittanceConfig load_admittance_config(const Config& c);

struct BankInputs {
  Vector12 q{}, qd{};            // measured coordinates and velocities
  Vector12 tau_d{}, tau_f{};     // commanded and measured / estimated generalized forces
  Vector12 q0{}, dq0{}, ddq0{};  // reference trajectory
  double fz = 0;                 // stance force z [N] for the trunk x/y bounds
  // The measured external force on the trunk's x and y rows [N] (the wrist's wrench through
  // J_e^T, when tau_f carries it): the ground delivers tau minus this, so the friction bound on
  // the ground is [-mu fz, mu fz] + push_xy on tau (bounds_on_the_ground).
  std::array<double, 2> push_xy{};
  // Trotting, the trunk's horizontal position is the feet's to regulate (docs/gait.md, "The
  // position, through the velocity"), and the reference is the measured position moving at the
  // velocity they step for. With this set, the trunk x and y proxies regulate that velocity only:
  // each tick starts from the proxy at the measured position (p[k-1] = q[k-1], no integral), so
  // the tracking force is the admittance's answer to the velocity error and carries no position
  // error of a proxy lagging the gait's sway (docs/algorithm.md, "Trotting: the trunk's
  // horizontal proxies on velocity").
  bool trunk_xy_on_velocity = false;
  // With ArmLimitOn::kAppliedTorque: the tracking force the WBC realized on each arm joint in the
  // previous tick (WBC_DEBUG arm_tracking_force of seq - 1), when it has one. The rest of the
  // applied torque is the measured torque less this; without it, less the bank's last output.
  bool has_arm_tracking_applied = false;
  std::array<double, 6> arm_tracking_applied{};
};

struct BankOutputs {
  Vector12 p{}, u{}, u_dot{}, tau{}, integral{};
  Vector12 lo{}, hi{};
  std::array<int8_t, kNumCoordinates> saturated{};
  // kHeld: an input or a result was not finite, the last valid output is repeated; kInvalid:
  // the same before any valid tick, so there is nothing to repeat (a consumer must not use it).
  enum class Status : int8_t { kOk = 0, kHeld = 1, kReset = 2, kInvalid = 3 } status = Status::kOk;
};

struct BankState {
  bool initialized = false;
  bool have_valid = false;  // at least one valid output exists
  std::array<State, kNumCoordinates> coordinate;
  BankOutputs last;  // repeated when an input is not finite
};

// The bounds of F for a stance force fz (negative fz counts as 0: no contact, no friction), with
// the arm's bounds on the tracking force.
void bounds(const AdmittanceConfig& c, double fz, Vector12& lo, Vector12& hi);

// With ArmLimitOn::kAppliedTorque: the arm bounds shifted by the rest of the applied torque,
// r = tau_f - tracking per arm coordinate (ArmLimitOn), `tracking` the tracking force behind the
// measured torque (per arm joint). The width stays 2 tau_max; a rest beyond the limit (gravity
// and the push alone ask more than tau_max) leaves a set without 0: the tracking force must then
// pull back.
void shift_arm_bounds_by_rest(const Vector12& tau_f, const std::array<double, 6>& tracking, Vector12& lo, Vector12& hi);

// Re-initializes to p = q, u = qd, a = 0 (start, or a mode change).
void reset(BankState& s, const Vector12& q, const Vector12& qd);

// One tick of all 12 coordinates: (state, inputs) -> (state, outputs). Initializes on the first
// call. A non-finite input, or a finite one so extreme that the step overflows, leaves the state
// untouched and repeats the last valid output with status kHeld (kInvalid before any).
BankOutputs step(const AdmittanceConfig& c, BankState& s, const BankInputs& in);

}  // namespace qm::admittance
