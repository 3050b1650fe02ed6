#include "qm/wbc/whole_body_controller.hpp"

#include <fstream>
#include <iterator>
#include <random>

#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include "qm/common/robot_config.hpp"
#include "shipped_wbc_config.hpp"

namespace qm::wbc {
namespace {

using model::GeneralizedState;
using model::kNv;
using model::RobotModel;

const std::string kSource = QM_SOURCE_DIR;

WbcConfig config(Mode mode) {
  return test_support::shipped_wbc_config(mode);
}

GeneralizedState random_state(std::mt19937& rng) {
  std::uniform_real_distribution<double> U(-1, 1);
  NominalPose p = load_nominal_pose(Config::load(kSource + "/config/robot.toml"));
  GeneralizedState s;
  s.base_position = Eigen::Vector3d(p.base_position[0], p.base_position[1], p.base_position[2]) +
                    0.02 * Eigen::Vector3d(U(rng), U(rng), U(rng));
  s.base_orientation = Eigen::AngleAxisd(0.3 * U(rng), Eigen::Vector3d::UnitZ()) *
                       Eigen::AngleAxisd(0.1 * U(rng), Eigen::Vector3d::UnitY()) *
                       Eigen::AngleAxisd(0.1 * U(rng), Eigen::Vector3d::UnitX());
  s.base_linear_velocity = 0.2 * Eigen::Vector3d(U(rng), U(rng), U(rng));
  s.base_angular_velocity = 0.3 * Eigen::Vector3d(U(rng), U(rng), U(rng));
  for (int i = 0; i < kNumJoints; ++i) {
    s.q[i] = p.joint_positions[i] + 0.15 * U(rng);
    s.qd[i] = 0.3 * U(rng);
  }
  return s;
}

WbcInputs random_inputs(const RobotModel& m, std::mt19937& rng) {
  std::uniform_real_distribution<double> U(-1, 1);
  WbcInputs in;
  for (int i = 0; i < admittance::kNumCoordinates; ++i) {
    in.p[i] = m.admittance_position()[i] + 0.01 * U(rng);
    in.q0[i] = m.admittance_position()[i] + 0.01 * U(rng);
    in.u[i] = m.admittance_velocity()[i] + 0.05 * U(rng);
    in.u_dot[i] = 0.5 * U(rng);
    in.tau[i] = (i == 2 ? 268.0 : 0.0) + 10 * U(rng);
  }
  in.ee_wrench_world << 10 * U(rng), 10 * U(rng), 10 * U(rng), U(rng), U(rng), U(rng);
  in.ee_target.position = m.ee_position() + 0.02 * Eigen::Vector3d(U(rng), U(rng), U(rng));
  in.ee_target.orientation = Eigen::Quaterniond(m.ee_rotation());
  return in;
}

class WbcProperties : public ::testing::TestWithParam<Mode> {};

TEST_P(WbcProperties, AtRandomStatesTheSolutionIsPhysicalAndTheHierarchyStrict) {
  RobotModel m(kSource + "/robots/scene.xml");
  WholeBodyController wbc(config(GetParam()));
  std::mt19937 rng(11);
  char err[1000];
  mjModel* mj = mj_loadXML((kSource + "/robots/scene.xml").c_str(), nullptr, err, sizeof(err));
  ASSERT_NE(mj, nullptr) << err;
  // Forward dynamics without contacts or passive forces: the stance forces are applied as the
  // external generalized force J_st^T F, so MuJoCo must produce exactly the solved vdot.
  mj->opt.disableflags |= mjDSBL_CONTACT | mjDSBL_PASSIVE | mjDSBL_FRICTIONLOSS | mjDSBL_ACTUATION;
  mjData* d = mj_makeData(mj);
  for (int trial = 0; trial < 200; ++trial) {
    GeneralizedState s = random_state(rng);
    m.update(s);
    WbcInputs in = random_inputs(m, rng);
    WbcOutput out = wbc.compute(m, in);
    ASSERT_TRUE(out.ok) << "trial " << trial;
    const HierarchicalQp& hqp = wbc.hqp();

    // Level 1 equalities: the floating-base equations of motion to 1e-8, feet not accelerating.
    model::Vector6 base = m.mass_matrix().topRows<6>() * out.vdot + m.bias().head<6>() - out.stance_wrench -
                          (m.ee_jacobian().transpose() * in.ee_wrench_world).head<6>();
    EXPECT_LT(base.norm(), 1e-8) << "trial " << trial;
    for (int f = 0; f < kNumFeet; ++f) {
      Eigen::Vector3d acc = m.foot_jacobian(f) * out.vdot + m.foot_jdot_v(f);
      EXPECT_LT(acc.norm(), 1e-8) << "trial " << trial << " foot " << f;
    }
    // Torque limits and friction pyramids to solver tolerance.
    const WbcConfig& c = wbc.config();
    for (int i = 0; i < kNumJoints; ++i) EXPECT_LE(std::abs(out.tau[i]), c.torque_limit[i] + 1e-6) << i;
    for (int f = 0; f < kNumFeet; ++f) {
      const Eigen::Vector3d& F = out.foot_force[f];
      EXPECT_GE(F.z(), -1e-6);
      EXPECT_LE(std::abs(F.x()), c.mu * F.z() + 1e-6);
      EXPECT_LE(std::abs(F.y()), c.mu * F.z() + 1e-6);
    }
    EXPECT_LT(hqp.reports()[1].inequality_violation, 1e-6);  // qpOASES tolerance

    // A lower level never worsens a higher one: compare with the higher levels solved alone.
    // Both from a new solver: the controller's own started its levels of inequalities from the
    // last trial's solution, which moves each QP's start and so its answer within the solver's
    // tolerance (1e-4 of a residual at these random states), not the hierarchy.
    HierarchicalQp full;
    Eigen::VectorXd x_full;
    ASSERT_TRUE(full.solve(wbc.levels(), int(kNv + 3 * kNumFeet), x_full));
    for (std::size_t k = 1; k < wbc.levels().size(); ++k) {
      HierarchicalQp alone;
      std::vector<Level> prefix(wbc.levels().begin(), wbc.levels().begin() + k);
      Eigen::VectorXd x;
      ASSERT_TRUE(alone.solve(prefix, int(kNv + 3 * kNumFeet), x));
      for (std::size_t j = 0; j < k; ++j) {
        const double r = alone.reports()[j].equality_residual;
        EXPECT_LE(full.reports()[j].equality_residual, r + 1e-6 * (1 + r))
            << "trial " << trial << ": level " << j + 1 << " got worse when level " << k + 1 << " was added";
      }
    }

    // The torques reproduce the accelerations in MuJoCo's forward dynamics.
    m.to_mujoco(s, d->qpos, d->qvel);
    mju_zero(d->qfrc_applied, mj->nv);
    model::VectorNv gen = m.ee_jacobian().transpose() * in.ee_wrench_world;
    for (int f = 0; f < kNumFeet; ++f) gen += m.foot_jacobian(f).transpose() * out.foot_force[f];
    for (int i = 0; i < kNumJoints; ++i) gen[6 + i] += out.tau[i];
    // v order == MuJoCo dof order for this model (robot_model.hpp checks by name).
    for (int i = 0; i < kNv; ++i) d->qfrc_applied[i] = gen[i];
    mj_forward(mj, d);
    for (int i = 0; i < kNv; ++i)
      EXPECT_NEAR(d->qacc[i], out.vdot[i], 1e-6 * (1 + std::abs(out.vdot[i]))) << "trial " << trial << " dof " << i;
  }
  mj_deleteData(d);
  mj_deleteModel(mj);
}

INSTANTIATE_TEST_SUITE_P(BothModes, WbcProperties, ::testing::Values(Mode::kOurs, Mode::kCi),
                         [](const auto& info) { return std::string(mode_name(info.param)); });

TEST(WholeBodyController, TracksTheProxyExactlyWhenNoLimitIsActive) {
  // At rest at the nominal pose, with the proxy on the robot: level 2 (eq. 11) must hold exactly,
  // so a sign or index error in the tracking task cannot pass.
  RobotModel m(kSource + "/robots/scene.xml");
  GeneralizedState s = model::standing_state(load_nominal_pose(Config::load(kSource + "/config/robot.toml")));
  m.update(s);
  WholeBodyController wbc(config(Mode::kOurs));
  WbcInputs in;
  for (int i = 0; i < admittance::kNumCoordinates; ++i) in.p[i] = m.admittance_position()[i];
  in.p[0] += 0.0001;  // the proxy 0.1 mm ahead in x: 0.4 m/s^2, inside the mu = 0.1 cone
  in.u_dot[8] = 0.3;  // and accelerating arm joint 3
  WbcOutput out = wbc.compute(m, in);
  ASSERT_TRUE(out.ok);
  EXPECT_LT(wbc.hqp().reports()[1].active_inequalities, 1);
  EXPECT_LT(wbc.hqp().reports()[2].equality_residual, 1e-8);
  const model::VectorAdm yddot = m.admittance_jacobian() * out.vdot + m.admittance_bias();
  const admittance::Gains& g = wbc.config().tracking[0];
  EXPECT_NEAR(yddot[0], g.Ks / g.Ms * 0.0001, 1e-8);  // eq. 11 with u = ydot = 0
  EXPECT_NEAR(yddot[8], 0.3, 1e-8);
}

TEST(WholeBodyController, AnArmProxySaturatedOnTheAppliedTorqueMakesItsJointApplyTheBound) {
  // The proxy on the robot at rest: tracking alone applies the holding torque, well inside the
  // limit. With the flag (either side) the joint applies the bound exactly, and the other joints
  // keep their tracking; with arm_limit_on = "tracking_force" the flag asks nothing of the WBC.
  RobotModel m(kSource + "/robots/scene.xml");
  GeneralizedState s = model::standing_state(load_nominal_pose(Config::load(kSource + "/config/robot.toml")));
  m.update(s);
  WbcInputs in;
  for (int i = 0; i < admittance::kNumCoordinates; ++i) in.p[i] = m.admittance_position()[i];
  in.ee_wrench_world << 8.0, 0.0, -6.0, 0.0, 0.0, 0.0;  // a push on the hand: the row's J_e^T F_e term counts
  const int joint = kFirstArmJoint + 1, coordinate = admittance::kFirstArmCoordinate + 1;
  WbcConfig shipped = config(Mode::kOurs);
  WholeBodyController free_wbc(shipped);
  const WbcOutput free = free_wbc.compute(m, in);
  ASSERT_TRUE(free.ok);
  ASSERT_LT(std::abs(free.tau[joint]), 0.9 * free_wbc.config().arm_bound[1]);
  // A bound 1 N m beyond the holding torque: the arm's reaction stays within what the legs give.
  const double limit = std::abs(free.tau[joint]) + 1.0;
  shipped.arm_bound[1] = limit;
  for (int side : {-1, 1}) {
    WholeBodyController wbc(shipped);
    in.saturated[coordinate] = int8_t(side);
    const WbcOutput out = wbc.compute(m, in);
    ASSERT_TRUE(out.ok);
    EXPECT_NEAR(out.tau[joint], side * limit, 1e-6) << "side " << side;
    const model::VectorAdm yddot = m.admittance_jacobian() * out.vdot + m.admittance_bias();
    EXPECT_NEAR(yddot[0], 0.0, 1e-4);  // the trunk still tracks its proxy (0.1-1 m/s^2 when it cannot)
    WbcConfig literal = shipped;
    literal.saturated_arm_applies_bound = false;
    WholeBodyController literal_wbc(literal);
    const WbcOutput unchanged = literal_wbc.compute(m, in);
    ASSERT_TRUE(unchanged.ok);
    EXPECT_NEAR(unchanged.tau[joint], free.tau[joint], 1e-9);
  }
}

TEST(WholeBodyController, ConfigRefusesBadValuesByName) {
  std::array<double, kNumJoints> effort;
  effort.fill(40);
  Config adm = Config::load(kSource + "/config/admittance.toml");
  try {
    load_wbc_config(Config::parse("[wbc]\nmode='best'\nmu=0.1\n", "w.toml"), adm, effort);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("w.toml: wbc.mode"), std::string::npos) << e.what();
  }
  try {
    load_wbc_config(Config::parse("[wbc]\nmu=-0.1\n", "w.toml"), adm, effort);
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()), "w.toml: wbc.mu: must be positive");
  }
}

TEST(WholeBodyController, ConfigRefusesUnknownKeysOfBothFiles) {
  std::array<double, kNumJoints> effort;
  effort.fill(40);
  auto text_of = [](const std::string& path) {
    std::ifstream f(path);
    return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  };
  auto error = [&](const Config& wbc, const Config& adm) {
    try {
      load_wbc_config(wbc, adm, effort);
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  std::string wbc_text = text_of(kSource + "/config/wbc.toml");
  std::string adm_text = text_of(kSource + "/config/admittance.toml");
  EXPECT_EQ(error(Config::parse(wbc_text, "wbc.toml"), Config::parse(adm_text, "admittance.toml")), "");
  std::string bad = wbc_text;
  bad.replace(bad.find("max_in_a_row"), 12, "max_in_row");
  EXPECT_EQ(error(Config::parse(bad, "wbc.toml"), Config::parse(adm_text, "admittance.toml")),
            "wbc.toml: failure.max_in_row: unknown key (did you mean 'failure.max_in_a_row'?)");
  // admittance.toml is qm_admittance's file too: the WBC accepts all of it and nothing else.
  bad = adm_text;
  bad.replace(bad.find("[bounds]"), 8, "[bounds]\ntrunk_x = [0.0, 1.0]");
  EXPECT_EQ(error(Config::parse(wbc_text, "wbc.toml"), Config::parse(bad, "admittance.toml")),
            "admittance.toml: bounds.trunk_x: unknown key (did you mean 'bounds.trunk_z'?)");
}

}  // namespace
}  // namespace qm::wbc
