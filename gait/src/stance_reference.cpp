#include "qm/gait/stance_reference.hpp"

namespace qm::gait {

TrunkReference StanceReference::update(const TrunkReference& commanded, const GaitState& gait,
                                       const Eigen::Vector3d& measured, int64_t utime) {
  const bool finite = measured.allFinite();
  if (gait.gait == GaitType::kTrot) {
    trotting_ = true;
    blending_ = false;
    last_period_ = gait.period;
    if (!finite) return commanded;
    return stepping_reference(commanded, measured, stepping_velocity(commanded, measured, gait.period, loop_));
  }
  if (trotting_) {  // the first tick of a stand after a trot
    trotting_ = false;
    const double k = last_period_ > 0 ? loop_.gain_per_step / (0.5 * last_period_) : 0.0;
    if (finite && k > 0) {
      blending_ = true;
      offset_ = (measured - commanded.position).head<2>();
      blend_start_ = utime;
      blend_duration_ = 1.0 / k;
    }
  }
  if (!blending_) return commanded;
  const double tau = (double(utime) - double(blend_start_)) * 1e-6 / blend_duration_;
  if (tau >= 1.0) {
    blending_ = false;
    return commanded;
  }
  // s(tau) = 1 - (3 tau^2 - 2 tau^3): from 1 to 0 with zero slope at both ends.
  const double s = 1.0 - tau * tau * (3.0 - 2.0 * tau);
  const double ds = -6.0 * tau * (1.0 - tau) / blend_duration_;
  TrunkReference r = commanded;
  r.position.head<2>() += s * offset_;
  r.velocity.head<2>() += ds * offset_;
  return r;
}

}  // namespace qm::gait
