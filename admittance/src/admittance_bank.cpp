#include "qm/admittance/admittance_bank.hpp"

#include <algorithm>
#include <cmath>

namespace qm::admittance {

namespace {

Gains read_gains(const Config& c, const std::string& group, int i) {
  auto at = [&](const char* name) { return c.get_doubles("gains." + group + "." + name, 6)[i]; };
  Gains g{at("Mo"), at("Do"), at("Ko"), at("Ms"), at("Ks"), at("Ds"), at("Ls")};
  return g;
}

void check_gains(const Config& c, const std::string& group, const Gains& g) {
  const std::pair<const char*, double> named[] = {{"Mo", g.Mo}, {"Do", g.Do}, {"Ko", g.Ko}, {"Ms", g.Ms},
                                                  {"Ks", g.Ks}, {"Ds", g.Ds}, {"Ls", g.Ls}};
  for (const auto& [name, v] : named) {
    if (v < 0) c.fail("gains." + group + "." + name, "must not be negative, got " + std::to_string(v));
  }
  // The implicit step divides by Mo + T Do + T^2 Ko and by S = Ks + Ds/T + T Ls + Ms/T^2.
  if (g.Mo <= 0) c.fail("gains." + group + ".Mo", "the proxy mass must be positive");
  if (g.Ms + g.Ks + g.Ds + g.Ls <= 0) c.fail("gains." + group, "the tracking gains are all zero");
}

bool finite(const Vector12& v) {
  return std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
}

}  // namespace

AdmittanceConfig load_admittance_config(const Config& c) {
  AdmittanceConfig a;
  a.period = c.get_double("admittance.period", a.period);
  if (!(a.period > 0)) c.fail("admittance.period", "must be positive");
  a.mu = c.get_double("admittance.mu");
  if (a.mu < 0) c.fail("admittance.mu", "must not be negative");
  a.joint_velocity_cutoff_hz = c.get_double("admittance.joint_velocity_cutoff_hz", a.joint_velocity_cutoff_hz);
  if (!(a.joint_velocity_cutoff_hz >= 0 && a.joint_velocity_cutoff_hz < 0.5 / a.period))
    c.fail("admittance.joint_velocity_cutoff_hz", "must be in [0, the Nyquist frequency 1 / (2 period))");
  if (c.has("admittance.trunk_force_estimate")) {
    std::string est = c.get_string("admittance.trunk_force_estimate");
    if (est == "zero")
      a.trunk_force_estimate = TrunkForceEstimate::kZero;
    else if (est == "gravity")
      a.trunk_force_estimate = TrunkForceEstimate::kGravity;
    else if (est == "stance")
      a.trunk_force_estimate = TrunkForceEstimate::kStance;
    else if (est == "gravity_and_wrist")
      a.trunk_force_estimate = TrunkForceEstimate::kGravityAndWrist;
    else
      c.fail("admittance.trunk_force_estimate",
             "must be \"gravity_and_wrist\", \"stance\", \"gravity\" or \"zero\", got \"" + est + "\"");
  }

  for (int i = 0; i < 6; ++i) {
    a.gains[i] = read_gains(c, "trunk", i);
    a.gains[kFirstArmCoordinate + i] = read_gains(c, "arm", i);
  }
  for (int i = 0; i < 6; ++i) {
    check_gains(c, "trunk", a.gains[i]);
    check_gains(c, "arm", a.gains[kFirstArmCoordinate + i]);
  }
  a.arm_torque_limit = c.get_array<6>("bounds.arm_torque_limit");
  for (double t : a.arm_torque_limit) {
    if (!(t >= 0)) c.fail("bounds.arm_torque_limit", "limits must not be negative");
  }
  if (c.has("bounds.arm_limit_on")) {
    const std::string on = c.get_string("bounds.arm_limit_on");
    if (on == "tracking_force")
      a.arm_limit_on = ArmLimitOn::kTrackingForce;
    else if (on == "applied_torque")
      a.arm_limit_on = ArmLimitOn::kAppliedTorque;
    else
      c.fail("bounds.arm_limit_on", "must be \"applied_torque\" or \"tracking_force\", got \"" + on + "\"");
  }
  auto z = c.get_array<2>("bounds.trunk_z");
  auto r = c.get_array<2>("bounds.trunk_rotation");
  if (z[0] > z[1]) c.fail("bounds.trunk_z", "lower bound above upper bound");
  if (r[0] > r[1]) c.fail("bounds.trunk_rotation", "lower bound above upper bound");
  a.trunk_lo = {z[0], r[0], r[0], r[0]};
  a.trunk_hi = {z[1], r[1], r[1], r[1]};
  a.impedance_stiffness = c.get_array<6>("impedance.stiffness");
  a.impedance_damping = c.get_array<6>("impedance.damping");
  for (int i = 0; i < 6; ++i) {
    if (a.impedance_stiffness[i] < 0) c.fail("impedance.stiffness", "must not be negative");
    if (a.impedance_damping[i] < 0) c.fail("impedance.damping", "must not be negative");
  }
  gait::PositionLoop& loop = a.position_loop;
  loop.gain_per_step = c.get_double("trot.position_gain_per_step", loop.gain_per_step);
  loop.max_velocity = c.get_double("trot.max_position_velocity", loop.max_velocity);
  if (!(loop.gain_per_step >= 0 && loop.gain_per_step <= 1)) c.fail("trot.position_gain_per_step", "must be in [0, 1]");
  if (!(loop.max_velocity >= 0)) c.fail("trot.max_position_velocity", "must not be negative");
  c.reject_unknown_keys();
  return a;
}

void bounds(const AdmittanceConfig& c, double fz, Vector12& lo, Vector12& hi) {
  const double f = c.mu * std::max(fz, 0.0);
  lo[0] = lo[1] = -f;
  hi[0] = hi[1] = f;
  for (int i = 0; i < 4; ++i) {
    lo[2 + i] = c.trunk_lo[i];
    hi[2 + i] = c.trunk_hi[i];
  }
  for (int i = 0; i < 6; ++i) {
    lo[kFirstArmCoordinate + i] = -c.arm_torque_limit[i];
    hi[kFirstArmCoordinate + i] = c.arm_torque_limit[i];
  }
}

void shift_arm_bounds_by_rest(const Vector12& tau_f, const std::array<double, 6>& tracking, Vector12& lo,
                              Vector12& hi) {
  for (int i = kFirstArmCoordinate; i < kNumCoordinates; ++i) {
    const double rest = tau_f[i] - tracking[i - kFirstArmCoordinate];
    lo[i] -= rest;
    hi[i] -= rest;
  }
}

void reset(BankState& s, const Vector12& q, const Vector12& qd) {
  for (int i = 0; i < kNumCoordinates; ++i) s.coordinate[i] = initial_state(q[i], qd[i]);
  s.initialized = true;
}

BankOutputs step(const AdmittanceConfig& c, BankState& s, const BankInputs& in) {
  const bool ok = finite(in.q) && finite(in.qd) && finite(in.tau_d) && finite(in.tau_f) && finite(in.q0) &&
                  finite(in.dq0) && finite(in.ddq0) && std::isfinite(in.fz) && std::isfinite(in.push_xy[0]) &&
                  std::isfinite(in.push_xy[1]);
  auto hold = [&] {
    BankOutputs held = s.last;
    held.status = s.have_valid ? BankOutputs::Status::kHeld : BankOutputs::Status::kInvalid;
    return held;
  };
  if (!ok) return hold();
  const BankState before = s;
  BankOutputs out;
  out.status = BankOutputs::Status::kOk;
  if (!s.initialized) {
    reset(s, in.q, in.qd);
    out.status = BankOutputs::Status::kReset;
  }
  bounds(c, in.fz, out.lo, out.hi);
  for (int i = 0; i < 2; ++i) {
    out.lo[i] += in.push_xy[i];
    out.hi[i] += in.push_xy[i];
  }
  // The rest needs the tracking force behind this tick's measured torque: the one the WBC realized,
  // else the last valid output, which the WBC tracked whether or not the bank is reset now (a
  // reset moves p, not the robot). While a joint is saturated the WBC applies its bound instead of
  // tracking it (WholeBodyController::apply_saturated_arm_bounds), and the measured torque less
  // the last output would then be the last rest again, frozen for as long as the joint stays there.
  if (c.arm_limit_on == ArmLimitOn::kAppliedTorque && (s.have_valid || in.has_arm_tracking_applied)) {
    std::array<double, 6> tracking;
    for (int i = 0; i < 6; ++i)
      tracking[i] = in.has_arm_tracking_applied ? in.arm_tracking_applied[i] : s.last.tau[kFirstArmCoordinate + i];
    shift_arm_bounds_by_rest(in.tau_f, tracking, out.lo, out.hi);
  }
  if (in.trunk_xy_on_velocity) {
    for (int i = 0; i < 2; ++i) {
      s.coordinate[i].p = s.coordinate[i].q_prev;
      s.coordinate[i].a = 0;
    }
  }
  for (int i = 0; i < kNumCoordinates; ++i) {
    Inputs x{in.q[i], in.qd[i], in.tau_d[i], in.tau_f[i], out.lo[i], out.hi[i], in.q0[i], in.dq0[i], in.ddq0[i]};
    Outputs o = admittance::step(s.coordinate[i], x, c.gains[i], c.period);
    out.p[i] = o.p;
    out.u[i] = o.u;
    out.u_dot[i] = o.u_dot;
    out.tau[i] = o.tau;
    out.saturated[i] = o.saturated;
    out.integral[i] = s.coordinate[i].a;
  }
  if (!(finite(out.p) && finite(out.u) && finite(out.u_dot) && finite(out.tau) && finite(out.integral))) {
    s = before;  // an overflow must not poison the state
    return hold();
  }
  s.last = out;
  s.have_valid = true;
  return out;
}

}  // namespace qm::admittance
