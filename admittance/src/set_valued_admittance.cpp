#include "qm/admittance/set_valued_admittance.hpp"

#include <algorithm>

namespace qm::admittance {

State initial_state(double q, double qd) {
  State s;
  s.p = q;
  s.u = qd;
  s.a = 0;
  s.q_prev = q;
  s.tau = 0;
  return s;
}

Outputs step(State& s, const Inputs& in, const Gains& g, double T, bool free_proxy) {
  // 1. free proxy step
  const double u_star =
      (g.Mo * s.u + T * (in.tau_d - in.tau_f + g.Mo * in.ddq0 + g.Do * in.dq0 - g.Ko * (s.p - in.q0))) /
      (g.Mo + T * g.Do + T * T * g.Ko);
  const double p_star = s.p + T * u_star;

  // 2. tracking torque affine in p
  const double K_hat = g.Ks + g.Ds / T + T * g.Ls;
  const double S = K_hat + g.Ms / (T * T);
  // The derivative term is Ds (p' - q'), q' the measured velocity: the one the WBC's tracking law
  // uses, so that tau is the force that law asks for (a backward difference of q would add every
  // correction of an estimated position, divided by T).
  const double phi_b = g.Ds * (s.p - in.q) / T + g.Ds * in.qd - g.Ls * s.a;
  const double phi_a = g.Ms * (in.q - s.p - T * s.u) / (T * T);
  const double q_star = in.q + (phi_b - phi_a) / S;

  // 3. projection onto F
  Outputs out;
  out.tau_free = S * (p_star - q_star);
  out.tau = std::clamp(out.tau_free, in.lo, in.hi);
  out.saturated = out.tau_free > in.hi ? 1 : (out.tau_free < in.lo ? -1 : 0);
  const double p = free_proxy ? p_star : q_star + out.tau / S;
  const double u = (p - s.p) / T;
  out.p = p;
  out.u = u;
  out.u_dot = (u - s.u) / T;

  s.a += T * (p - in.q);
  s.p = p;
  s.u = u;
  s.q_prev = in.q;
  s.tau = out.tau;
  return out;
}

}  // namespace qm::admittance
