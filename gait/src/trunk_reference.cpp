#include "qm/gait/trunk_reference.hpp"

#include <cmath>

namespace qm::gait {

TrunkReference trunk_reference(const TrunkCommand& c, int64_t utime) {
  TrunkReference r;
  r.position = c.position;
  r.rpy = c.rpy;
  if (utime < c.utime) return r;  // before it takes effect: the pose, at rest
  // In double: the difference of two int64 utimes far apart would overflow.
  const double t = (double(utime) - double(c.utime)) * 1e-6;
  const double w = c.yaw_rate, th0 = c.rpy.z(), th = th0 + w * t;
  const double vx = c.velocity.x(), vy = c.velocity.y();
  // Integral of R(theta) v over [0, t] with theta = th0 + w s: int cos = (sin th - sin th0) / w,
  // int sin = (cos th0 - cos th) / w; their limits for w -> 0 are t cos th0, t sin th0.
  double ic, is;
  if (std::abs(w * t) > 1e-9) {
    ic = (std::sin(th) - std::sin(th0)) / w;
    is = (std::cos(th0) - std::cos(th)) / w;
  } else {
    ic = t * std::cos(th0);
    is = t * std::sin(th0);
  }
  r.position.x() += vx * ic - vy * is;
  r.position.y() += vx * is + vy * ic;
  r.rpy.z() = th;
  const double c_th = std::cos(th), s_th = std::sin(th);
  r.velocity = Eigen::Vector3d(vx * c_th - vy * s_th, vx * s_th + vy * c_th, 0.0);
  r.rpy_rate = Eigen::Vector3d(0.0, 0.0, w);
  r.acceleration = Eigen::Vector3d(-w * r.velocity.y(), w * r.velocity.x(), 0.0);
  return r;
}

TrunkCommand continue_with(const TrunkCommand& previous, int64_t utime, const Eigen::Vector2d& velocity,
                           double yaw_rate) {
  const TrunkReference r = trunk_reference(previous, utime);
  TrunkCommand c;
  c.utime = utime;
  c.position = r.position;
  c.rpy = r.rpy;
  c.velocity = velocity;
  c.yaw_rate = yaw_rate;
  return c;
}

// Each diagonal pair's step corrects gain_per_step of the error, and the velocity follows the
// placement about one step later: e[n+1] = e[n] - g e[n-1], critically damped at g = 1/4.
Eigen::Vector3d stepping_velocity(const TrunkReference& r, const Eigen::Vector3d& measured_position, double period,
                                  const PositionLoop& loop) {
  Eigen::Vector3d v = r.velocity;
  const double step = 0.5 * period;
  if (!(step > 0)) return v;
  Eigen::Vector2d correction = loop.gain_per_step / step * (r.position - measured_position).head<2>();
  const double n = correction.norm();
  if (n > loop.max_velocity) correction *= loop.max_velocity / n;
  v.head<2>() += correction;
  return v;
}

TrunkReference stepping_reference(TrunkReference r, const Eigen::Vector3d& measured_position,
                                  const Eigen::Vector3d& stepping_velocity) {
  r.position.head<2>() = measured_position.head<2>();
  r.velocity.head<2>() = stepping_velocity.head<2>();
  r.acceleration.head<2>().setZero();
  return r;
}

}  // namespace qm::gait
