#pragma once
// A first-order low-pass of N measured joint velocities, one per joint: qm_admittance and qm_wbc
// filter the arm's (the rule for its cutoff, and why only the arm's, are in config/admittance.toml,
// admittance.joint_velocity_cutoff_hz):
//     y[k] = y[k-1] + a (x[k] - y[k-1]),   a = 1 - exp(-2 pi fc T)
// the exact discretisation of 1 / (1 + s / (2 pi fc)) for a sample held over the period T.
// A velocity that is not finite passes through unchanged (the caller's check refuses it) and
// leaves that joint's filter as it was, so one bad sample cannot poison the ticks after it.
#include <array>
#include <cmath>
#include <cstddef>

namespace qm {

template <std::size_t N>
class JointVelocityFilter {
 public:
  // cutoff_hz = 0: no filter (every sample passes unchanged).
  JointVelocityFilter(double cutoff_hz, double period)
      : enabled_(cutoff_hz > 0), gain_(enabled_ ? 1.0 - std::exp(-2.0 * M_PI * cutoff_hz * period) : 1.0) {}

  double gain() const { return gain_; }  // a

  // Filters qd[first .. first + N) in place.
  template <class Vector>
  void apply(Vector& qd, std::size_t first = 0) {
    if (!enabled_) return;  // y + (x - y) is not always x in floating point
    for (std::size_t i = 0; i < N; ++i) {
      const double x = qd[first + i];
      if (!std::isfinite(x)) continue;
      y_[i] = started_[i] ? y_[i] + gain_ * (x - y_[i]) : x;
      started_[i] = true;
      qd[first + i] = y_[i];
    }
  }

 private:
  bool enabled_;
  double gain_;
  std::array<double, N> y_{};
  std::array<bool, N> started_{};
};

}  // namespace qm
