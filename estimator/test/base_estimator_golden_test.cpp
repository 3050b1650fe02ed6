// BaseEstimator::step bit for bit against a golden file: a refactoring of the estimator (moving
// code into functions, renaming fields) must not change a single output bit. The inputs are a
// fixed synthetic sequence (no physics, so the test does not move when the simulator or the
// shipped configs do) that goes through every branch of step(): no IMU yet, non-finite joints
// before and after initialization, IMU rejections of each kind (and a jump long enough to be
// accepted), time gaps, a step back in time, a clamped long gap, and stance from GAIT_STAND,
// GAIT_TROT and the foot-force fallback. The config is a frozen copy in data/.
//
// The golden file holds kRecord raw doubles per step (the layout of record() below). To
// regenerate it after an INTENDED change of the numbers:
//   QM_WRITE_ESTIMATOR_GOLDEN=1 build-config/bin/estimator_golden_test
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include <gtest/gtest.h>

#include "qm/estimator/base_estimator.hpp"

namespace {

using namespace qm::estimator;
using qm::kNumFeet;
using qm::kNumJoints;

const std::string kDataDir = std::string(QM_SOURCE_DIR) + "/estimator/test/data/";
constexpr int kSteps = 2000;
// Report (5) + valid, utime (2) + position, orientation, velocities (3 + 4 + 3 + 3)
// + feet (3 + 1 + 3 each) + stddevs (3 + 3) + covariance diagonal.
constexpr std::size_t kRecord = 5 + 2 + 13 + 7 * kNumFeet + 6 + kStateDim;

// Nominal standing pose (config/robot.toml at the time the golden file was made).
constexpr std::array<double, kNumJoints> kNominal = {0.0, 0.8, -1.6, 0.0,   0.8,  -1.6, 0.0, 0.8,  -1.6,
                                                     0.0, 0.8, -1.6, 3.927, 2.92, 1.0,  4.2, 1.44, 1.32};

EstimatorInput synthetic_input(int k) {
  EstimatorInput in;
  // 1 ms ticks from t = 1 s, with a lost 3 ms at k = 600, a step back in time at k = 900 and a
  // 100 ms hole (clamped to timing.max_dt) from k = 1000 on.
  int64_t us = 1000000 + int64_t(k) * 1000;
  if (k >= 600) us += 3000;
  if (k == 900) us -= 2500;
  if (k >= 1000) us += 100000;
  in.utime = us;
  const double t = k * 1e-3;
  for (int j = 0; j < kNumJoints; ++j) {
    const double w = 2 * M_PI * (0.7 + 0.13 * j), a = 0.04 + 0.003 * j;
    in.q[j] = kNominal[j] + a * std::sin(w * t + 0.5 * j);
    in.qd[j] = a * w * std::cos(w * t + 0.5 * j);
  }
  // Leg torques around a standing load, large enough that the foot-force contacts switch.
  for (int f = 0; f < kNumFeet; ++f) {
    const double s = std::sin(2 * M_PI * 1.5 * t + f);
    in.tau[3 * f + 0] = 1.5 * s;
    in.tau[3 * f + 1] = -2.0 + 4.0 * s;
    in.tau[3 * f + 2] = 12.0 + 14.0 * std::sin(2 * M_PI * 2.1 * t + 0.7 * f);
  }
  for (int j = kNumJoints - 6; j < kNumJoints; ++j) in.tau[j] = 3.0 * std::cos(t + j);
  // A gently rocking trunk.
  const double roll = 0.03 * std::sin(2 * M_PI * 0.9 * t), pitch = 0.02 * std::sin(2 * M_PI * 1.3 * t + 1.0),
               yaw = 0.1 * t;
  Eigen::Quaterniond q = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                         Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                         Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX());
  in.imu_orientation_wxyz = {q.w(), q.x(), q.y(), q.z()};
  in.imu_angular_velocity = {0.03 * 2 * M_PI * 0.9 * std::cos(2 * M_PI * 0.9 * t),
                             0.02 * 2 * M_PI * 1.3 * std::cos(2 * M_PI * 1.3 * t + 1.0), 0.1};
  in.imu_linear_acceleration = {0.2 * std::sin(3 * t), -0.15 * std::cos(2 * t), 9.81 + 0.3 * std::sin(5 * t)};

  // Faults.
  if (k < 5) in.imu_orientation_wxyz[0] = NAN;          // no accepted IMU sample yet
  if (k >= 5 && k < 8) in.q[4] = NAN;                   // joints bad before initialization
  if (k >= 700 && k < 703) in.qd[7] = INFINITY;         // joints bad after initialization
  if (k == 300) in.imu_orientation_wxyz[0] *= 1.05;     // not a unit quaternion
  if (k == 301) in.imu_linear_acceleration[2] = 150.0;  // beyond imu.max_acceleration
  if (k == 302) in.imu_angular_velocity[1] = 40.0;      // beyond imu.max_angular_velocity
  if (k == 303) in.imu_linear_acceleration[0] = NAN;
  if (k == 304) in.imu_angular_velocity[2] = NAN;
  // Orientation jumps: a short one (rejected throughout) and one longer than
  // imu.max_consecutive_rejections (eventually accepted, then the way back is rejected in turn).
  if ((k >= 500 && k < 505) || (k >= 1300 && k < 1520)) {
    Eigen::Quaterniond j = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized()) * q;
    in.imu_orientation_wxyz = {j.w(), j.x(), j.y(), j.z()};
  }
  return in;
}

// The gait in force at step k: stand, trot, none (foot-force fallback), a trot with no period
// (fallback too), trot again.
bool gait_changes_at(int k, GaitCommand& g) {
  switch (k) {
    case 0: g = {Gait::kStand, 0, 0.5, 0}; return true;
    case 400: g = {Gait::kTrot, 1350000, 0.5, 0.25}; return true;
    case 800: g = {Gait::kUnknown, 0, 0.5, 0}; return true;
    case 1200: g = {Gait::kTrot, 2200000, 0.0, 0}; return true;
    case 1600: g = {Gait::kTrot, 2300000, 0.4, 0.9}; return true;
    default: return false;
  }
}

void record(const StepReport& r, const BaseEstimator& est, double* o) {
  *o++ = r.imu_rejected;
  *o++ = double(std::strlen(r.imu_reject_reason));
  *o++ = r.joints_rejected;
  *o++ = r.time_gap;
  *o++ = r.stance_source == StanceSource::kGait ? 1.0 : 0.0;
  const Estimate& e = est.estimate();
  *o++ = e.valid;
  *o++ = double(e.utime);
  for (int i = 0; i < 3; ++i) *o++ = e.position[i];
  *o++ = e.orientation.w();
  *o++ = e.orientation.x();
  *o++ = e.orientation.y();
  *o++ = e.orientation.z();
  for (int i = 0; i < 3; ++i) *o++ = e.linear_velocity[i];
  for (int i = 0; i < 3; ++i) *o++ = e.angular_velocity[i];
  // Estimate::foot_position and foot_force are Eigen vectors left uninitialized until the first
  // valid step: recorded as 0 before it (their bits are whatever the heap held).
  for (int f = 0; f < kNumFeet; ++f) {
    for (int i = 0; i < 3; ++i) *o++ = e.valid ? e.foot_position[f][i] : 0.0;
    *o++ = e.contact[f];
    for (int i = 0; i < 3; ++i) *o++ = e.valid ? e.foot_force[f][i] : 0.0;
  }
  for (int i = 0; i < 3; ++i) *o++ = e.position_stddev[i];
  for (int i = 0; i < 3; ++i) *o++ = e.velocity_stddev[i];
  for (int i = 0; i < kStateDim; ++i) *o++ = est.filter().covariance()(i, i);
}

std::vector<double> run() {
  EstimatorConfig cfg = load_estimator_config(qm::Config::load(kDataDir + "estimator_golden.toml"));
  BaseEstimator est(cfg);
  std::vector<double> out(kSteps * kRecord);
  for (int k = 0; k < kSteps; ++k) {
    GaitCommand g;
    if (gait_changes_at(k, g)) est.set_gait(g);
    const StepReport r = est.step(synthetic_input(k));
    record(r, est, out.data() + k * kRecord);
  }
  return out;
}

TEST(BaseEstimatorGolden, StepIsBitIdenticalToTheGoldenFile) {
  const std::string path = kDataDir + "base_estimator_golden.bin";
  const std::vector<double> now = run();
  if (std::getenv("QM_WRITE_ESTIMATOR_GOLDEN")) {
    FILE* f = std::fopen(path.c_str(), "wb");
    ASSERT_TRUE(f) << path;
    ASSERT_EQ(std::fwrite(now.data(), sizeof(double), now.size(), f), now.size());
    std::fclose(f);
    GTEST_SKIP() << "wrote " << path;
  }
  std::vector<double> golden(now.size());
  FILE* f = std::fopen(path.c_str(), "rb");
  ASSERT_TRUE(f) << "cannot read " << path;
  const std::size_t n = std::fread(golden.data(), sizeof(double), golden.size(), f);
  std::fclose(f);
  ASSERT_EQ(n, golden.size()) << path << " is not " << kSteps << " records of " << kRecord << " doubles";
  int differing = 0, first = -1;
  for (int k = 0; k < kSteps; ++k) {
    if (std::memcmp(now.data() + k * kRecord, golden.data() + k * kRecord, kRecord * sizeof(double)) != 0) {
      if (first < 0) first = k;
      ++differing;
    }
  }
  if (first >= 0) {
    std::size_t i = 0;
    while (std::memcmp(&now[first * kRecord + i], &golden[first * kRecord + i], sizeof(double)) == 0) ++i;
    ADD_FAILURE() << differing << " of " << kSteps << " steps differ from " << path << "; first at step " << first
                  << ", record element " << i << ": " << now[first * kRecord + i] << " vs golden "
                  << golden[first * kRecord + i];
  }
}

// The synthetic sequence must exercise what it claims to (else the golden file proves little).
TEST(BaseEstimatorGolden, TheSequenceCoversEveryBranch) {
  const std::vector<double> out = run();
  int rejected = 0, joints = 0, gaps = 0, gait = 0, fallback = 0, contact_switches = 0;
  for (int k = 0; k < kSteps; ++k) {
    const double* r = out.data() + k * kRecord;
    rejected += r[0] != 0;
    joints += r[2] != 0;
    gaps += r[3] != 0;
    gait += r[4] != 0;
    fallback += r[4] == 0;
    if (k > 0)
      for (int f = 0; f < kNumFeet; ++f) contact_switches += r[20 + 7 * f + 3] != r[20 + 7 * f + 3 - kRecord];
  }
  EXPECT_GT(rejected, 200 + 5 + 5 + 5);
  EXPECT_EQ(joints, 6);
  EXPECT_EQ(gaps, 4);  // k = 600, 900 (back in time), 901 (3.5 ms), 1000
  EXPECT_GT(gait, 0);
  EXPECT_GT(fallback, 0);
  EXPECT_GT(contact_switches, 10);
  EXPECT_EQ(out[(kSteps - 1) * kRecord + 5], 1.0);  // valid at the end
  for (double x : out) ASSERT_TRUE(std::isfinite(x));
}

}  // namespace
