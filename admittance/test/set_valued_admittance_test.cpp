// The properties of the set-valued admittance (docs/algorithm.md, "Set-valued admittance"), one
// test each.
#include "qm/admittance/set_valued_admittance.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace qm::admittance {
namespace {

constexpr double kT = 0.001;
constexpr double kInf = std::numeric_limits<double>::infinity();

// The paper's arm gains (Sec. IV).
Gains paper_arm() {
  return {10, 30, 300, 5, 20000, 10, 5};
}

TEST(SetValuedAdmittance, EqualsTheUnboundedLawWhileInsideTheBounds) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> U(-1, 1);
  for (int trial = 0; trial < 20; ++trial) {
    Gains g = paper_arm();
    State bounded = initial_state(0.3, 0.0), unbounded = bounded;
    double q = 0.3, qd = 0;
    for (int k = 0; k < 2000; ++k) {
      q += 0.002 * std::sin(0.003 * k + trial);
      qd = 0.002 * std::cos(0.003 * k + trial) * 0.003 / kT;
      Inputs in{q, qd, 2.0 * U(rng), 0.5 * U(rng), -1e5, 1e5, 0.3, 0, 0};
      Outputs a = step(bounded, in, g, kT);
      in.lo = -kInf;
      in.hi = kInf;
      Outputs b = step(unbounded, in, g, kT);
      ASSERT_LT(std::abs(a.tau_free), 1e5) << "the test left the bounds";
      // Bit-identical: inside the bounds the projection is the identity.
      ASSERT_EQ(a.tau, b.tau);
      ASSERT_EQ(a.p, b.p);
      ASSERT_EQ(a.u, b.u);
      ASSERT_EQ(a.saturated, 0);
    }
  }
}

TEST(SetValuedAdmittance, TheDerivativeTermUsesTheMeasuredVelocity) {
  // Ds (p' - q') with q' the measured velocity, the one the WBC's tracking law uses: a correction
  // of the measured position (an estimator's, at a touch-down) moves tau by the stiffness terms
  // alone, not by Ds times the jump over T; a change of the measured velocity moves it by Ds.
  const Gains g = paper_arm();
  const double jump = 1e-4, dv = 0.01;
  State base = initial_state(0.2, 0.05);
  Inputs in{0.20005, 0.05, 1.0, 0.2, -kInf, kInf, 0.2, 0, 0};
  State s0 = base, s1 = base, s2 = base;
  const Outputs ref = step(s0, in, g, kT);
  Inputs jumped = in;
  jumped.q += jump;
  const Outputs a = step(s1, jumped, g, kT);
  EXPECT_NEAR(ref.tau_free - a.tau_free, (g.Ks + kT * g.Ls) * jump, 1e-9 * g.Ds / kT * jump);
  Inputs faster = in;
  faster.qd += dv;
  const Outputs b = step(s2, faster, g, kT);
  EXPECT_NEAR(ref.tau_free - b.tau_free, g.Ds * dv, 1e-9 * g.Ds * dv);
}

TEST(SetValuedAdmittance, TheBoundHoldsEveryTickForRandomAndExtremeInputs) {
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> U(-1, 1);
  std::uniform_real_distribution<double> E(-300, 300);  // exponents of extreme magnitudes
  Gains g = paper_arm();
  State s = initial_state(0, 0);
  for (int k = 0; k < 100000; ++k) {
    const bool extreme = k % 7 == 0;
    auto big = [&] { return extreme ? std::copysign(std::pow(10.0, E(rng) / 10.0), U(rng)) : 10 * U(rng); };
    double lo = -std::abs(big()), hi = std::abs(big());
    if (k % 11 == 0) lo = hi = big();  // a degenerate set
    if (lo > hi) std::swap(lo, hi);
    Inputs in{big(), big(), big(), big(), lo, hi, big(), big(), big()};
    Outputs o = step(s, in, g, kT);
    ASSERT_GE(o.tau, lo) << "tick " << k;
    ASSERT_LE(o.tau, hi) << "tick " << k;
  }
}

// A 1-DoF joint: inertia I, viscous friction b, an external torque; the admittance's bounded
// torque is applied (as the WBC would) and the measured torque fed back as tau_f.
struct Plant {
  double I = 0.3, b = 20.0;
  double q = 0, qd = 0;
  void advance(double tau, double tau_ext) {
    // Ten substeps per control period: the plant is continuous, the controller sampled.
    for (int i = 0; i < 10; ++i) {
      qd += (kT / 10) * (tau + tau_ext - b * qd) / I;
      q += (kT / 10) * qd;
    }
  }
};

struct Trace {
  std::vector<double> t, q, p, tau;
};

constexpr double kKimp = 300, kDimp = 3;  // impedance the end-effector law induces on the joint
constexpr double kLimit = 10;             // torque limit [N m]
constexpr double kPush = 15;              // external torque [N m], beyond the limit
constexpr double kPushStart = 0.5, kPushEnd = 2.5;

// Gains for the 1-DoF check, chosen for a well-damped unsaturated loop. With tight tracking and
// tau_f = applied torque the proxy loop is (Mo + I) p'' + (Do + Dimp + b) p' + (Ko + Kimp) p =
// tau_ext: zeta = (160 + 3 + 20) / (2 sqrt(600 * 10.3)) = 1.16. Tracking: Ms = I, Ks = 20000,
// Ds = 150 give zeta_track = 150 / (2 sqrt(20000 * 0.3)) = 0.97.
Gains damped() {
  return {10, 160, 300, 0.3, 20000, 150, 5};
}

Trace simulate(const Gains& g, bool free_proxy, double seconds = 8.0) {
  Plant plant;
  State s = initial_state(0, 0);
  Trace tr;
  double tau_applied = 0;
  for (int k = 0; k < int(seconds / kT); ++k) {
    const double t = k * kT;
    Inputs in;
    in.q = plant.q;
    in.qd = plant.qd;
    in.tau_d = -kKimp * plant.q - kDimp * plant.qd;  // q0 = 0
    in.tau_f = tau_applied;                          // the torque the joint measured
    in.lo = -kLimit;
    in.hi = kLimit;
    Outputs o = step(s, in, g, kT, free_proxy);
    tau_applied = o.tau;
    plant.advance(o.tau, (t >= kPushStart && t < kPushEnd) ? kPush : 0.0);
    tr.t.push_back(t);
    tr.q.push_back(plant.q);
    tr.p.push_back(o.p);
    tr.tau.push_back(o.tau);
  }
  return tr;
}

struct Response {
  double peak = 0;       // largest deviation while pushed
  double overshoot = 0;  // largest deviation past the target after release, fraction of peak
  int band_exits = 0;    // times the error left the +-2 % band after first entering it
  double settle = -1;    // time after release until it stays inside the band
  bool monotone = true;  // |error| never grows by more than the band after release
};

Response analyse(const Trace& tr) {
  Response r;
  std::size_t release = 0;
  for (std::size_t i = 0; i < tr.t.size(); ++i) {
    if (tr.t[i] < kPushEnd) r.peak = std::max(r.peak, std::abs(tr.q[i]));
    if (tr.t[i] < kPushEnd) release = i + 1;
  }
  const double band = 0.02 * r.peak;
  bool inside = false;
  double best = std::abs(tr.q[release]);
  std::size_t last_outside = release;
  for (std::size_t i = release; i < tr.t.size(); ++i) {
    double e = tr.q[i];
    r.overshoot = std::max(r.overshoot, -e / r.peak);  // pushed to +q: overshoot is q < 0
    if (std::abs(e) > best + band) r.monotone = false;
    best = std::min(best, std::abs(e));
    bool now_inside = std::abs(e) <= band;
    if (inside && !now_inside) ++r.band_exits;
    if (!now_inside) last_outside = i;
    inside = now_inside;
  }
  r.settle = tr.t[last_outside] - kPushEnd;
  return r;
}

TEST(SetValuedAdmittance, SaturatedPushReturnsMonotonicallyWhileTheFreeProxyWindsUp) {
  Trace ours = simulate(damped(), false);
  Trace free_proxy = simulate(damped(), true);
  Response a = analyse(ours), b = analyse(free_proxy);
  // The push saturated both for most of its 2 s.
  int saturated = 0;
  for (std::size_t i = 0; i < ours.t.size(); ++i) {
    if (ours.t[i] >= kPushStart && ours.t[i] < kPushEnd && std::abs(ours.tau[i]) >= kLimit) ++saturated;
  }
  EXPECT_GT(saturated, 1500);
  EXPECT_GT(a.peak, 0.1);
  RecordProperty("ours_overshoot", std::to_string(a.overshoot));
  RecordProperty("free_overshoot", std::to_string(b.overshoot));
  std::printf("peak %.4f rad; overshoot ours %.4f %%, free proxy %.2f %%; settle ours %.3f s\n", a.peak,
              100 * a.overshoot, 100 * b.overshoot, a.settle);
  EXPECT_TRUE(a.monotone);
  EXPECT_LE(a.overshoot, 0.02);  // never past the 2 % band on the other side
  EXPECT_EQ(a.band_exits, 0);
  EXPECT_LT(a.settle, 3.0);
  // Without the set-valued feedback the same gains wind up and overshoot by far more.
  EXPECT_GE(b.overshoot, 10 * std::max(a.overshoot, 0.01));
  for (double tau : ours.tau) ASSERT_LE(std::abs(tau), kLimit);
}

TEST(SetValuedAdmittance, NoWindUpWhileSaturated) {
  Trace ours = simulate(damped(), false), free_proxy = simulate(damped(), true);
  // While saturated the proxy is dragged to q* + tau / S, so |p - q| stays of the order of
  // |tau| / Ks (the spring of the tracking PID at the bound): bounded by 2 * limit / Ks.
  const double bound = 2 * kLimit / damped().Ks;
  double ours_max = 0, free_max = 0;
  for (std::size_t i = 0; i < ours.t.size(); ++i) {
    if (ours.t[i] < kPushStart + 0.1 || ours.t[i] >= kPushEnd) continue;
    ours_max = std::max(ours_max, std::abs(ours.p[i] - ours.q[i]));
    free_max = std::max(free_max, std::abs(free_proxy.p[i] - free_proxy.q[i]));
  }
  EXPECT_LE(ours_max, bound);
  EXPECT_GT(free_max, 100 * bound);  // the free proxy runs away from the joint
}

TEST(SetValuedAdmittance, TheLightlyDampedPaperGainsOvershootEvenWithTheOperator) {
  // Why the proxy damping is ours to choose: with the paper's Do = 30 the proxy loop has
  // zeta = (30 + 3 + 20) / (2 sqrt(600 * 10.3)) = 0.34 and rings after release.
  Gains g = damped();
  g.Do = 30;
  Response r = analyse(simulate(g, false));
  EXPECT_GT(r.overshoot, 0.05);
}

TEST(SetValuedAdmittance, TracksTheCommandedTorqueInSteadyState) {
  // Ko = 0 and tau_f = the applied torque: the proxy integrates tau_d - tau until they agree.
  // The joint pushes against a stiff environment (k_env), so a steady state exists.
  Gains g = damped();
  g.Ko = 0;
  // The integral term relaxes with time constant Ks / Ls = 4000 s, and while it does the proxy
  // creeps at Ls (tau - Ls a) / Ks^2, costing Do times that (1.6e-5 N m) of torque: leave it out
  // to see the steady state itself.
  g.Ls = 0;
  Plant plant;
  State s = initial_state(0, 0);
  const double k_env = 2000, tau_d = 8.0;
  double tau_applied = 0;
  Outputs o;
  for (int k = 0; k < 60000; ++k) {
    Inputs in{plant.q, plant.qd, tau_d, tau_applied, -kLimit, kLimit, 0, 0, 0};
    o = step(s, in, g, kT);
    tau_applied = o.tau;
    plant.advance(o.tau, -k_env * plant.q);
  }
  EXPECT_NEAR(o.tau, tau_d, 1e-6);
  EXPECT_NEAR(plant.q, tau_d / k_env, 1e-6);
}

}  // namespace
}  // namespace qm::admittance
