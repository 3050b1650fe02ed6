#include "qm/wbc/whole_body_controller.hpp"

#include <chrono>
#include <cmath>
#include <utility>

#include "qm/common/angles.hpp"

namespace qm::wbc {

using admittance::kFirstArmCoordinate;
using admittance::kNumCoordinates;
using model::kNv;

Mode parse_mode(const std::string& text) {
  if (text == "ours") return Mode::kOurs;
  if (text == "ci") return Mode::kCi;
  throw ConfigError("controller mode '" + text + "' is neither 'ours' nor 'ci'");
}

const char* mode_name(Mode m) {
  return m == Mode::kOurs ? "ours" : "ci";
}

WbcConfig load_wbc_config(const Config& wbc, const Config& adm, const std::array<double, kNumJoints>& effort) {
  WbcConfig c;
  if (wbc.has("wbc.mode")) {
    try {
      c.mode = parse_mode(wbc.get_string("wbc.mode"));
    } catch (const ConfigError& e) {
      wbc.fail("wbc.mode", e.what());
    }
  }
  c.mu = wbc.get_double("wbc.mu");
  if (!(c.mu > 0)) wbc.fail("wbc.mu", "must be positive");
  auto arm_limit = wbc.get_array<6>("limits.arm_torque_limit");
  for (int i = 0; i < kNumJoints; ++i) {
    c.torque_limit[i] = i < kFirstArmJoint ? effort[i] : std::min(effort[i], arm_limit[i - kFirstArmJoint]);
    if (!(c.torque_limit[i] > 0)) wbc.fail("limits.arm_torque_limit", "limits must be positive");
  }
  c.swing_kp = wbc.get_double("swing.kp", c.swing_kp);
  c.swing_kd = wbc.get_double("swing.kd", c.swing_kd);
  if (c.swing_kp < 0 || c.swing_kd < 0) wbc.fail("swing", "gains must not be negative");
  c.regularization_weight = wbc.get_double("wbc.regularization_weight", c.regularization_weight);
  if (!(c.regularization_weight > 0)) wbc.fail("wbc.regularization_weight", "must be positive");
  c.failure_max_in_a_row = int(wbc.get_int("failure.max_in_a_row", c.failure_max_in_a_row));
  if (c.failure_max_in_a_row < 1) wbc.fail("failure.max_in_a_row", "must be at least 1");
  auto kd = wbc.get_doubles("failure.fallback_kd", kNumJoints);
  for (int i = 0; i < kNumJoints; ++i) {
    if (kd[i] < 0) wbc.fail("failure.fallback_kd", "gains must not be negative");
    c.failure_fallback_kd[i] = kd[i];
  }
  gait::LocomotionConfig& g = c.locomotion;
  g.swing_height = wbc.get_double("gait.swing_height", g.swing_height);
  g.freeze_fraction = wbc.get_double("gait.freeze_fraction", g.freeze_fraction);
  g.ground_height = wbc.get_double("gait.ground_height", g.ground_height);
  g.foothold.reach = wbc.get_double("gait.step_reach", g.foothold.reach);
  if (!(g.swing_height >= 0 && g.swing_height < 0.3)) wbc.fail("gait.swing_height", "must be in [0, 0.3) m");
  if (!(g.freeze_fraction >= 0 && g.freeze_fraction < 1)) wbc.fail("gait.freeze_fraction", "must be in [0, 1)");
  if (!std::isfinite(g.ground_height)) wbc.fail("gait.ground_height", "must be finite");
  if (!(g.foothold.reach >= 0)) wbc.fail("gait.step_reach", "must not be negative");
  wbc.reject_unknown_keys();
  // The whole of admittance.toml, checked as qm_admittance checks it (unknown keys too): the WBC
  // takes the tracking gains and the impedance from it.
  admittance::AdmittanceConfig a = admittance::load_admittance_config(adm);
  c.tracking = a.gains;
  for (int i = 0; i < kNumCoordinates; ++i) {
    if (!(c.tracking[i].Ms > 0))
      adm.fail(i < 6 ? "gains.trunk.Ms" : "gains.arm.Ms", "the WBC divides by Ms: must be positive");
  }
  c.impedance_stiffness = a.impedance_stiffness;
  c.impedance_damping = a.impedance_damping;
  c.saturated_arm_applies_bound = a.arm_limit_on == admittance::ArmLimitOn::kAppliedTorque;
  c.arm_bound = a.arm_torque_limit;
  for (int i = 0; i < 6 && c.saturated_arm_applies_bound; ++i) {
    if (c.arm_bound[i] > c.torque_limit[kFirstArmJoint + i] + 1e-9)
      adm.fail("bounds.arm_torque_limit",
               "arm joint " + std::to_string(i + 1) + "'s bound " + std::to_string(c.arm_bound[i]) +
                   " N m is above the WBC's limit " + std::to_string(c.torque_limit[kFirstArmJoint + i]) +
                   " N m (limits.arm_torque_limit, the actuator's range): with arm_limit_on = \"applied_torque\" "
                   "the admittance would saturate at a torque the WBC cannot apply");
  }
  c.joint_velocity_cutoff_hz = a.joint_velocity_cutoff_hz;
  c.velocity_filter_period = a.period;
  // The trot's position loop is the admittance's too (both follow the same stepping reference).
  c.locomotion.position_loop = a.position_loop;
  return c;
}

namespace {

// Level and task indices of the hierarchy (see the header), in the order of mode ours.
enum LevelIndex { kDynamics, kLimits, kTracking, kArm, kTrunkWrench, kRegularization, kNumLevels };

// Where a level sits in the hierarchy of `mode`. In cI the arm's joint-space dynamics (the arm
// driven by the impedance command) come before the trunk PD: cI has no arm task at level 2, so
// the arm's accelerations are free there, and wherever the stance cannot produce the trunk's
// wrench (two feet on a line cannot turn the trunk about that line) the least squares drafted the
// arm as a reaction wheel; trotting, the arm spun and the robot fell within 3 s (measured). Where
// the stance can, both orders give the same solution.
int slot(Mode mode, LevelIndex i) {
  if (mode == Mode::kCi && i == kTracking) return kArm;
  if (mode == Mode::kCi && i == kArm) return kTracking;
  return i;
}

enum class Rows { kEquality, kInequality };

// Per stance foot: f_z >= 0, four pyramid faces, f_z <= the gait's cap.
constexpr int kFrictionRows = 6;

// A task sized once (see make_levels), its rows A x = b or C x <= d.
Task make_task(const char* name, int rows, int n, Rows kind = Rows::kEquality) {
  Task t;
  t.name = name;
  Eigen::MatrixXd& M = kind == Rows::kEquality ? t.A : t.C;
  Eigen::VectorXd& v = kind == Rows::kEquality ? t.b : t.d;
  M = Eigen::MatrixXd::Zero(rows, n);
  v = Eigen::VectorXd::Zero(rows);
  return t;
}

std::vector<Level> make_levels(Mode mode, int nc) {
  const int nf = 3 * nc, n = kNv + nf;
  std::vector<Level> levels(kNumLevels);
  levels[kDynamics].tasks = {make_task("floating_base_dynamics", 6, n), make_task("stance_feet_still", nf, n)};
  levels[kLimits].tasks = {make_task("torque_limits", 2 * kNumJoints, n, Rows::kInequality),
                           make_task("friction_pyramids", kFrictionRows * nc, n, Rows::kInequality)};
  levels[kTracking].tasks = {mode == Mode::kOurs ? make_task("proxy_tracking", kNumCoordinates, n)
                                                 : make_task("trunk_pd", 6, n)};
  for (int f = nc; f < kNumFeet; ++f) levels[kTracking].tasks.push_back(make_task("swing_foot", 3, n));
  levels[kArm].tasks = {make_task("arm_dynamics", 6, n)};
  levels[kTrunkWrench].tasks = {make_task("stance_wrench", 6, n)};
  levels[kRegularization].tasks = {make_task("regularization", n, n)};
  if (mode == Mode::kCi) std::swap(levels[kTracking], levels[kArm]);  // slot()
  return levels;
}

}  // namespace

WholeBodyController::WholeBodyController(const WbcConfig& config) : config_(config) {
  for (Mode mode : {Mode::kOurs, Mode::kCi})
    for (int nc = 0; nc <= kNumFeet; ++nc) level_sets_[int(mode)][nc] = make_levels(mode, nc);
  for (int nc = 0; nc <= kNumFeet; ++nc) xi_[nc] = Eigen::VectorXd::Zero(kNv + 3 * nc);
  levels_ = &level_sets_[int(config_.mode)][kNumFeet];
}

// What a tick needs of the stance feet: which they are (st[0 .. nc)), their Jacobians and
// J_dot v stacked (at most 12 rows: on the stack, laid out as a 3 nc x 24 matrix), and the
// generalized force of the measured wrist wrench, J_e^T F_e.
struct WholeBodyController::Contacts {
  std::array<int, kNumFeet> st{};
  int nc = 0;
  int nf = 0;  // 3 nc force variables
  int n = 0;   // kNv + nf variables
  Eigen::Matrix<double, Eigen::Dynamic, kNv, 0, 3 * kNumFeet, kNv> Jst;
  Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 3 * kNumFeet, 1> Jdv_st;
  model::VectorNv JeFe;
};

WbcOutput WholeBodyController::compute(const model::RobotModel& m, const WbcInputs& in) {
  const auto t0 = std::chrono::steady_clock::now();
  Contacts c;
  find_contacts(m, in, c);
  std::vector<Level>& levels = level_sets_[int(config_.mode)][c.nc];
  levels_ = &levels;
  fill_dynamics(m, c, levels);      // level 1a
  fill_limits(m, in, c, levels);    // level 1b
  fill_tracking(m, in, c, levels);  // level 2
  fill_swing_feet(m, in, levels);   // level 2
  WbcOutput out;
  fill_force_tracking(m, in, c, levels, out);  // levels 3a, 3b
  fill_regularization(levels);                 // level 4
  Eigen::VectorXd& xi = xi_[c.nc];
  solution_ = &xi;
  out.ok = hqp_.solve(levels, c.n, xi);
  if (out.ok) {
    read_solution(m, c, xi, out);
    const Eigen::Matrix<double, 6, 1> arm_yddot =
        m.admittance_jacobian().bottomRows<6>() * out.vdot + m.admittance_bias().tail<6>();
    for (int i = 0; i < 6; ++i) out.arm_tracking_force[i] = config_.tracking[kFirstArmCoordinate + i].Ms * arm_yddot[i];
  }
  out.solve_time_us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

void WholeBodyController::find_contacts(const model::RobotModel& m, const WbcInputs& in, Contacts& c) {
  for (int f = 0; f < kNumFeet; ++f)
    if (in.stance[f]) c.st[c.nc++] = f;
  c.nf = 3 * c.nc;
  c.n = kNv + c.nf;
  c.Jst.resize(c.nf, kNv);
  c.Jdv_st.resize(c.nf);
  for (int i = 0; i < c.nc; ++i) {
    c.Jst.middleRows<3>(3 * i) = m.foot_jacobian(c.st[i]);
    c.Jdv_st.segment<3>(3 * i) = m.foot_jdot_v(c.st[i]);
  }
  c.JeFe = m.ee_jacobian().transpose() * in.ee_wrench_world;
}

// Level 1a: the floating base's equations of motion (with the wrist wrench), the stance feet
// not accelerating. Table I's priority 1 is two levels: the equalities exactly (closed form),
// then the limits in their null space, so that a limit that cannot be met costs slack, never
// physics.
void WholeBodyController::fill_dynamics(const model::RobotModel& m, const Contacts& c, std::vector<Level>& levels) {
  const model::MatrixNv& M = m.mass_matrix();
  const model::VectorNv& nle = m.bias();
  Task& eom = levels[kDynamics].tasks[0];
  eom.A.setZero();
  eom.A.leftCols(kNv) = M.topRows<6>();
  eom.A.rightCols(c.nf) = -c.Jst.leftCols<6>().transpose();
  eom.b = -nle.head<6>() + c.JeFe.head<6>();
  Task& contact = levels[kDynamics].tasks[1];
  contact.A.setZero();
  contact.A.leftCols(kNv) = c.Jst;
  contact.b = -c.Jdv_st;
}

// Level 1b: joint torque limits (eq. 15), friction pyramids with normal force >= 0, and the
// gait's cap on the normal force.
void WholeBodyController::fill_limits(const model::RobotModel& m, const WbcInputs& in, const Contacts& c,
                                      std::vector<Level>& levels) {
  const model::MatrixNv& M = m.mass_matrix();
  const model::VectorNv& nle = m.bias();
  // C = [Tj; -Tj], d = [lim - offset; lim + offset]
  Task& limits = levels[kLimits].tasks[0];
  auto Tj = limits.C.topRows(kNumJoints);
  Tj.leftCols(kNv) = M.bottomRows<kNumJoints>();
  Tj.rightCols(c.nf) = -c.Jst.rightCols<kNumJoints>().transpose();
  limits.C.bottomRows(kNumJoints) = -Tj;
  const Eigen::Matrix<double, kNumJoints, 1> offset = nle.tail<kNumJoints>() - c.JeFe.tail<kNumJoints>();
  const Eigen::Map<const Eigen::Matrix<double, kNumJoints, 1>> lim(config_.torque_limit.data());
  limits.d.head(kNumJoints) = lim - offset;
  limits.d.tail(kNumJoints) = lim + offset;

  Task& friction = levels[kLimits].tasks[1];
  friction.C.setZero();
  friction.d.setZero();
  const double mu = config_.mu;
  for (int i = 0; i < c.nc; ++i) {
    Eigen::Matrix<double, kFrictionRows, 3> F;
    F << 0, 0, -1, 1, 0, -mu, -1, 0, -mu, 0, 1, -mu, 0, -1, -mu, 0, 0, 1;
    friction.C.block<kFrictionRows, 3>(kFrictionRows * i, kNv + 3 * i) = F;
    friction.d[kFrictionRows * i + kFrictionRows - 1] = in.normal_force_cap[c.st[i]];
  }
}

// Level 2: compliant tracking with the position: ours, the 12 admittance coordinates follow the
// proxy (eq. 11); cI, the trunk follows its reference by PD with the same gains.
void WholeBodyController::fill_tracking(const model::RobotModel& m, const WbcInputs& in, const Contacts& c,
                                        std::vector<Level>& levels) {
  const model::MatrixAdmNv& T = m.admittance_jacobian();
  const model::VectorAdm& y = m.admittance_position();
  const model::VectorAdm& ydot = m.admittance_velocity();
  const model::VectorAdm& Tdv = m.admittance_bias();
  const int rows = config_.mode == Mode::kOurs ? kNumCoordinates : 6;
  Task& track = levels[slot(config_.mode, kTracking)].tasks[0];
  track.A.setZero();
  track.A.leftCols(kNv) = T.topRows(rows);
  for (int i = 0; i < rows; ++i) {
    const admittance::Gains& g = config_.tracking[i];
    const bool angle = i >= 3 && i < 6;
    double a;
    if (config_.mode == Mode::kOurs) {
      const double e = angle ? wrap_angle(in.p[i] - y[i]) : in.p[i] - y[i];
      a = in.u_dot[i] + g.Ds / g.Ms * (in.u[i] - ydot[i]) + g.Ks / g.Ms * e;
    } else {
      const double e = angle ? wrap_angle(in.q0[i] - y[i]) : in.q0[i] - y[i];
      a = in.q0_acceleration[i] + g.Ks / g.Ms * e + g.Ds / g.Ms * (in.q0_velocity[i] - ydot[i]);
    }
    track.b[i] = a - Tdv[i];
  }
  if (config_.mode == Mode::kOurs && config_.saturated_arm_applies_bound) apply_saturated_arm_bounds(m, in, c, track);
}

// ours, bounds.arm_limit_on = "applied_torque": the admittance saturates an arm proxy when the
// joint's applied torque would pass its bound, and the paper's tau[k] is then the bound itself
// (the applied torque at the edge of F). The bank's bound rests on a one-tick-old estimate of the
// rest of the joint's torque (docs/algorithm.md, "What the arm's bound limits"), so tracking the
// saturated proxy applied up to 6 % less than the bound while the rest changed (ee_push_arm_limit,
// after the release: 9.40-9.90 of 10 N m on 19 flagged ticks, measured). A saturated joint's
// tracking row therefore asks for the bound as its applied torque (eq. 17's row of that joint),
// divided by the coordinate's Ms to keep the row in the tracking rows' units (accelerations).
void WholeBodyController::apply_saturated_arm_bounds(const model::RobotModel& m, const WbcInputs& in, const Contacts& c,
                                                     Task& track) const {
  const model::MatrixNv& M = m.mass_matrix();
  const model::VectorNv& nle = m.bias();
  for (int i = 0; i < 6; ++i) {
    const int side = in.saturated[kFirstArmCoordinate + i];
    if (side == 0) continue;
    const int v = kNv - 6 + i;  // arm joint i's velocity index; no stance foot moves with it
    const double bound =
        (side > 0 ? 1.0 : -1.0) * std::min(config_.arm_bound[i], config_.torque_limit[kFirstArmJoint + i]);
    const double ms = config_.tracking[kFirstArmCoordinate + i].Ms;
    track.A.row(kFirstArmCoordinate + i).setZero();
    track.A.row(kFirstArmCoordinate + i).head<kNv>() = M.row(v) / ms;
    track.b[kFirstArmCoordinate + i] = (bound - nle[v] + c.JeFe[v]) / ms;
  }
}

// Level 2, both modes: each swing foot follows its trajectory with kP, kD (eq. 16).
void WholeBodyController::fill_swing_feet(const model::RobotModel& m, const WbcInputs& in, std::vector<Level>& levels) {
  const model::VectorNv& v = m.velocity();
  int swing_task = 1;
  for (int f = 0; f < kNumFeet; ++f) {
    if (in.stance[f]) continue;
    Task& swing = levels[slot(config_.mode, kTracking)].tasks[swing_task++];
    swing.A.setZero();
    swing.A.leftCols(kNv) = m.foot_jacobian(f);
    const Eigen::Vector3d vf = m.foot_jacobian(f) * v;
    swing.b = in.swing_acceleration[f] + config_.swing_kd * (in.swing_velocity[f] - vf) +
              config_.swing_kp * (in.swing_position[f] - m.foot_position(f)) - m.foot_jdot_v(f);
  }
}

// Levels 3a, 3b: compliant tracking with the force tau_o, ours the bounded PROXY tau, cI the
// unbounded impedance command tau_d (kept in out). Priority 3 is 3a (the arm's joint-space
// dynamics) then 3b (the trunk wrench): where the arm's accelerations are still free (cI: no arm
// task at level 2) an equal-weight stack realized the trunk wrench through the arm's inertial
// coupling M_ba, swinging the arm against its torque limits (measured); in mode ours level 2
// fixes the arm, so this changes nothing there.
void WholeBodyController::fill_force_tracking(const model::RobotModel& m, const WbcInputs& in, const Contacts& c,
                                              std::vector<Level>& levels, WbcOutput& out) {
  admittance::Vector12 tau_o = in.tau;
  if (config_.mode == Mode::kCi) {
    out.tau_d = admittance::commanded_force(m, in.ee_target, config_.impedance_stiffness, config_.impedance_damping);
    tau_o = out.tau_d;
  }
  Task& base = levels[kTrunkWrench].tasks[0];
  base.A.setZero();
  base.A.rightCols(c.nf) = c.Jst.leftCols<6>().transpose();
  const Eigen::Vector3d rpy = m.admittance_position().segment<3>(3);
  const Eigen::Matrix3d E = model::RobotModel::body_rate_from_rpy_rate(rpy);
  const Eigen::Vector3d tau_rpy(tau_o[3], tau_o[4], tau_o[5]);
  base.b << tau_o[0], tau_o[1], tau_o[2], E.transpose().partialPivLu().solve(tau_rpy);
  const model::MatrixNv& M = m.mass_matrix();
  const model::VectorNv& nle = m.bias();
  Task& arm = levels[slot(config_.mode, kArm)].tasks[0];
  arm.A.setZero();
  arm.A.leftCols(kNv) = M.bottomRows<6>();
  for (int i = 0; i < 6; ++i) arm.b[i] = -nle[kNv - 6 + i] + c.JeFe[kNv - 6 + i] + tau_o[kFirstArmCoordinate + i];
}

// Level 4: small accelerations and forces (uniqueness).
void WholeBodyController::fill_regularization(std::vector<Level>& levels) {
  Task& reg = levels[kRegularization].tasks[0];
  reg.A.setIdentity();
  reg.weight = config_.regularization_weight;
}

// vdot, the stance forces and the torques of eq. 17 from the solution xi; not ok if a torque is
// not finite.
void WholeBodyController::read_solution(const model::RobotModel& m, const Contacts& c, const Eigen::VectorXd& xi,
                                        WbcOutput& out) {
  const model::MatrixNv& M = m.mass_matrix();
  const model::VectorNv& nle = m.bias();
  out.vdot = xi.head<kNv>();
  const Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 3 * kNumFeet, 1> F = xi.tail(c.nf);
  const Eigen::Matrix<double, kNumJoints, 1> tau = M.bottomRows<kNumJoints>() * out.vdot + nle.tail<kNumJoints>() -
                                                   c.Jst.rightCols<kNumJoints>().transpose() * F -
                                                   c.JeFe.tail<kNumJoints>();
  for (int i = 0; i < kNumJoints; ++i) out.tau[i] = tau[i];
  for (int i = 0; i < c.nc; ++i) out.foot_force[c.st[i]] = F.segment<3>(3 * i);
  out.stance_wrench = c.Jst.leftCols<6>().transpose() * F;
  out.ok = tau.allFinite();
}

}  // namespace qm::wbc
