// The excitation trajectory: starts and ends at rest at the centre, stays inside the limits,
// its velocity and acceleration are the derivatives of its position, and the sweeps run both
// ways at constant velocity.
#include <cmath>
#include <limits>
#include <gtest/gtest.h>

#include "qm/identification/excitation.hpp"

namespace qm::ident {
namespace {

ExcitationConfig config() {
  ExcitationConfig e;
  for (int j = 0; j < kNumJoints; ++j) {
    e.center[j] = 0.1 * j;
    e.amplitude[j] = 0.4;
    e.lower[j] = e.center[j] - 0.6;
    e.upper[j] = e.center[j] + 0.7;
  }
  e.amplitude[5] = 0;  // not excited by the Fourier phase
  return e;
}

TEST(Excitation, StartsAndEndsAtRestAndStaysInRange) {
  const ExcitationTrajectory tr(config());
  const TrajectorySample s0 = tr.sample(0.0), s1 = tr.sample(tr.duration());
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_NEAR(s0.q[j], 0.1 * j, 1e-12);
    EXPECT_NEAR(s0.qd[j], 0, 1e-12);
    EXPECT_NEAR(s1.q[j], 0.1 * j, 1e-9);
    EXPECT_NEAR(s1.qd[j], 0, 1e-9);
  }
  for (double t = 0; t < tr.duration(); t += 0.001) {
    const TrajectorySample s = tr.sample(t);
    for (int j = 0; j < kNumJoints; ++j) {
      ASSERT_GE(s.q[j], tr.config().lower[j] - 1e-9) << "joint " << j << " t " << t;
      ASSERT_LE(s.q[j], tr.config().upper[j] + 1e-9) << "joint " << j << " t " << t;
    }
  }
}

TEST(Excitation, DerivativesAreConsistent) {
  const ExcitationTrajectory tr(config());
  const double h = 1e-5;
  for (double t = 0.3; t < tr.duration() - 0.1; t += 0.37) {
    const TrajectorySample a = tr.sample(t - h), b = tr.sample(t + h), c = tr.sample(t);
    for (int j = 0; j < kNumJoints; ++j) {
      EXPECT_NEAR((b.q[j] - a.q[j]) / (2 * h), c.qd[j], 1e-4) << "joint " << j << " t " << t;
      // The sweeps' acceleration steps at the ends of the ramps: compare away from them.
      if (std::abs(b.qdd[j] - a.qdd[j]) < 1e-6) {
        EXPECT_NEAR((b.qd[j] - a.qd[j]) / (2 * h), c.qdd[j], 1e-3) << "joint " << j << " t " << t;
      }
    }
  }
}

TEST(Excitation, SweepsBothWaysAtTheConfiguredSpeeds) {
  const ExcitationConfig e = config();
  const ExcitationTrajectory tr(e);
  for (double v : e.sweep_speeds) {
    int up = 0, down = 0;
    for (double t = tr.fourier_duration(); t < tr.duration(); t += 0.001) {
      const double qd = tr.sample(t).qd[5];
      up += std::abs(qd - v) < 1e-9;
      down += std::abs(qd + v) < 1e-9;
    }
    // Cruise time of a sweep across the 1.3 rad range at v, less the ramps.
    const double cruise = (1.3 - v * v / e.sweep_accel) / v;
    EXPECT_NEAR(up * 1e-3, cruise, 0.01) << "v " << v;
    EXPECT_NEAR(down * 1e-3, cruise, 0.01) << "v " << v;
  }
}

TEST(Excitation, LoaderClipsToLimitsAndRefusesACentreOutside) {
  const std::string text = R"(
[excitation]
center = [0, 0.8, -1.6, 0, 0.8, -1.6, 0, 0.8, -1.6, 0, 0.8, -1.6, 3.9, 2.9, 1.0, 4.2, 1.4, 1.3]
amplitude = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]
sweep_half_range = [2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2, 2]
kp = [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1]
kd = [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
)";
  JointArray lo, hi;
  lo.fill(-std::numeric_limits<double>::infinity());
  hi.fill(std::numeric_limits<double>::infinity());
  lo[2] = -2.0;
  hi[2] = -1.3;  // KFE-like: the centre -1.6 is 0.3 from the upper limit
  const ExcitationConfig e = load_excitation(Config::parse(text, "scn.toml"), lo, hi, 0.05);
  EXPECT_NEAR(e.amplitude[2], 0.25, 1e-12);  // clipped to the limit less the margin
  EXPECT_NEAR(e.upper[2], -1.35, 1e-12);
  EXPECT_NEAR(e.lower[2], -1.95, 1e-12);
  hi[2] = -1.62;
  try {
    load_excitation(Config::parse(text, "scn.toml"), lo, hi, 0.05);
    FAIL() << "a centre outside the limits was accepted";
  } catch (const ConfigError& err) {
    EXPECT_NE(std::string(err.what()).find("RF_KFE"), std::string::npos) << err.what();
  }
}

}  // namespace
}  // namespace qm::ident
