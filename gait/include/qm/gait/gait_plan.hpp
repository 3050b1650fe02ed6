#pragma once
// The gait schedule that the WBC, the estimator and the admittance share (docs/gait.md,
// "Schedule"): per foot, stance or swing and the time into and left of it, as a pure function of
// robot time and of the gait requests made so far. Nothing depends on when a request arrived,
// only on its utime, so every process that has seen the same requests computes the same
// schedule and lockstep runs stay bit-for-bit reproducible.
//
// Trot: diagonal pairs. With cycle phase phi = ((t - start) / period) mod 1 and the foot's
// offset o (RF, LH: 0; LF, RH: 0.5), the foot's local phase is (phi - o) mod 1; it is in stance
// for local phase < duty. duty > 0.5 gives both pairs a short double support at each switch,
// where the normal forces are handed over (force_cap below).
//
// Switches happen only at a touch-down of the running gait (phi = 0 or 0.5 for the trot), where
// with duty > 0.5 all four feet are on the ground; while standing a trot starts at the request's
// utime, with RF and LH stance first.
#include <array>
#include <cstdint>
#include <limits>
#include <vector>

namespace qm::gait {

inline constexpr int kFeet = 4;  // RF, LF, RH, LH
inline constexpr double kForever = std::numeric_limits<double>::infinity();

enum class GaitType : int8_t { kStand = 0, kTrot = 1 };
const char* gait_name(GaitType g);

// The diagonal pairs' phase offsets: RF, LF, RH, LH.
inline constexpr std::array<double, kFeet> kTrotOffset{0.0, 0.5, 0.5, 0.0};

struct FootPhase {
  bool stance = true;
  double time_in = kForever;    // since this stance or swing began [s]
  double time_left = kForever;  // until it ends [s] (kForever: nothing planned)
  double duration = kForever;   // of the current swing [s] (stance: kForever unless trotting)
  // Swing progress in [0, 1] (0 at lift-off); 0 in stance.
  double progress() const { return stance ? 0.0 : time_in / duration; }
};

struct GaitState {
  GaitType gait = GaitType::kStand;
  double period = 0;       // [s], 0 while standing
  double duty = 0;         // stance share of the cycle, 0 while standing
  double cycle_phase = 0;  // phi in [0, 1), 0 while standing
  std::array<FootPhase, kFeet> feet{};
};

class GaitPlan {
 public:
  GaitPlan();

  // Ask for `gait` from robot time `utime` on (trot: cycle `period` [s] > 0, stance share
  // `duty` in (0.5, 1): both pairs share a double support at each switch). It begins at the
  // first touch-down of the running gait at or after `utime` (at once while standing); returns
  // that time. A request replaces any that has not begun yet. A trot requested while trotting
  // keeps the running one (a new period starts after a stand).
  int64_t request(GaitType gait, double period, double duty, int64_t utime);

  // The schedule at `utime` (queries may go back to the start of the segment before the
  // running one).
  GaitState at(int64_t utime) const;
  // The gait running at `utime`.
  GaitType gait_at(int64_t utime) const;

 private:
  struct Segment {
    int64_t start = 0;  // [us]
    GaitType gait = GaitType::kStand;
    double period = 0;  // [s]
    double duty = 0;
  };
  int segment_at(int64_t utime) const;  // index of the segment running at utime
  // Next touch-down of any foot at or after utime within trot segment s [us].
  int64_t next_touchdown(const Segment& s, int64_t utime) const;
  // Local phase of `foot` in trot segment s at utime, in [0, 1).
  double local_phase(const Segment& s, int foot, int64_t utime) const;
  // The foot's phase within segment `index`; `look_back` / `look_ahead` allow the segments
  // before / after it to be consulted (a stance that spans a switch).
  FootPhase foot_phase(int index, int foot, int64_t utime, bool look_back = true, bool look_ahead = true) const;

  std::vector<Segment> segments_;  // by start; the first starts at the beginning of time
};

// The cap on a foot's normal force [N] that hands the load over without a step (docs/gait.md,
// "Force hand-over"): 0 at touch-down and lift-off, `full` once `ramp` [s] away from both,
// smooth (C1) in between.
double force_cap(const FootPhase& f, double full, double ramp);

}  // namespace qm::gait
