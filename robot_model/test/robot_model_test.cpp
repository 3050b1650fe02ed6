// Verification of qm::model::RobotModel at hundreds of random states.
//
// The references are independent of the code under test wherever possible:
// - Jacobians and Jdot*v against central finite differences along an integration of the
//   generalized coordinates written here (world-frame linear, BODY-frame angular base velocity:
//   the convention the header documents), so the conventions are checked too;
// - M, n, g against MuJoCo's inverse dynamics (mj_inverse) in a separate mjData of a separately
//   loaded model with passive forces and constraints disabled (M vdot + n = qfrc_inverse);
// - Lambda against a dense Eigen inverse of J M^-1 J^T, and the operational-space equation
//   Lambda xddot + mu xdot = F against MuJoCo's forward dynamics under tau = J^T F + g.
//
// Tolerances (all in SI units of the quantity):
// - central differences with step h = 1e-5 have a truncation error ~ h^2 |x'''| / 6. Positions
//   vary on a scale of ~0.5 m per rad, so |x'''| is of order 1-10 along a unit direction: ~1e-10;
//   rounding ~ 1e-16 * |x| / h ~ 1e-11. TOL_JAC = 1e-7 leaves two orders of margin and still
//   catches any convention error (which shows up as O(0.1..1)).
// - Jdot*v differences run along v itself (|v| up to ~6), so the third derivative grows ~|v|^3:
//   truncation ~ h^2 |v|^3 O(10) / 6 ~ 2e-10 |v|^3, rounding ~ 1e-10: the tolerance is
//   1e-8 * (1 + |v|^3) (the largest error seen is ~1% of it).
// - M, n against mj_inverse: the same floating-point operations up to ordering, ~1e-13 relative;
//   1e-9 * (1 + |tau|).
// - Lambda: its condition number is up to ~1e6 (wrist inertia 6e-4 kg m^2 against 27 kg), so an
//   inverse is good to ~1e-10 relative; 1e-7 relative.
#include <cmath>
#include <random>

#include <Eigen/Dense>
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include "qm/robot_model/robot_model.hpp"

namespace {

using namespace qm::model;

const std::string kScene = std::string(QM_SOURCE_DIR) + "/robots/scene.xml";
const std::string kRobot = std::string(QM_SOURCE_DIR) + "/robots/aliengo_kinova.xml";
constexpr int kSamples = 200;

struct Fixture : ::testing::Test {
  Fixture() : model(kScene), rng(12345) {
    char err[1000] = "";
    m = mj_loadXML(kScene.c_str(), nullptr, err, sizeof err);
    EXPECT_NE(m, nullptr) << err;
    m->opt.disableflags |= mjDSBL_PASSIVE | mjDSBL_CONSTRAINT | mjDSBL_CONTACT;
    d = mj_makeData(m);
  }
  ~Fixture() override {
    mj_deleteData(d);
    mj_deleteModel(m);
  }

  double uni(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); }

  GeneralizedState random_state(double vscale = 1.0) {
    GeneralizedState s;
    s.base_position = Eigen::Vector3d(uni(-2, 2), uni(-2, 2), uni(0.1, 1.0));
    Eigen::Vector4d qc(uni(-1, 1), uni(-1, 1), uni(-1, 1), uni(-1, 1));
    s.base_orientation = Eigen::Quaterniond(qc[0], qc[1], qc[2], qc[3]).normalized();
    s.base_linear_velocity = vscale * Eigen::Vector3d(uni(-1, 1), uni(-1, 1), uni(-1, 1));
    s.base_angular_velocity = vscale * Eigen::Vector3d(uni(-2, 2), uni(-2, 2), uni(-2, 2));
    for (int i = 0; i < qm::kNumJoints; ++i) {
      int j = mj_name2id(m, mjOBJ_JOINT, std::string(qm::kJointNames[i]).c_str());
      double lo = -M_PI, hi = M_PI;
      if (m->jnt_limited[j]) {
        lo = std::max(lo, m->jnt_range[2 * j]);
        hi = std::min(hi + 2 * M_PI, m->jnt_range[2 * j + 1]);
      }
      s.q[i] = uni(lo, hi);
      s.qd[i] = vscale * uni(-3, 3);
    }
    return s;
  }

  // The generalized coordinates moved by h * v (v in the documented order): world-frame linear
  // velocity, body-frame angular velocity (q_new = q * exp(h w)), joints.
  static GeneralizedState integrate(const GeneralizedState& s, const VectorNv& v, double h) {
    GeneralizedState o = s;
    o.base_position += h * v.segment<3>(0);
    Eigen::Vector3d w = v.segment<3>(3);
    if (w.norm() > 0) {
      o.base_orientation = s.base_orientation * Eigen::Quaterniond(Eigen::AngleAxisd(h * w.norm(), w.normalized()));
    }
    o.q += h * v.segment<qm::kNumJoints>(6);
    return o;
  }

  // Rotation vector of Ra * Rb^T (world frame), for angular finite differences.
  static Eigen::Vector3d rot_diff(const Eigen::Matrix3d& Ra, const Eigen::Matrix3d& Rb) {
    Eigen::AngleAxisd aa(Ra * Rb.transpose());
    return aa.angle() * aa.axis();
  }

  // An nv-vector in MuJoCo dof order -> the documented order, through the model's own mapping.
  VectorNv canonical(const double* mj_vec) {
    std::vector<double> qpos(m->nq, 0.0);
    qpos[3] = 1;
    return model.from_mujoco(qpos.data(), mj_vec).velocity();
  }

  RobotModel model;
  std::mt19937 rng;
  mjModel* m = nullptr;
  mjData* d = nullptr;
};

TEST_F(Fixture, LoadsTheRobotFileAndTheScene) {
  RobotModel r(kRobot);
  EXPECT_NEAR(r.total_mass(), 27.371574, 1e-9);
  EXPECT_NEAR(model.total_mass(), 27.371574, 1e-9);
}

TEST_F(Fixture, RefusesAMissingFileNamingIt) {
  try {
    RobotModel r("/nonexistent/robot.xml");
    FAIL() << "no exception";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/robot.xml"), std::string::npos) << e.what();
  }
}

TEST_F(Fixture, RefusesAModelWithoutTheStacksJoints) {
  const std::string path = std::string(QM_SOURCE_DIR) + "/robot_model/test/data/pendulum.xml";
  try {
    RobotModel r(path);
    FAIL() << "no exception";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("pendulum.xml"), std::string::npos) << e.what();
  }
}

TEST_F(Fixture, JointMappingIsByName) {
  GeneralizedState s = random_state();
  std::vector<double> qpos(m->nq), qvel(m->nv);
  model.to_mujoco(s, qpos.data(), qvel.data());
  for (int i = 0; i < qm::kNumJoints; ++i) {
    int j = mj_name2id(m, mjOBJ_JOINT, std::string(qm::kJointNames[i]).c_str());
    EXPECT_EQ(qpos[m->jnt_qposadr[j]], s.q[i]) << qm::kJointNames[i];
    EXPECT_EQ(qvel[m->jnt_dofadr[j]], s.qd[i]) << qm::kJointNames[i];
  }
  GeneralizedState b = model.from_mujoco(qpos.data(), qvel.data());
  EXPECT_EQ((b.velocity() - s.velocity()).norm(), 0.0);
  EXPECT_EQ((b.q - s.q).norm(), 0.0);
}

TEST_F(Fixture, PositionsMatchMuJoCoForwardKinematics) {
  for (int n = 0; n < kSamples; ++n) {
    GeneralizedState s = random_state();
    model.update(s);
    model.to_mujoco(s, d->qpos, d->qvel);
    mj_forward(m, d);
    int ee = mj_name2id(m, mjOBJ_SITE, "end_effector");
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(model.ee_position()[k], d->site_xpos[3 * ee + k], 1e-12);
    for (int f = 0; f < qm::kNumFeet; ++f) {
      int site = mj_name2id(m, mjOBJ_SITE, (std::string(qm::kFootNames[f]) + "_foot").c_str());
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(model.foot_position(f)[k], d->site_xpos[3 * site + k], 1e-12);
    }
    // Centre of mass as the mass-weighted mean of the bodies' centres.
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    double mass = 0;
    for (int b = 1; b < m->nbody; ++b) {
      mass += m->body_mass[b];
      for (int k = 0; k < 3; ++k) c[k] += m->body_mass[b] * d->xipos[3 * b + k];
    }
    EXPECT_NEAR((model.com() - c / mass).norm(), 0.0, 1e-12);
    EXPECT_NEAR(model.total_mass(), mass, 1e-12);
  }
}

TEST_F(Fixture, JacobiansMatchFiniteDifferencesOfPositions) {
  constexpr double h = 1e-5, tol = 1e-7;
  RobotModel plus(kScene), minus(kScene);
  double worst = 0;
  for (int n = 0; n < kSamples; ++n) {
    GeneralizedState s = random_state();
    model.update_kinematics(s);
    for (int i = 0; i < kNv; ++i) {
      VectorNv e = VectorNv::Unit(i);
      plus.update_kinematics(integrate(s, e, h));
      minus.update_kinematics(integrate(s, e, -h));
      Vector6 fd_ee, fd_trunk;
      fd_ee.head<3>() = (plus.ee_position() - minus.ee_position()) / (2 * h);
      fd_ee.tail<3>() = rot_diff(plus.ee_rotation(), minus.ee_rotation()) / (2 * h);
      fd_trunk.head<3>() = (plus.admittance_position().head<3>() - minus.admittance_position().head<3>()) / (2 * h);
      fd_trunk.tail<3>() = rot_diff(integrate(s, e, h).base_orientation.toRotationMatrix(),
                                    integrate(s, e, -h).base_orientation.toRotationMatrix()) /
                           (2 * h);
      double err = (model.ee_jacobian().col(i) - fd_ee).cwiseAbs().maxCoeff();
      err = std::max(err, (model.trunk_jacobian().col(i) - fd_trunk).cwiseAbs().maxCoeff());
      for (int f = 0; f < qm::kNumFeet; ++f) {
        Eigen::Vector3d fd = (plus.foot_position(f) - minus.foot_position(f)) / (2 * h);
        err = std::max(err, (model.foot_jacobian(f).col(i) - fd).cwiseAbs().maxCoeff());
      }
      worst = std::max(worst, err);
      ASSERT_LT(err, tol) << "sample " << n << " column " << i;
    }
  }
  RecordProperty("worst_abs_error", std::to_string(worst));
  std::printf("worst Jacobian error vs finite differences: %.3g\n", worst);
}

TEST_F(Fixture, JdotVMatchesFiniteDifferencesOfJv) {
  constexpr double h = 1e-5;
  RobotModel plus(kScene), minus(kScene);
  double worst_rel = 0;
  for (int n = 0; n < kSamples; ++n) {
    GeneralizedState s = random_state();
    const VectorNv v = s.velocity();
    const double tol = 1e-8 * (1 + std::pow(v.norm(), 3));
    model.update_kinematics(s);
    GeneralizedState sp = integrate(s, v, h), sm = integrate(s, v, -h);
    plus.update_kinematics(sp);  // v is held constant: same velocity at both points
    minus.update_kinematics(sm);
    Vector6 fd = (plus.ee_jacobian() * v - minus.ee_jacobian() * v) / (2 * h);
    double err = (model.ee_jdot_v() - fd).cwiseAbs().maxCoeff();
    fd = (plus.trunk_jacobian() * v - minus.trunk_jacobian() * v) / (2 * h);
    err = std::max(err, (model.trunk_jdot_v() - fd).cwiseAbs().maxCoeff());
    for (int f = 0; f < qm::kNumFeet; ++f) {
      Eigen::Vector3d fdf = (plus.foot_jacobian(f) * v - minus.foot_jacobian(f) * v) / (2 * h);
      err = std::max(err, (model.foot_jdot_v(f) - fdf).cwiseAbs().maxCoeff());
    }
    worst_rel = std::max(worst_rel, err / tol);
    ASSERT_LT(err, tol) << "sample " << n;
    // ... and it is not trivially zero.
    ASSERT_GT(model.ee_jdot_v().norm(), 1e-3);
  }
  std::printf("worst Jdot*v error / tolerance: %.3g\n", worst_rel);
}

TEST_F(Fixture, MassMatrixAndBiasMatchMuJoCoInverseDynamics) {
  std::vector<double> qacc(m->nv);
  for (int n = 0; n < kSamples; ++n) {
    GeneralizedState s = random_state();
    model.update(s);
    const MatrixNv& M = model.mass_matrix();
    ASSERT_LT((M - M.transpose()).cwiseAbs().maxCoeff(), 1e-12);
    Eigen::SelfAdjointEigenSolver<MatrixNv> eig(M);
    ASSERT_GT(eig.eigenvalues().minCoeff(), 0.0);

    model.to_mujoco(s, d->qpos, d->qvel);
    // Bias: vdot = 0.
    mju_zero(d->qacc, m->nv);
    mj_inverse(m, d);
    VectorNv n_ref = canonical(d->qfrc_inverse);
    ASSERT_LT((model.bias() - n_ref).cwiseAbs().maxCoeff(), 1e-9 * (1 + n_ref.norm())) << "sample " << n;
    // Random acceleration: M vdot + n.
    for (int i = 0; i < m->nv; ++i) qacc[i] = uni(-10, 10);
    mju_copy(d->qacc, qacc.data(), m->nv);
    mj_inverse(m, d);
    VectorNv tau_ref = canonical(d->qfrc_inverse);
    VectorNv tau = M * canonical(qacc.data()) + model.bias();
    ASSERT_LT((tau - tau_ref).cwiseAbs().maxCoeff(), 1e-9 * (1 + tau_ref.norm())) << "sample " << n;
    // Gravity alone: v = 0, vdot = 0.
    mju_zero(d->qvel, m->nv);
    mju_zero(d->qacc, m->nv);
    mj_inverse(m, d);
    VectorNv g_ref = canonical(d->qfrc_inverse);
    ASSERT_LT((model.gravity() - g_ref).cwiseAbs().maxCoeff(), 1e-9 * (1 + g_ref.norm())) << "sample " << n;
  }
}

TEST_F(Fixture, GravityOfTheBaseIsTheWeight) {
  GeneralizedState s = random_state();
  model.update(s);
  // The base's linear rows carry the whole weight: g[0:3] = m * 9.81 * e_z.
  EXPECT_NEAR(model.gravity()[2], model.total_mass() * 9.81, 1e-9);
  EXPECT_NEAR(model.gravity()[0], 0.0, 1e-9);
  EXPECT_NEAR(model.gravity()[1], 0.0, 1e-9);
}

TEST_F(Fixture, OperationalSpaceInertiaIsSpdAndTheInverseOfJMinvJt) {
  double worst = 0;
  for (int n = 0; n < kSamples; ++n) {
    GeneralizedState s = random_state();
    model.update(s);
    const Matrix6& L = model.ee_lambda();
    ASSERT_LT((L - L.transpose()).norm(), 1e-9 * L.norm());
    Eigen::SelfAdjointEigenSolver<Matrix6> eig(L);
    ASSERT_GT(eig.eigenvalues().minCoeff(), 0.0) << "sample " << n;
    const Matrix6Nv& J = model.ee_jacobian();
    Matrix6 A = J * model.mass_matrix().inverse() * J.transpose();
    Matrix6 Lref = A.inverse();
    double rel = (L - Lref).norm() / Lref.norm();
    worst = std::max(worst, rel);
    ASSERT_LT(rel, 1e-7) << "sample " << n;
  }
  std::printf("worst relative Lambda error: %.3g\n", worst);
}

TEST_F(Fixture, OperationalSpaceEquationHoldsUnderForwardDynamics) {
  // tau = J^T F + g  =>  Lambda xddot + mu xdot = F, with xddot = J vdot + Jdot v and vdot from
  // MuJoCo's forward dynamics (passive forces and constraints off).
  for (int n = 0; n < kSamples; ++n) {
    GeneralizedState s = random_state();
    model.update(s);
    Vector6 F;
    for (int i = 0; i < 6; ++i) F[i] = uni(-50, 50);
    VectorNv tau = model.ee_jacobian().transpose() * F + model.gravity();
    model.to_mujoco(s, d->qpos, d->qvel);
    // Write tau (documented order) into qfrc_applied (MuJoCo order) via the same mapping.
    GeneralizedState carrier;
    carrier.base_linear_velocity = tau.segment<3>(0);
    carrier.base_angular_velocity = tau.segment<3>(3);
    carrier.qd = tau.segment<qm::kNumJoints>(6);
    std::vector<double> dummy(m->nq);
    model.to_mujoco(carrier, dummy.data(), d->qfrc_applied);
    mju_zero(d->ctrl, m->nu);
    mj_forward(m, d);
    VectorNv vdot = canonical(d->qacc);
    Vector6 xdd = model.ee_jacobian() * vdot + model.ee_jdot_v();
    Vector6 F_back = model.ee_lambda() * xdd + model.ee_coriolis();
    ASSERT_LT((F_back - F).cwiseAbs().maxCoeff(), 1e-6 * (1 + model.ee_coriolis().norm()))
        << "sample " << n << "\nF      " << F.transpose() << "\nF_back " << F_back.transpose();
  }
  mju_zero(d->qfrc_applied, m->nv);
}

TEST_F(Fixture, AdmittanceCoordinatesRoundTrip) {
  for (int n = 0; n < kSamples; ++n) {
    GeneralizedState s = random_state();
    VectorAdm y, yd;
    RobotModel::to_admittance(s, y, yd);
    EXPECT_LE(std::abs(y[4]), M_PI / 2);
    GeneralizedState legs = random_state();
    legs.q.head<qm::kNumLegJoints>() = s.q.head<qm::kNumLegJoints>();
    legs.qd.head<qm::kNumLegJoints>() = s.qd.head<qm::kNumLegJoints>();
    GeneralizedState b = RobotModel::from_admittance(y, yd, legs);
    EXPECT_LT((b.base_position - s.base_position).norm(), 1e-12);
    EXPECT_LT(b.base_orientation.angularDistance(s.base_orientation), 1e-7);
    EXPECT_LT((b.velocity() - s.velocity()).cwiseAbs().maxCoeff(), 1e-9 * (1 + s.velocity().norm()));
    EXPECT_LT((b.q - s.q).cwiseAbs().maxCoeff(), 1e-12);
    // And the other direction: y -> state -> y.
    VectorAdm y2, yd2;
    RobotModel::to_admittance(b, y2, yd2);
    EXPECT_LT((y2 - y).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT((yd2 - yd).cwiseAbs().maxCoeff(), 1e-9 * (1 + yd.norm()));
    // The model's own copy agrees with the static conversion, and ydot = T v.
    model.update_kinematics(s);
    EXPECT_LT((model.admittance_position() - y).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT((model.admittance_velocity() - yd).cwiseAbs().maxCoeff(), 1e-9 * (1 + yd.norm()));
    EXPECT_LT((model.admittance_jacobian() * s.velocity() - yd).cwiseAbs().maxCoeff(), 1e-9 * (1 + yd.norm()));
  }
}

TEST_F(Fixture, AdmittanceRatesAndBiasMatchFiniteDifferences) {
  constexpr double h = 1e-6;
  RobotModel plus(kScene), minus(kScene);
  int tested = 0;
  for (int n = 0; n < kSamples; ++n) {
    GeneralizedState s = random_state();
    model.update_kinematics(s);
    const VectorAdm& y = model.admittance_position();
    if (std::abs(y[4]) > 1.3 || std::abs(std::abs(y[3]) - M_PI) < 0.2 || std::abs(std::abs(y[5]) - M_PI) < 0.2) {
      continue;  // away from the Euler singularity and the +-pi wrap
    }
    ++tested;
    const VectorNv v = s.velocity();
    plus.update_kinematics(integrate(s, v, h));
    minus.update_kinematics(integrate(s, v, -h));
    VectorAdm fd = (plus.admittance_position() - minus.admittance_position()) / (2 * h);
    const double tol = 1e-5 * (1 + std::pow(v.norm(), 2));
    ASSERT_LT((model.admittance_velocity() - fd).cwiseAbs().maxCoeff(), tol) << "sample " << n;
    VectorAdm fd_bias = (plus.admittance_jacobian() * v - minus.admittance_jacobian() * v) / (2 * h);
    ASSERT_LT((model.admittance_bias() - fd_bias).cwiseAbs().maxCoeff(), 1e-4 * (1 + std::pow(v.norm(), 3)))
        << "sample " << n;
  }
  EXPECT_GT(tested, kSamples / 3);
}

TEST_F(Fixture, EulerConventionIsZyx) {
  const Eigen::Vector3d rpy(0.3, -0.4, 1.2);
  Eigen::Matrix3d R = RobotModel::rotation_from_rpy(rpy);
  Eigen::Matrix3d Rref = (Eigen::AngleAxisd(1.2, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                          Eigen::AngleAxisd(-0.4, Eigen::Vector3d::UnitY()).toRotationMatrix() *
                          Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()).toRotationMatrix());
  EXPECT_LT((R - Rref).norm(), 1e-15);
  EXPECT_LT((RobotModel::rpy_from_rotation(R) - rpy).norm(), 1e-14);
  Eigen::Matrix3d I = RobotModel::body_rate_from_rpy_rate(rpy) * RobotModel::rpy_rate_from_body_rate(rpy);
  EXPECT_LT((I - Eigen::Matrix3d::Identity()).norm(), 1e-14);
}

}  // namespace

namespace {

// The model's outputs (every accessor but the MuJoCo model), for a bit-for-bit comparison of two
// updates.
std::vector<double> outputs(const RobotModel& r) {
  std::vector<double> o;
  auto add = [&o](const auto& x) { o.insert(o.end(), x.data(), x.data() + x.size()); };
  add(r.velocity());
  add(r.mass_matrix());
  add(r.bias());
  add(r.gravity());
  add(r.ee_lambda());
  add(r.ee_coriolis());
  add(r.ee_jacobian());
  add(r.ee_jdot_v());
  add(r.ee_position());
  add(r.ee_rotation());
  add(r.trunk_jacobian());
  add(r.trunk_jdot_v());
  add(r.com());
  add(r.admittance_position());
  add(r.admittance_velocity());
  add(r.admittance_jacobian());
  add(r.admittance_bias());
  for (int f = 0; f < qm::kNumFeet; ++f) {
    add(r.foot_jacobian(f));
    add(r.foot_jdot_v(f));
    add(r.foot_position(f));
  }
  return o;
}

// Pointers to every scalar of a state, so that a test can change each in turn.
std::vector<double*> scalars(GeneralizedState& s) {
  std::vector<double*> p;
  auto add = [&p](auto& x) {
    for (int i = 0; i < int(x.size()); ++i) p.push_back(x.data() + i);
  };
  add(s.base_position);
  add(s.base_orientation.coeffs());
  add(s.base_linear_velocity);
  add(s.base_angular_velocity);
  add(s.q);
  add(s.qd);
  return p;
}

}  // namespace

TEST_F(Fixture, AnUpdateAtTheLastStateIsSkippedAndGivesTheSameOutputsAsAFreshModel) {
  const GeneralizedState s1 = random_state(), s2 = random_state();
  RobotModel fresh(kScene);
  model.update(s1);
  const std::vector<double> at_s1 = outputs(model);
  const Eigen::Vector3d foot_at_s1 = model.foot_position(0);
  EXPECT_EQ(model.reused_updates(), 0);
  model.update(s1);
  model.update_kinematics(s1);  // the kinematics are part of a full update
  EXPECT_EQ(model.reused_updates(), 2);
  EXPECT_EQ(outputs(model), at_s1);

  // Kinematics at s2 (as the arm's IK does between ticks), then the full update at s2: the
  // dynamics are computed, not reused.
  model.update_kinematics(s2);
  EXPECT_EQ(model.reused_updates(), 2);
  EXPECT_NE(model.foot_position(0), foot_at_s1);
  model.update(s2);
  EXPECT_EQ(model.reused_updates(), 2);
  fresh.update(s2);
  EXPECT_EQ(outputs(model), outputs(fresh));

  // Kinematics at s2, then the full update back at s1: all of s1 again, to the bit.
  model.update_kinematics(s2);
  model.update(s1);
  EXPECT_EQ(model.reused_updates(), 3);  // the update_kinematics(s2) right after update(s2)
  EXPECT_EQ(outputs(model), at_s1);

  // Every scalar of the state counts: each one changed in its last bit is a new state.
  GeneralizedState changed = s1;
  for (double* x : scalars(changed)) {
    const double keep = *x;
    *x = std::nextafter(keep, keep + 1.0);
    model.update(changed);
    *x = keep;
    model.update(s1);
  }
  EXPECT_EQ(model.reused_updates(), 3);
  // Bits, not ==: +0.0 and -0.0 are two states.
  GeneralizedState zero = s1, negative_zero = s1;
  zero.qd[0] = 0.0;
  negative_zero.qd[0] = -0.0;
  model.update(zero);
  model.update(negative_zero);
  EXPECT_EQ(model.reused_updates(), 3);
  model.update(negative_zero);
  EXPECT_EQ(model.reused_updates(), 4);
}
