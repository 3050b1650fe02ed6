#include "qm/admittance/admittance_bank.hpp"

#include <cmath>
#include <fstream>
#include <iterator>
#include <gtest/gtest.h>

#include "qm/common/robot_config.hpp"
#include "qm/robot_model/robot_model.hpp"

namespace qm::admittance {
namespace {

const std::string kConfig = std::string(QM_SOURCE_DIR) + "/config/admittance.toml";

AdmittanceConfig shipped() {
  return load_admittance_config(Config::load(kConfig));
}

std::string refusal(const std::string& from, const std::string& to) {
  Config original = Config::load(kConfig);
  std::ifstream f(kConfig);
  std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  text.replace(at, from.size(), to);
  try {
    load_admittance_config(Config::parse(text, "admittance.toml"));
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

// Every coordinate at rest at 0.1 i, its reference there too, the stance carrying fz.
BankInputs at_rest(double fz = 268) {
  BankInputs in;
  for (int i = 0; i < kNumCoordinates; ++i) in.q[i] = in.q0[i] = 0.1 * i;
  in.fz = fz;
  return in;
}

TEST(AdmittanceBank, ShippedConfigLoads) {
  AdmittanceConfig c = shipped();
  EXPECT_DOUBLE_EQ(c.period, 0.001);
  EXPECT_DOUBLE_EQ(c.mu, 0.1);
  EXPECT_DOUBLE_EQ(c.gains[0].Do, 700);
  EXPECT_DOUBLE_EQ(c.gains[kFirstArmCoordinate + 1].Ko, 30);
  EXPECT_DOUBLE_EQ(c.arm_torque_limit[1], 20);
  EXPECT_EQ(c.arm_limit_on, ArmLimitOn::kAppliedTorque);
  EXPECT_DOUBLE_EQ(c.impedance_stiffness[0], 2000);
}

TEST(AdmittanceBank, TrackingInertiaIsTheModelsAndTheTrackingLoopIsCriticallyDamped) {
  // config/admittance.toml states Ms as the mass-matrix diagonal at the nominal pose, Ks and Ls as
  // the paper's ratios to it, and Ds as critical damping of the tracking loop the WBC imposes
  // (e'' + Ds/Ms e' + Ks/Ms e = 0); a change of the robot or of the pose must not leave them stale.
  AdmittanceConfig c = shipped();
  model::RobotModel m(std::string(QM_SOURCE_DIR) + "/robots/scene.xml");
  m.update(model::standing_state(load_nominal_pose(Config::load(std::string(QM_SOURCE_DIR) + "/config/robot.toml"))));
  for (int i = 0; i < kNumCoordinates; ++i) {
    const bool trunk = i < kFirstArmCoordinate;
    const int v = trunk ? i : 18 + (i - kFirstArmCoordinate);  // base dofs, then the arm's velocity indices
    const Gains& g = c.gains[i];
    EXPECT_NEAR(g.Ms, m.mass_matrix()(v, v), 0.005 * m.mass_matrix()(v, v)) << "coordinate " << i;
    EXPECT_NEAR(g.Ks / g.Ms, 4000.0, 1e-6 * 4000.0) << "coordinate " << i;
    EXPECT_NEAR(g.Ds / (2.0 * std::sqrt(g.Ks * g.Ms)), 1.0, 1e-4) << "coordinate " << i;
    EXPECT_NEAR(g.Ls / g.Ms, trunk ? 0.0 : 1.0, 1e-9) << "coordinate " << i;
    // No trunk proxy is lighter than the body it stands for: one would accelerate faster than
    // the body under a measured force, and its tracking force would push the body along with it.
    if (trunk) {
      EXPECT_GE(g.Mo, g.Ms) << "coordinate " << i;
    }
  }
  EXPECT_EQ(c.trunk_force_estimate, TrunkForceEstimate::kGravityAndWrist);
}

TEST(AdmittanceBank, TheJointVelocityFilterLagsTheFastestTrackingLoopByAtMostElevenDegrees) {
  // config/admittance.toml's rule: cutoff = 5 wn / (2 pi), wn = sqrt(Ks/Ms) of the fastest
  // coordinate it filters (the arm's), so that the filter's phase lag at wn is atan(1/5).
  AdmittanceConfig c = shipped();
  double wn = 0;
  for (int i = kFirstArmCoordinate; i < kNumCoordinates; ++i)
    wn = std::max(wn, std::sqrt(c.gains[i].Ks / c.gains[i].Ms));
  EXPECT_NEAR(c.joint_velocity_cutoff_hz, 5.0 * wn / (2.0 * M_PI), 0.05);
}

TEST(AdmittanceBank, BadConfigurationIsRefusedNamingTheValue) {
  EXPECT_EQ(refusal("trunk_z = [-400.0, 400.0]", "trunk_z = [900.0, 800.0]"),
            "admittance.toml: bounds.trunk_z: lower bound above upper bound");
  EXPECT_EQ(refusal("period = 0.001", "period = 0.0"), "admittance.toml: admittance.period: must be positive");
  EXPECT_EQ(
      refusal("joint_velocity_cutoff_hz = 50.3", "joint_velocity_cutoff_hz = 500.0"),
      "admittance.toml: admittance.joint_velocity_cutoff_hz: must be in [0, the Nyquist frequency 1 / (2 period))");
  EXPECT_EQ(
      refusal("Mo = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]\nDo = [41.0", "Mo = [1.0, -1.0, 1.0, 1.0, 1.0, 1.0]\nDo = [41.0"),
      "admittance.toml: gains.arm.Mo: must not be negative, got -1.000000");
  EXPECT_EQ(refusal("Ks = [370.8, 1296.0, 760.0, 102.0, 35.88, 2.32]\nDs = [11.726",
                    "Ks = [370.8, 1296.0, 760.0, 102.0, -5.0, 2.32]\nDs = [11.726"),
            "admittance.toml: gains.arm.Ks: must not be negative, got -5.000000");
  EXPECT_EQ(refusal("arm_torque_limit = [20.0,", "arm_torque_limit = [-20.0,"),
            "admittance.toml: bounds.arm_torque_limit: limits must not be negative");
  EXPECT_NE(refusal("trunk_force_estimate = \"gravity_and_wrist\"", "trunk_force_estimate = \"guess\"").find("guess"),
            std::string::npos);
  EXPECT_NE(refusal("arm_limit_on = \"applied_torque\"", "arm_limit_on = \"joint\"").find("bounds.arm_limit_on"),
            std::string::npos);
}

// ArmLimitOn::kAppliedTorque: an arm joint that holds 15 N m of gravity besides its tracking force
// may add at most 5 N m of tracking before the applied torque reaches the 20 N m limit; the proxy
// then says saturated, and its tau sits at the bound. On the tracking force alone (the paper's
// literal F) the same push is far from any bound.
TEST(AdmittanceBank, TheArmBoundIsOnTheAppliedTorqueWhenAskedTo) {
  const int j = kFirstArmCoordinate + 1;
  auto run = [&](ArmLimitOn on) {
    AdmittanceConfig c = shipped();
    c.arm_limit_on = on;
    BankState s;
    BankInputs in;
    in.fz = 268;
    BankOutputs out = step(c, s, in);  // the reset tick: no last tracking force yet
    EXPECT_DOUBLE_EQ(out.hi[j], 20.0);
    for (int k = 0; k < 200; ++k) {
      in.tau_d[j] = 30.0;               // the commanded force pushes the proxy on
      in.tau_f[j] = 15.0 + out.tau[j];  // measured = gravity + the tracking force applied
      out = step(c, s, in);
    }
    return out;
  };
  const BankOutputs applied = run(ArmLimitOn::kAppliedTorque);
  EXPECT_DOUBLE_EQ(applied.hi[j], 5.0);
  EXPECT_DOUBLE_EQ(applied.lo[j], -35.0);
  EXPECT_EQ(applied.saturated[j], 1);
  EXPECT_NEAR(applied.tau[j] + 15.0, 20.0, 1e-9);  // the applied torque at the limit
  const BankOutputs tracking = run(ArmLimitOn::kTrackingForce);
  EXPECT_DOUBLE_EQ(tracking.hi[j], 20.0);
  EXPECT_EQ(tracking.saturated[j], 0);
  EXPECT_LT(tracking.tau[j], 20.0);
  EXPECT_GT(tracking.tau[j] + 15.0, 20.0);  // ... while the robot would apply more than the limit
}

TEST(AdmittanceBank, WhileTheWbcHoldsASaturatedJointAtItsBoundTheRestFollowsTheRealizedTrackingForce) {
  // The closed loop of the WBC's part (WholeBodyController::apply_saturated_arm_bounds): while the
  // flag is set the joint applies exactly the limit, and the tracking force it realizes is the
  // limit less the rest. The rest (gravity, the push) changes under it. With the realized
  // tracking force the bound follows the rest; with the bank's own last output it would freeze
  // at the value it had when the joint saturated.
  const int j = kFirstArmCoordinate + 1;
  auto run = [&](bool use_realized) {
    AdmittanceConfig c = shipped();
    BankState s;
    BankInputs in;
    in.fz = 268;
    BankOutputs out = step(c, s, in);
    double applied = 0, realized = 0;
    for (int k = 0; k < 300; ++k) {
      const double rest = 15.0 - 0.02 * k;  // drifting from 15 to 9 N m
      in.tau_d[j] = 40.0;                   // asks for more than the limit throughout
      in.tau_f[j] = applied;                // what the last command applied
      in.has_arm_tracking_applied = use_realized && k > 0;
      in.arm_tracking_applied[1] = realized;
      out = step(c, s, in);
      // The WBC: a saturated joint applies the bound; otherwise it tracks out.tau.
      applied = out.saturated[j] != 0 ? out.saturated[j] * 20.0 : out.tau[j] + rest;
      realized = applied - rest;
    }
    return std::make_pair(out, 15.0 - 0.02 * 299);
  };
  const auto [followed, rest_now] = run(true);
  EXPECT_EQ(followed.saturated[j], 1);
  EXPECT_NEAR(followed.hi[j], 20.0 - (rest_now + 0.02), 1e-9);  // the rest one tick old
  const auto [frozen, unused] = run(false);
  EXPECT_LT(frozen.hi[j] - (20.0 - rest_now), -5.0);  // still near 20 - 15: stale by the 6 N m drift
}

TEST(AdmittanceBank, BoundsFollowTheStanceForce) {
  AdmittanceConfig c = shipped();
  Vector12 lo, hi;
  bounds(c, 268.5, lo, hi);
  EXPECT_DOUBLE_EQ(hi[0], 26.85);
  EXPECT_DOUBLE_EQ(lo[1], -26.85);
  EXPECT_DOUBLE_EQ(hi[2], 400.0);
  EXPECT_DOUBLE_EQ(lo[3], -100.0);
  EXPECT_DOUBLE_EQ(hi[kFirstArmCoordinate + 2], 20.0);
  bounds(c, -10.0, lo, hi);  // a foot pulling on the ground gives no friction, not a negative one
  EXPECT_DOUBLE_EQ(hi[0], 0.0);
  EXPECT_DOUBLE_EQ(lo[0], 0.0);
}

// The WBC's equations of motion carry the measured push on the hand, so the ground delivers the
// trunk's tracking force minus it: the friction bound on the ground is the bound on tau, shifted.
TEST(AdmittanceBank, TheTrunkFrictionBoundIsOnTheGroundForceWithTheMeasuredPush) {
  AdmittanceConfig c = shipped();
  BankState s;
  BankInputs in = at_rest(268.5);
  step(c, s, in);
  // 50 N forward and 10 N to the right on the trunk's rows, the proxy driven by them as tau_f
  // carries them (tau_d - tau_f = push).
  in.push_xy = {50.0, -10.0};
  in.tau_d[0] = 50.0;
  in.tau_d[1] = -10.0;
  BankOutputs out;
  for (int k = 0; k < 50; ++k) out = step(c, s, in);
  EXPECT_DOUBLE_EQ(out.lo[0], 50.0 - 26.85);
  EXPECT_DOUBLE_EQ(out.hi[0], 50.0 + 26.85);
  EXPECT_DOUBLE_EQ(out.lo[1], -10.0 - 26.85);
  EXPECT_DOUBLE_EQ(out.hi[1], -10.0 + 26.85);
  EXPECT_DOUBLE_EQ(out.hi[2], 400.0);  // z and the rotations keep their configured bounds
  // The coordinate at rest (q fixed): the proxy, pushed, asks for more tracking force than the
  // ground can add to the push, and sits on the bound with the ground force at mu fz.
  EXPECT_EQ(out.saturated[0], 1);
  EXPECT_NEAR(out.tau[0] - in.push_xy[0], 26.85, 1e-9);
  in.push_xy[0] = std::nan("");
  EXPECT_EQ(step(c, s, in).status, BankOutputs::Status::kHeld);
}

TEST(AdmittanceBank, InitializesAtTheMeasuredStateAndHoldsOnNonFiniteInput) {
  AdmittanceConfig c = shipped();
  BankState s;
  BankInputs in = at_rest();  // qd = 0
  BankOutputs first = step(c, s, in);
  EXPECT_EQ(first.status, BankOutputs::Status::kReset);
  for (int i = 0; i < kNumCoordinates; ++i) EXPECT_NEAR(first.p[i], in.q[i], 1e-12);
  in.tau_d[7] = 5.0;
  BankOutputs second = step(c, s, in);
  EXPECT_EQ(second.status, BankOutputs::Status::kOk);
  BankState before = s;
  BankInputs bad = in;
  bad.qd[3] = std::nan("");
  BankOutputs held = step(c, s, bad);
  EXPECT_EQ(held.status, BankOutputs::Status::kHeld);
  EXPECT_EQ(held.tau, second.tau);
  EXPECT_EQ(held.p, second.p);
  EXPECT_EQ(s.coordinate[7].p, before.coordinate[7].p);  // the state did not move
  bad = in;
  bad.fz = INFINITY;
  EXPECT_EQ(step(c, s, bad).status, BankOutputs::Status::kHeld);
  EXPECT_EQ(step(c, s, in).status, BankOutputs::Status::kOk);
}

TEST(AdmittanceBank, TrottingTheTrunksHorizontalProxiesRestartAtTheMeasuredPosition) {
  // trunk_xy_on_velocity: x and y step from p[k-1] = q[k-1] with no integral, so that their
  // tracking force answers the velocity error alone; every other coordinate steps as without it.
  AdmittanceConfig c = shipped();
  BankState s;
  BankInputs in = at_rest();
  step(c, s, in);
  for (int i = 0; i < kNumCoordinates; ++i) in.tau_d[i] = 3.0;  // the proxies leave the measurement
  for (int k = 0; k < 20; ++k) step(c, s, in);
  ASSERT_GT(std::abs(s.coordinate[0].p - s.coordinate[0].q_prev), 1e-6);
  BankState plain = s, on_velocity = s;
  for (int i = 0; i < kNumCoordinates; ++i) {
    in.q[i] += 1e-4;
    in.qd[i] = 0.1;
  }
  const BankOutputs a = step(c, plain, in);
  BankInputs trot = in;
  trot.trunk_xy_on_velocity = true;
  const BankOutputs b = step(c, on_velocity, trot);
  for (int i = 2; i < kNumCoordinates; ++i) {
    EXPECT_EQ(a.tau[i], b.tau[i]) << i;
    EXPECT_EQ(a.p[i], b.p[i]) << i;
  }
  for (int i = 0; i < 2; ++i) {
    State restarted = s.coordinate[i];
    restarted.p = restarted.q_prev;
    restarted.a = 0;
    Inputs x{in.q[i], in.qd[i], in.tau_d[i], in.tau_f[i], b.lo[i], b.hi[i], in.q0[i], in.dq0[i], in.ddq0[i]};
    const Outputs want = admittance::step(restarted, x, c.gains[i], c.period);
    EXPECT_EQ(b.tau[i], want.tau) << i;
    EXPECT_EQ(b.p[i], want.p) << i;
    EXPECT_EQ(b.u[i], want.u) << i;
    EXPECT_NE(a.p[i], b.p[i]) << i;
  }
}

TEST(AdmittanceBank, AnOverflowingFiniteInputIsHeldWithoutPoisoningTheState) {
  AdmittanceConfig c = shipped();
  BankState s;
  BankInputs in = at_rest();
  BankInputs bad = in;
  bad.q[3] = std::nan("");
  EXPECT_EQ(step(c, s, bad).status, BankOutputs::Status::kInvalid);  // nothing valid to repeat yet
  BankInputs huge = in;
  huge.q[7] = 1e305;  // finite, but a jump of q by 1e305 overflows (q - p) / T^2
  BankOutputs first = step(c, s, in);
  EXPECT_EQ(first.status, BankOutputs::Status::kReset);
  BankOutputs held = step(c, s, huge);
  EXPECT_EQ(held.status, BankOutputs::Status::kHeld);
  EXPECT_EQ(held.tau, first.tau);
  BankOutputs after = step(c, s, in);
  EXPECT_EQ(after.status, BankOutputs::Status::kOk);
  for (int i = 0; i < kNumCoordinates; ++i) {
    EXPECT_TRUE(std::isfinite(after.p[i]) && std::isfinite(after.tau[i])) << i;
    EXPECT_GE(after.tau[i], after.lo[i]);
    EXPECT_LE(after.tau[i], after.hi[i]);
  }
}

TEST(AdmittanceBank, UnknownKeysAreRefusedNamingFileAndKey) {
  EXPECT_EQ(refusal("period = 0.001", "perod = 0.001"),
            "admittance.toml: admittance.perod: unknown key (did you mean 'admittance.period'?)");
  EXPECT_EQ(refusal("[bounds]", "[bound]\ntrunk_z = [0.0, 1.0]\n[bounds]"),
            "admittance.toml: bound: unknown key (did you mean 'bounds'?)");
  EXPECT_EQ(refusal("[gains.arm]\n", "[gains.arm]\nMx = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]\n"),
            "admittance.toml: gains.arm.Mx: unknown key (did you mean 'gains.arm.Mo'?)");
}

}  // namespace
}  // namespace qm::admittance
