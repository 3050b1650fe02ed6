#include "qm/gait/gait_plan.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace qm::gait {

const char* gait_name(GaitType g) {
  return g == GaitType::kTrot ? "trot" : "stand";
}

GaitPlan::GaitPlan() {
  segments_.push_back({std::numeric_limits<int64_t>::min(), GaitType::kStand, 0.0, 0.0});
}

double GaitPlan::local_phase(const Segment& s, int foot, int64_t utime) const {
  double phi = (utime - s.start) * 1e-6 / s.period - kTrotOffset[foot];
  return phi - std::floor(phi);
}

int64_t GaitPlan::next_touchdown(const Segment& s, int64_t utime) const {
  int64_t best = std::numeric_limits<int64_t>::max();
  for (int f = 0; f < kFeet; ++f) {
    const double local = local_phase(s, f, utime);
    // Time to the next local phase 0, rounded up to whole microseconds (0 if exactly there).
    const double to_next = local == 0.0 ? 0.0 : (1.0 - local) * s.period;
    best = std::min(best, utime + int64_t(std::ceil(to_next * 1e6 - 1e-6)));
  }
  return best;
}

int64_t GaitPlan::request(GaitType gait, double period, double duty, int64_t utime) {
  if (gait == GaitType::kTrot && !(period > 0 && std::isfinite(period))) {
    throw std::invalid_argument("trot period must be positive");
  }
  if (gait == GaitType::kTrot && !(duty > 0.5 && duty < 1.0)) {
    throw std::invalid_argument("trot duty must be in (0.5, 1): the pairs hand the load over in double support");
  }
  // Requests not begun yet are replaced.
  while (segments_.size() > 1 && segments_.back().start > utime) segments_.pop_back();
  const Segment& running = segments_.back();
  if (running.gait == gait) return running.start;
  const int64_t start = running.gait == GaitType::kTrot ? next_touchdown(running, utime) : utime;
  const bool trot = gait == GaitType::kTrot;
  segments_.push_back({start, gait, trot ? period : 0.0, trot ? duty : 0.0});
  // Keep the running segment and the one before it (at() may look back across one switch).
  while (segments_.size() > 3) segments_.erase(segments_.begin());
  return start;
}

int GaitPlan::segment_at(int64_t utime) const {
  int i = 0;
  while (i + 1 < int(segments_.size()) && segments_[i + 1].start <= utime) ++i;
  return i;
}

GaitType GaitPlan::gait_at(int64_t utime) const {
  return segments_[segment_at(utime)].gait;
}

FootPhase GaitPlan::foot_phase(int index, int foot, int64_t utime, bool look_back, bool look_ahead) const {
  const Segment& s = segments_[index];
  const bool has_next = index + 1 < int(segments_.size());
  const double to_next = has_next ? (segments_[index + 1].start - utime) * 1e-6 : kForever;
  const double since_start = s.start == std::numeric_limits<int64_t>::min() ? kForever : (utime - s.start) * 1e-6;
  FootPhase p;
  if (s.gait == GaitType::kStand) {
    p.stance = true;
    // In stance since the last touch-down of the trot before, if any.
    if (index > 0 && look_back) {
      const FootPhase before = foot_phase(index - 1, foot, s.start, true, false);
      p.time_in = since_start + (before.stance ? before.time_in : 0.0);
    }
    if (has_next && look_ahead) {
      // The trot that follows starts with every foot in stance: its lift-off is the end.
      const FootPhase after = foot_phase(index + 1, foot, segments_[index + 1].start, false, true);
      p.time_left = to_next + after.time_left;
    }
    return p;
  }
  const double local = local_phase(s, foot, utime);
  const double duty = s.duty;
  if (local < duty) {
    p.stance = true;
    p.time_in = local * s.period;
    // A stance that began before this trot did (the first one after a stand) began earlier.
    if (p.time_in > since_start) {
      p.time_in =
          index > 0 && look_back ? since_start + foot_phase(index - 1, foot, s.start, true, false).time_in : kForever;
    }
    p.time_left = (duty - local) * s.period;
    if (p.time_left > to_next) p.time_left = kForever;  // the stand that follows keeps it down
    p.duration = duty * s.period;
  } else {
    p.stance = false;
    p.time_in = (local - duty) * s.period;
    p.duration = (1.0 - duty) * s.period;
    p.time_left = p.duration - p.time_in;
  }
  return p;
}

GaitState GaitPlan::at(int64_t utime) const {
  const int index = segment_at(utime);
  const Segment& s = segments_[index];
  GaitState g;
  g.gait = s.gait;
  g.period = s.period;
  g.duty = s.duty;
  if (s.gait == GaitType::kTrot) {
    const double phi = (utime - s.start) * 1e-6 / s.period;
    g.cycle_phase = phi - std::floor(phi);
  }
  for (int f = 0; f < kFeet; ++f) g.feet[f] = foot_phase(index, f, utime);
  return g;
}

double force_cap(const FootPhase& f, double full, double ramp) {
  if (!f.stance) return 0.0;
  if (!(ramp > 0)) return full;
  const double x = std::min({f.time_in, f.time_left, ramp}) / ramp;  // in [0, 1]
  return full * x * x * (3.0 - 2.0 * x);                             // smoothstep: C1 at both ends
}

}  // namespace qm::gait
