// BaseEstimator on the MuJoCo robot standing under a joint PD (sim_stand.hpp), against truth;
// IMU sample rejection; stance sources; configuration checks.
#include <cmath>
#include <fstream>

#include <gtest/gtest.h>

#include "qm/estimator/base_estimator.hpp"
#include "sim_stand.hpp"

namespace {

using namespace qm::estimator;
using qm::estimator::testing::default_config;
using qm::estimator::testing::StandingSim;

struct Errors {
  double pos_xy = 0, pos_z = 0, vel_sq = 0;
  int n = 0;
  double vel_rms() const { return std::sqrt(vel_sq / std::max(1, n)); }
};

void accumulate(Errors& e, const Estimate& est, const qm::sim::TruthSample& t) {
  Eigen::Vector3d p(t.base_position[0], t.base_position[1], t.base_position[2]);
  Eigen::Vector3d v(t.base_linear_velocity[0], t.base_linear_velocity[1], t.base_linear_velocity[2]);
  e.pos_xy = std::max(e.pos_xy, (est.position - p).head<2>().norm());
  e.pos_z = std::max(e.pos_z, std::abs(est.position.z() - p.z()));
  e.vel_sq += (est.linear_velocity - v).squaredNorm();
  ++e.n;
}

TEST(BaseEstimator, TracksTheStandingRobot) {
  StandingSim sim;
  BaseEstimator est(default_config());
  est.set_gait({Gait::kStand});
  Errors e;
  for (int k = 0; k < 3000; ++k) {
    StepReport r = est.step(sim.input());
    ASSERT_FALSE(r.imu_rejected) << k << " " << r.imu_reject_reason;
    ASSERT_TRUE(est.estimate().valid);
    accumulate(e, est.estimate(), sim.truth());
    sim.tick();
  }
  std::printf("standing: max |xy err| %.4f m, max |z err| %.4f m, vel RMS err %.4f m/s\n", e.pos_xy, e.pos_z,
              e.vel_rms());
  EXPECT_LT(e.pos_xy, 0.01);
  EXPECT_LT(e.pos_z, 0.005);
  EXPECT_LT(e.vel_rms(), 0.02);
  for (bool c : est.estimate().contact) EXPECT_TRUE(c);
}

// Runs the standing robot for `ticks`, corrupting the IMU sample at tick `bad_tick` with
// `corrupt`; returns the estimates' largest deviation from an uncorrupted run.
template <class F>
double deviation_after_bad_sample(const EstimatorConfig& cfg, int bad_tick, F corrupt, int& rejected) {
  StandingSim sim_a, sim_b;
  BaseEstimator clean(cfg), dirty(cfg);
  clean.set_gait({Gait::kStand});
  dirty.set_gait({Gait::kStand});
  double worst = 0;
  rejected = 0;
  for (int k = 0; k < 1500; ++k) {
    EstimatorInput a = sim_a.input(), b = sim_b.input();
    if (k == bad_tick) corrupt(b);
    clean.step(a);
    StepReport r = dirty.step(b);
    if (r.imu_rejected) ++rejected;
    const Estimate& ec = clean.estimate();
    const Estimate& ed = dirty.estimate();
    if (!ed.position.allFinite() || !ed.linear_velocity.allFinite() || !dirty.filter().covariance().allFinite()) {
      return INFINITY;
    }
    worst = std::max(worst, (ec.position - ed.position).norm());
    worst = std::max(worst, (ec.linear_velocity - ed.linear_velocity).norm());
    sim_a.tick();
    sim_b.tick();
  }
  return worst;
}

TEST(BaseEstimator, NanImuSampleIsRejectedAndDoesNotPoisonTheFilter) {
  int rejected = 0;
  double dev = deviation_after_bad_sample(
      default_config(), 700, [](EstimatorInput& in) { in.imu_linear_acceleration[2] = NAN; }, rejected);
  EXPECT_EQ(rejected, 1);
  EXPECT_LT(dev, 1e-3);
  dev = deviation_after_bad_sample(
      default_config(), 700, [](EstimatorInput& in) { in.imu_orientation_wxyz[0] = NAN; }, rejected);
  EXPECT_EQ(rejected, 1);
  EXPECT_LT(dev, 1e-3);
}

TEST(BaseEstimator, AccelerationSpikeIsRejected) {
  auto spike = [](EstimatorInput& in) { in.imu_linear_acceleration[0] = 2000.0; };
  int rejected = 0;
  double dev = deviation_after_bad_sample(default_config(), 700, spike, rejected);
  EXPECT_EQ(rejected, 1);
  EXPECT_LT(dev, 1e-3);
  // The same spike accepted (bound raised) does disturb the estimate: the check matters.
  EstimatorConfig lax = default_config();
  lax.imu_max_acceleration = 1e9;
  dev = deviation_after_bad_sample(lax, 700, spike, rejected);
  EXPECT_EQ(rejected, 0);
  EXPECT_GT(dev, 0.05);
}

TEST(BaseEstimator, OrientationSpikeIsRejected) {
  int rejected = 0;
  double dev = deviation_after_bad_sample(
      default_config(), 700,
      [](EstimatorInput& in) {
        // The trunk suddenly reported upside down for one sample.
        in.imu_orientation_wxyz = {0.0, 1.0, 0.0, 0.0};
      },
      rejected);
  EXPECT_EQ(rejected, 1);
  EXPECT_LT(dev, 1e-3);
  dev = deviation_after_bad_sample(
      default_config(), 700,
      [](EstimatorInput& in) {
        in.imu_orientation_wxyz = {2.0, 0.0, 0.0, 0.0};  // not a unit quaternion
      },
      rejected);
  EXPECT_EQ(rejected, 1);
  EXPECT_LT(dev, 1e-3);
}

TEST(BaseEstimator, PersistentOrientationChangeIsEventuallyAccepted) {
  EstimatorConfig cfg = default_config();
  cfg.imu_max_consecutive_rejections = 5;
  StandingSim sim;
  BaseEstimator est(cfg);
  int rejected = 0;
  for (int k = 0; k < 50; ++k) {
    EstimatorInput in = sim.input();
    if (k >= 10) in.imu_orientation_wxyz = {std::cos(0.25), 0, 0, std::sin(0.25)};  // yawed 0.5 rad
    if (est.step(in).imu_rejected) ++rejected;
  }
  EXPECT_EQ(rejected, 5);
  EXPECT_NEAR(est.estimate().orientation.w(), std::cos(0.25), 1e-9);
}

TEST(BaseEstimator, LostSamplesAreBridgedByTheLegs) {
  // 40 states lost early, while the stand controller settles (the trunk sags, accelerating):
  // predicting through the gap with the held IMU acceleration leaves a velocity error that a
  // filter trusting its accelerometer keeps for a long time; bridged by the legs, the estimate
  // stays accurate.
  StandingSim sim;
  BaseEstimator est(default_config());
  est.set_gait({Gait::kStand});
  Errors e;
  int gaps = 0;
  for (int k = 0; k < 4000; ++k) {
    if (k < 150 || k >= 190) {
      StepReport r = est.step(sim.input());
      if (r.time_gap) ++gaps;
      if (k > 190) accumulate(e, est.estimate(), sim.truth());
    }
    sim.tick();
  }
  EXPECT_EQ(gaps, 1);
  std::printf("after a 40 ms gap: max |xy err| %.4f m, vel RMS err %.4f m/s\n", e.pos_xy, e.vel_rms());
  EXPECT_LT(e.pos_xy, 0.01);
  EXPECT_LT(e.vel_rms(), 0.02);
}

TEST(BaseEstimator, StartingWhileTheRobotSettlesTakesTheVelocityFromTheLegs) {
  // The process may start (or hear its first state) late, while the trunk still moves: the
  // initial velocity must come from the legs, not be assumed zero.
  StandingSim sim;
  for (int k = 0; k < 100; ++k) sim.tick();
  BaseEstimator est(default_config());
  est.set_gait({Gait::kStand});
  est.step(sim.input());
  const auto t0 = sim.truth();
  EXPECT_GT(std::hypot(t0.base_linear_velocity[0], t0.base_linear_velocity[1]), 0.005);  // it moves
  Errors e;
  for (int k = 0; k < 4000; ++k) {
    sim.tick();
    est.step(sim.input());
    accumulate(e, est.estimate(), sim.truth());
  }
  EXPECT_LT(e.pos_xy, 0.01);
}

TEST(BaseEstimator, NonFiniteJointDataOnlyPredicts) {
  StandingSim sim;
  BaseEstimator est(default_config());
  est.set_gait({Gait::kStand});
  for (int k = 0; k < 200; ++k) {
    EstimatorInput in = sim.input();
    if (k == 100) in.q[4] = NAN;
    StepReport r = est.step(in);
    EXPECT_EQ(r.joints_rejected, k == 100);
    ASSERT_TRUE(est.estimate().position.allFinite());
    sim.tick();
  }
}

TEST(BaseEstimator, FootForceFallbackFindsTheStanceFeet) {
  StandingSim sim;
  BaseEstimator est(default_config());  // no gait set: foot-force fallback
  StepReport r;
  for (int k = 0; k < 500; ++k) {
    r = est.step(sim.input());
    sim.tick();
  }
  EXPECT_EQ(r.stance_source, StanceSource::kFootForce);
  double total = 0;
  for (int f = 0; f < 4; ++f) {
    EXPECT_TRUE(est.estimate().contact[f]) << f;
    total += est.estimate().foot_force[f].z();
  }
  // The feet carry the weight (27.37 kg) to within the quasi-static leg approximation.
  EXPECT_NEAR(total, 27.371574 * 9.81, 0.15 * 27.371574 * 9.81);
  // Torques gone (limp legs): no foot pushes any more.
  EstimatorInput in = sim.input();
  for (int i = 0; i < qm::kNumLegJoints; ++i) in.tau[i] = 0;
  est.step(in);
  for (int f = 0; f < 4; ++f) EXPECT_FALSE(est.estimate().contact[f]) << f;
}

TEST(BaseEstimator, StanceFromTheGait) {
  StandingSim sim;
  BaseEstimator est(default_config());
  est.set_gait({Gait::kStand});
  StepReport r = est.step(sim.input());
  EXPECT_EQ(r.stance_source, StanceSource::kGait);
  for (bool c : est.estimate().contact) EXPECT_TRUE(c);
  GaitCommand trot{Gait::kTrot, 0, 0.5, 0.0};
  auto s = trot_schedule(trot, 100000);  // phase 0.2: RF + LH
  EXPECT_TRUE(s[0] && !s[1] && !s[2] && s[3]);
  s = trot_schedule(trot, 400000);  // phase 0.8: LF + RH
  EXPECT_TRUE(!s[0] && s[1] && s[2] && !s[3]);
  s = trot_schedule({Gait::kTrot, 1000000, 0.5, 0.5}, 1000000);  // offset 0.5 at its own utime
  EXPECT_TRUE(!s[0] && s[1] && s[2] && !s[3]);
}

// --- configuration ---

std::string write_config(const std::string& name, const std::string& replace, const std::string& with) {
  std::ifstream in(std::string(QM_SOURCE_DIR) + "/config/estimator.toml");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto pos = text.find(replace);
  EXPECT_NE(pos, std::string::npos) << replace;
  text.replace(pos, replace.size(), with);
  // Same directory as the shipped file is not writable in general: a temp dir, and an absolute
  // model path so that the file resolves.
  const std::string model = "model = \"../robots/scene.xml\"";
  auto mp = text.find(model);
  if (mp != std::string::npos)
    text.replace(mp, model.size(), "model = \"" + std::string(QM_SOURCE_DIR) + "/robots/scene.xml\"");
  std::string path = ::testing::TempDir() + "/" + name + ".toml";
  std::ofstream(path) << text;
  return path;
}

void expect_refused(const std::string& name, const std::string& replace, const std::string& with,
                    const std::string& key) {
  const std::string path = write_config(name, replace, with);
  try {
    load_estimator_config(qm::Config::load(path));
    ADD_FAILURE() << "accepted " << with;
  } catch (const qm::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST(EstimatorConfig, TheShippedFileLoads) {
  EstimatorConfig c = default_config();
  EXPECT_GT(c.noise.process_accel_noise_density, 0);
  BaseEstimator est(c);  // and its model path resolves
}

TEST(EstimatorConfig, BadValuesAreRefusedNamingTheKey) {
  expect_refused("neg_noise", "accel_noise_density = 0.002", "accel_noise_density = -1.0",
                 "process.accel_noise_density");
  expect_refused("zero_kin", "kinematic_position_stddev = 0.002", "kinematic_position_stddev = 0",
                 "measurement.kinematic_position_stddev");
  expect_refused("hyst", "force_off = 15.0", "force_off = 40.0", "contact.force_off");
  expect_refused("acc", "max_acceleration = 100.0", "max_acceleration = 5.0", "imu.max_acceleration");
  expect_refused("missing", "max_dt = 0.05", "", "timing.max_dt");
  expect_refused("string", "velocity_stddev = 0.05", "velocity_stddev = \"big\"", "initial.velocity_stddev");
  expect_refused("xy", "base_xy = [0.0, 0.0]", "base_xy = [0.0]", "initial.base_xy");
  expect_refused("rej", "max_consecutive_rejections = 200", "max_consecutive_rejections = 0",
                 "imu.max_consecutive_rejections");
}

TEST(EstimatorConfig, AMissingModelIsRefusedNamingTheFile) {
  const std::string path =
      write_config("nomodel", "model = \"../robots/scene.xml\"", "model = \"/nonexistent/scene.xml\"");
  EstimatorConfig c = load_estimator_config(qm::Config::load(path));
  try {
    BaseEstimator est(c);
    ADD_FAILURE() << "no exception";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/scene.xml"), std::string::npos) << e.what();
  }
}

TEST(EstimatorConfig, UnknownKeysAreRefusedNamingFileAndKey) {
  expect_refused("unknown_key", "gap_dt = 0.0015", "gap_dt = 0.0015\ngap_dtt = 0.002", "timing.gap_dtt: unknown key");
  expect_refused("unknown_table", "[contact]", "[contacts]\nforce_on = 30.0\n[contact]",
                 "contacts: unknown key (did you mean 'contact'?)");
}

}  // namespace
