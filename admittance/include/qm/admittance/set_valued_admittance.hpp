#pragma once
// The set-valued admittance of one coordinate, discretized by implicit Euler: docs/algorithm.md,
// "Set-valued admittance", which is the definition this code is held to (the paper's eq. 9-10
// mix two names for the proxy and have sign slips; that section says how this form differs).
//
// Per tick, with period T:
//   1. free proxy (admittance Mo(p''-ddq0) + Do(p'-dq0) + Ko(p-q0) = tau_d - tau_f, implicit in p)
//   2. the PID tracking torque tau(p) = Ms p'' + Ks (p-q) + Ds (p'-q') + Ls a, with q' the measured
//      velocity (the one the WBC's tracking law uses), is affine in p:
//      tau(p) = S (p - q*)
//   3. the set-valued feedback as a projection: tau = clamp(S (p* - q*), lo, hi), and the proxy
//      is dragged to p = q* + tau / S so that tau(p) = tau. This is what stops wind-up.
// A pure function of (state, inputs): no hidden state, trivially testable and replayable.
#include <cstdint>

namespace qm::admittance {

struct Gains {
  double Mo = 0, Do = 0, Ko = 0;          // proxy (admittance) inertia, damping, stiffness
  double Ms = 0, Ks = 0, Ds = 0, Ls = 0;  // tracking PID: acceleration feed-forward, P, D, I
};

struct State {
  double p = 0;       // proxy position p[k-1]
  double u = 0;       // proxy velocity u[k-1]
  double a = 0;       // integral of p - q, a[k-1]
  double q_prev = 0;  // measured coordinate q[k-1] (where a proxy on velocity restarts, admittance_bank.hpp)
  double tau = 0;     // output tau[k-1]
};

struct Inputs {
  double q = 0, qd = 0;              // measured coordinate and velocity, tick k
  double tau_d = 0, tau_f = 0;       // commanded and measured/estimated generalized force
  double lo = 0, hi = 0;             // the set F = [lo, hi]
  double q0 = 0, dq0 = 0, ddq0 = 0;  // reference trajectory
};

struct Outputs {
  double p = 0, u = 0, u_dot = 0;  // proxy position, velocity, acceleration (u[k]-u[k-1])/T
  double tau = 0;                  // bounded generalized force, lo <= tau <= hi
  double tau_free = 0;             // S (p* - q*): the force before the projection
  int8_t saturated = 0;            // -1 at lo, +1 at hi, 0 inside
};

// Initialization (docs/algorithm.md, "Set-valued admittance"): p = q, u = measured velocity, a = 0.
State initial_state(double q, double qd);

// One tick. `free_proxy` = true gives the comparison law without the set-valued feedback: the
// torque is clamped but the proxy keeps its free trajectory (p = p*), so it winds up.
Outputs step(State& state, const Inputs& in, const Gains& g, double T, bool free_proxy = false);

}  // namespace qm::admittance
