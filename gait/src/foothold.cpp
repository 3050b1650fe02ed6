#include "qm/gait/foothold.hpp"

#include <algorithm>
#include <cmath>

namespace qm::gait {

Eigen::Vector3d foothold(const FootholdInputs& in, const FootholdGains& g) {
  // The hip's nominal point now and at touch-down, the heading turning at the commanded rate.
  const double yaw_td = in.trunk_yaw + in.yaw_rate_command * in.time_to_touchdown;
  const Eigen::Vector2d off(std::cos(yaw_td) * in.nominal_offset.x() - std::sin(yaw_td) * in.nominal_offset.y(),
                            std::sin(yaw_td) * in.nominal_offset.x() + std::cos(yaw_td) * in.nominal_offset.y());
  const Eigen::Vector2d v_cmd = in.velocity_command.head<2>();
  const Eigen::Vector2d v = in.velocity.head<2>();
  // The hip where the trunk will be at touch-down: carried by the measured velocity, so that a
  // trunk that is moving off its command is caught where it will be, not where it is.
  const Eigen::Vector2d hip_td = in.trunk_position.head<2>() + v * in.time_to_touchdown + off;
  // Commanded velocity of that point: the trunk's plus the turn's w x r.
  const Eigen::Vector2d v_hip = v_cmd + in.yaw_rate_command * Eigen::Vector2d(-off.y(), off.x());
  // The gain that stops a velocity error within one stance of a linear inverted pendulum of
  // height z_c: stepping k e ahead of the centre of mass, its velocity error at lift-off is
  // e (cosh(w T) - k w sinh(w T)), zero for k = 1 / (w tanh(w T)), w = sqrt(g / z_c).
  const double z_c = std::max(in.com.z() - in.ground_height, 0.05);
  const double w = std::sqrt(g.gravity / z_c);
  const double wT = w * in.stance_duration;
  const double k = wT > 1e-6 ? 1.0 / (w * std::tanh(wT)) : 1.0 / w;
  const Eigen::Vector2d correction = k * (v - v_cmd);
  const Eigen::Vector2d com_offset = (in.com - in.trunk_position).head<2>();
  // Everything that moves the foot off its nominal point, limited to what the leg can reach, in
  // the heading frame: the nearest point within the leg's horizontal reach (a disc) that does not
  // pass the trunk's midline, so that the feet of one end (left and right) cannot cross.
  const Eigen::Vector2d step = com_offset + 0.5 * in.stance_duration * v_hip + correction;
  const double c = std::cos(yaw_td), s = std::sin(yaw_td);
  Eigen::Vector2d step_h(c * step.x() + s * step.y(), -s * step.x() + c * step.y());
  // The exact projection onto the disc |step| <= reach cut by the midline: the disc's nearest
  // point if it is on this side of the midline, else the nearest point of the chord along it.
  const double inward = std::min(g.reach, std::abs(in.nominal_offset.y()));
  const double inward_sign = in.nominal_offset.y() >= 0 ? -1.0 : 1.0;  // heading-frame y toward the midline
  Eigen::Vector2d onto_disc = step_h;
  if (onto_disc.norm() > g.reach) onto_disc *= g.reach / onto_disc.norm();
  if (inward_sign * onto_disc.y() <= inward) {
    step_h = onto_disc;
  } else {
    const double along = std::sqrt(g.reach * g.reach - inward * inward);
    step_h = Eigen::Vector2d(std::clamp(step_h.x(), -along, along), inward_sign * inward);
  }
  const Eigen::Vector2d p = hip_td + Eigen::Vector2d(c * step_h.x() - s * step_h.y(), s * step_h.x() + c * step_h.y());
  return Eigen::Vector3d(p.x(), p.y(), in.ground_height);
}

}  // namespace qm::gait
