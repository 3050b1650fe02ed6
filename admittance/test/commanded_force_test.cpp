#include "qm/admittance/commanded_force.hpp"

#include <cmath>
#include <gtest/gtest.h>

#include "qm/common/robot_config.hpp"

namespace qm::admittance {
namespace {

using model::GeneralizedState;
using model::RobotModel;

const std::string kSource = QM_SOURCE_DIR;

GeneralizedState nominal() {
  return model::standing_state(load_nominal_pose(Config::load(kSource + "/config/robot.toml")));
}

EndEffectorTarget target_at(const RobotModel& m) {
  EndEffectorTarget t;
  t.position = m.ee_position();
  t.orientation = Eigen::Quaterniond(m.ee_rotation());
  return t;
}

const std::array<double, 6> kK = {2000, 5000, 5000, 200, 200, 200};
const std::array<double, 6> kD = {20, 100, 100, 10, 10, 10};

TEST(CommandedForce, AtTheTargetAndAtRestItIsGravityAlone) {
  RobotModel m(kSource + "/robots/scene.xml");
  GeneralizedState s = nominal();
  s.base_orientation =
      Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX());
  m.update(s);
  model::Vector6 f;
  Vector12 tau = commanded_force(m, target_at(m), kK, kD, &f);
  EXPECT_LT(f.norm(), 1e-9);
  Vector12 g = to_admittance_force(m, m.gravity());
  for (int i = 0; i < kNumCoordinates; ++i) EXPECT_NEAR(tau[i], g[i], 1e-9) << i;
  // The trunk z row carries the whole weight (gravity points down: g is +m g on z in M vdot + n).
  EXPECT_NEAR(tau[2], m.total_mass() * 9.81, 1e-6);
}

TEST(CommandedForce, PullsTheEndEffectorBackTowardsTheTarget) {
  RobotModel m(kSource + "/robots/scene.xml");
  GeneralizedState s = nominal();
  m.update(s);
  EndEffectorTarget t = target_at(m);
  t.position.x() -= 0.01;  // the end-effector is 1 cm ahead of its target
  t.orientation = Eigen::AngleAxisd(-0.05, Eigen::Vector3d::UnitZ()) * t.orientation;
  model::Vector6 e = pose_error(m, t);
  EXPECT_NEAR(e[0], 0.01, 1e-12);
  EXPECT_NEAR(e[5], 0.05, 1e-9);  // actual = target rotated by +0.05 about world z
  model::Vector6 f = impedance_wrench(m, t, kK, kD);
  EXPECT_NEAR(f[0], -20.0, 1e-9);
  EXPECT_NEAR(f[5], -10.0, 1e-7);
}

TEST(CommandedForce, AdmittanceForcesDoTheSameWorkAsTheWrench) {
  // Power consistency of the force map: for a small motion dy of the admittance coordinates
  // (legs still), F_imp . dx of the end-effector equals (tau_d - g_y) . dy.
  RobotModel m(kSource + "/robots/scene.xml");
  GeneralizedState s = nominal();
  s.base_orientation =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitY());
  m.update(s);
  EndEffectorTarget t = target_at(m);
  t.position += Eigen::Vector3d(0.02, -0.01, 0.015);
  model::Vector6 f;
  Vector12 tau = commanded_force(m, t, kK, kD, &f);
  Vector12 g = to_admittance_force(m, m.gravity());
  model::VectorAdm y = m.admittance_position(), ydot = m.admittance_velocity();
  const Eigen::Vector3d x0 = m.ee_position();
  const Eigen::Matrix3d R0 = m.ee_rotation();
  for (int i = 0; i < kNumCoordinates; ++i) {
    const double h = 1e-6;
    model::VectorAdm y1 = y;
    y1[i] += h;
    m.update_kinematics(RobotModel::from_admittance(y1, ydot, s));
    Eigen::Vector3d dx = m.ee_position() - x0;
    Eigen::AngleAxisd dr(m.ee_rotation() * R0.transpose());
    double work = f.head<3>().dot(dx) + f.tail<3>().dot(dr.angle() * dr.axis());
    EXPECT_NEAR((tau[i] - g[i]) * h, work, 1e-8 * (1 + std::abs(work) / h * h)) << "coordinate " << i;
  }
}

TEST(CommandedForce, ArmIkRecoversTheNominalArm) {
  RobotModel m(kSource + "/robots/scene.xml");
  GeneralizedState s = nominal();
  m.update_kinematics(s);
  EndEffectorTarget t = target_at(m);
  GeneralizedState guess = s;
  for (int i = 0; i < 6; ++i) guess.q[kFirstArmJoint + i] += 0.05 * (i % 2 ? 1 : -1);
  Eigen::Matrix<double, 6, 1> arm;
  ASSERT_TRUE(solve_arm_ik(m, guess, t, arm));
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(arm[i], s.q[kFirstArmJoint + i], 1e-5) << i;
}

}  // namespace
}  // namespace qm::admittance
