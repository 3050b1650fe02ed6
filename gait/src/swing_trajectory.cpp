#include "qm/gait/swing_trajectory.hpp"

#include <algorithm>

namespace qm::gait {

SwingPoint swing_point(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, double h, double T, double time_in) {
  const double tau = std::clamp(time_in / T, 0.0, 1.0);
  const double t2 = tau * tau, t3 = t2 * tau;
  const double s = t3 * (10.0 - 15.0 * tau + 6.0 * t2);
  const double ds = 30.0 * t2 * (1.0 - 2.0 * tau + t2);
  const double dds = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2);
  // Lift b = 64 w^3 with w = tau (1 - tau): b' = 192 w^2 w', b'' = 192 (2 w w'^2 + w^2 w''),
  // w' = 1 - 2 tau, w'' = -2.
  const double w = tau * (1.0 - tau), dw = 1.0 - 2.0 * tau;
  const double b = 64.0 * w * w * w, db = 192.0 * w * w * dw, ddb = 192.0 * (2.0 * w * dw * dw - 2.0 * w * w);
  const Eigen::Vector3d d = p1 - p0;
  const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  SwingPoint p;
  p.position = p0 + d * s + up * (h * b);
  p.velocity = (d * ds + up * (h * db)) / T;
  p.acceleration = (d * dds + up * (h * ddb)) / (T * T);
  return p;
}

}  // namespace qm::gait
