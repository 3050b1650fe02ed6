// Consistency of the robot description: robots/aliengo_kinova.urdf (the source of truth, read
// with urdfdom) against robots/scene.xml + the generated robots/aliengo_kinova.xml (read with
// MuJoCo), plus the nominal pose in config/robot.toml and the sensor conventions.
#include <gtest/gtest.h>
#include <mujoco/mujoco.h>
#include <urdf_parser/urdf_parser.h>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <toml++/toml.h>

#include <cmath>
#include <fstream>
#include <map>
#include <memory>
#include <random>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

namespace {

const std::string kRepo = QM_SOURCE_DIR;
const std::string kUrdfPath = kRepo + "/robots/aliengo_kinova.urdf";
const std::string kScenePath = kRepo + "/robots/scene.xml";
const std::string kConfigPath = kRepo + "/config/robot.toml";

// THE joint order of the stack (robots/README.md), index 0..17.
const std::vector<std::string> kJointOrder = {
    "RF_HAA",           "RF_HFE",           "RF_KFE",           "LF_HAA",           "LF_HFE",
    "LF_KFE",           "RH_HAA",           "RH_HFE",           "RH_KFE",           "LH_HAA",
    "LH_HFE",           "LH_KFE",           "j2n6s300_joint_1", "j2n6s300_joint_2", "j2n6s300_joint_3",
    "j2n6s300_joint_4", "j2n6s300_joint_5", "j2n6s300_joint_6"};
const std::vector<std::string> kFeet = {"RF", "LF", "RH", "LH"};

// Tolerances.
constexpr double kExact = 1e-12;      // numbers copied as text with full precision: only parse rounding
constexpr double kMassTol = 1e-9;     // masses: copied verbatim, the brief's bound
constexpr double kInertiaTol = 1e-9;  // MuJoCo stores the eigen-decomposition; rebuilt tensor error ~1e-16
constexpr double kFkTol = 1e-9;       // ~10 chained double transforms: errors ~1e-15
constexpr double kWrenchTol = 1e-9;   // sensor vs. hand-computed wrench: same arithmetic in double
constexpr double kFloorTol = 1e-3;    // foot sphere bottoms on z=0 (brief's bound; actual ~1e-16)
constexpr double kUnlimited = 1e21;   // URDF +-1e22 means "unlimited"
constexpr double kClearance = 0.01;   // m, minimum gap between an arm link and the trunk box at "stand"

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Quat = Eigen::Quaterniond;

struct Pose {
  Mat3 R = Mat3::Identity();
  Vec3 p = Vec3::Zero();
};

Pose toPose(const urdf::Pose& u) {
  Pose T;
  T.R = Quat(u.rotation.w, u.rotation.x, u.rotation.y, u.rotation.z).toRotationMatrix();
  T.p = Vec3(u.position.x, u.position.y, u.position.z);
  return T;
}

Pose operator*(const Pose& a, const Pose& b) {
  Pose c;
  c.R = a.R * b.R;
  c.p = a.p + a.R * b.p;
  return c;
}

Mat3 mjMat(const mjtNum* q) {  // quaternion (w x y z) -> rotation matrix
  return Quat(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
}

Mat3 siteMat(const mjData* d, int site) {
  Mat3 R;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R(i, j) = d->site_xmat[9 * site + 3 * i + j];
  return R;
}

std::string readFile(const std::string& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// Actuated joints in URDF document order (urdfdom keeps joints in a name-sorted map).
std::vector<std::string> urdfDocumentJointOrder() {
  const std::string text = readFile(kUrdfPath);
  const std::regex tag("<joint\\b([^>]*)>");
  const std::regex name_re("\\bname\\s*=\\s*\"([^\"]*)\"");
  const std::regex type_re("\\btype\\s*=\\s*\"([^\"]*)\"");
  std::vector<std::string> names;
  for (auto it = std::sregex_iterator(text.begin(), text.end(), tag); it != std::sregex_iterator(); ++it) {
    const std::string attrs = (*it)[1];
    std::smatch n, t;
    if (std::regex_search(attrs, n, name_re) && std::regex_search(attrs, t, type_re) && t[1] != "fixed")
      names.push_back(n[1]);
  }
  return names;
}

class RobotDescription : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    urdf_ = urdf::parseURDFFile(kUrdfPath);
    char err[1000] = "";
    model_ = mj_loadXML(kScenePath.c_str(), nullptr, err, sizeof(err));
    load_error_ = err;
  }
  static void TearDownTestSuite() {
    if (model_) mj_deleteModel(model_);
    model_ = nullptr;
    urdf_.reset();
  }
  void SetUp() override {
    ASSERT_TRUE(urdf_) << "urdfdom failed to parse " << kUrdfPath;
    ASSERT_NE(model_, nullptr) << "mj_loadXML(" << kScenePath << "): " << load_error_;
    data_ = mj_makeData(model_);
    ASSERT_NE(data_, nullptr);
  }
  void TearDown() override {
    if (data_) mj_deleteData(data_);
  }

  int id(mjtObj type, const std::string& name) const { return mj_name2id(model_, type, name.c_str()); }
  static bool isActuated(const urdf::JointConstSharedPtr& j) {
    return j->type == urdf::Joint::REVOLUTE || j->type == urdf::Joint::CONTINUOUS;
  }
  static bool unlimited(const urdf::JointConstSharedPtr& j) {
    return j->type == urdf::Joint::CONTINUOUS ||
           (j->limits && (std::abs(j->limits->lower) >= kUnlimited || std::abs(j->limits->upper) >= kUnlimited));
  }

  // World pose of every URDF link for base pose (p, q) and joint angles (HAL order).
  std::map<std::string, Pose> urdfFk(const Pose& base, const std::vector<double>& q) const {
    std::map<std::string, double> angle;
    for (size_t i = 0; i < kJointOrder.size(); ++i) angle[kJointOrder[i]] = q[i];
    std::map<std::string, Pose> out;
    std::vector<std::pair<urdf::LinkConstSharedPtr, Pose>> stack = {{urdf_->getRoot(), base}};
    while (!stack.empty()) {
      auto [link, T] = stack.back();
      stack.pop_back();
      out[link->name] = T;
      for (const auto& j : link->child_joints) {
        Pose Tc = T * toPose(j->parent_to_joint_origin_transform);
        if (isActuated(j)) {
          const Vec3 axis(j->axis.x, j->axis.y, j->axis.z);
          Tc.R = Tc.R * Eigen::AngleAxisd(angle.at(j->name), axis.normalized()).toRotationMatrix();
        }
        stack.push_back({urdf_->getLink(j->child_link_name), Tc});
      }
    }
    return out;
  }

  static urdf::ModelInterfaceSharedPtr urdf_;
  static mjModel* model_;
  static std::string load_error_;
  mjData* data_ = nullptr;
};

urdf::ModelInterfaceSharedPtr RobotDescription::urdf_;
mjModel* RobotDescription::model_ = nullptr;
std::string RobotDescription::load_error_;

TEST_F(RobotDescription, JointOrderIsTheDocumentedOrder) {
  EXPECT_EQ(urdfDocumentJointOrder(), kJointOrder) << "URDF document order";
  int n_actuated = 0;
  for (const auto& [name, j] : urdf_->joints_) n_actuated += isActuated(j) ? 1 : 0;
  EXPECT_EQ(n_actuated, 18);

  // MuJoCo: joint 0 is the free joint "root" on "base", then the 18 hinges in the same order.
  ASSERT_EQ(model_->njnt, 19);
  EXPECT_EQ(model_->jnt_type[0], mjJNT_FREE);
  EXPECT_STREQ(mj_id2name(model_, mjOBJ_JOINT, 0), "root");
  EXPECT_EQ(model_->jnt_bodyid[0], id(mjOBJ_BODY, "base"));
  EXPECT_EQ(model_->nq, 7 + 18);
  EXPECT_EQ(model_->nv, 6 + 18);
  for (int i = 0; i < 18; ++i) {
    const int jid = i + 1;
    EXPECT_EQ(mj_id2name(model_, mjOBJ_JOINT, jid), kJointOrder[i]) << "MuJoCo joint " << jid;
    EXPECT_EQ(model_->jnt_type[jid], mjJNT_HINGE);
    EXPECT_EQ(model_->jnt_qposadr[jid], 7 + i);
    EXPECT_EQ(model_->jnt_dofadr[jid], 6 + i);
  }
  // Actuators: one motor per joint, same order and name, gear 1.
  ASSERT_EQ(model_->nu, 18);
  for (int i = 0; i < 18; ++i) {
    EXPECT_EQ(mj_id2name(model_, mjOBJ_ACTUATOR, i), kJointOrder[i]) << "actuator " << i;
    EXPECT_EQ(model_->actuator_trntype[i], mjTRN_JOINT);
    EXPECT_EQ(model_->actuator_trnid[2 * i], i + 1);
    EXPECT_EQ(model_->actuator_gear[6 * i], 1.0);
    EXPECT_EQ(model_->actuator_dyntype[i], mjDYN_NONE);
    EXPECT_EQ(model_->actuator_gaintype[i], mjGAIN_FIXED);
    EXPECT_EQ(model_->actuator_gainprm[mjNGAIN * i], 1.0);
    EXPECT_EQ(model_->actuator_biastype[i], mjBIAS_NONE);
  }
}

TEST_F(RobotDescription, JointAxesLimitsAndDynamicsMatchUrdf) {
  for (int i = 0; i < 18; ++i) {
    SCOPED_TRACE(kJointOrder[i]);
    const auto j = urdf_->getJoint(kJointOrder[i]);
    ASSERT_TRUE(j);
    const int jid = id(mjOBJ_JOINT, kJointOrder[i]);
    ASSERT_GE(jid, 0);
    const Vec3 axis = Vec3(j->axis.x, j->axis.y, j->axis.z).normalized();
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(model_->jnt_axis[3 * jid + k], axis[k], kExact);
    for (int k = 0; k < 3; ++k) EXPECT_EQ(model_->jnt_pos[3 * jid + k], 0.0);  // joint at the body origin
    ASSERT_TRUE(j->limits);
    if (unlimited(j)) {
      EXPECT_FALSE(model_->jnt_limited[jid]);
    } else {
      EXPECT_TRUE(model_->jnt_limited[jid]);
      EXPECT_NEAR(model_->jnt_range[2 * jid], j->limits->lower, kExact);
      EXPECT_NEAR(model_->jnt_range[2 * jid + 1], j->limits->upper, kExact);
    }
    const int dof = model_->jnt_dofadr[jid];
    ASSERT_TRUE(j->dynamics);
    EXPECT_NEAR(model_->dof_damping[dof], j->dynamics->damping, kExact);
    EXPECT_NEAR(model_->dof_frictionloss[dof], j->dynamics->friction, kExact);
  }
  // The HFE joints are the unlimited ones (URDF +-1e22).
  for (const auto& leg : kFeet) EXPECT_FALSE(model_->jnt_limited[id(mjOBJ_JOINT, leg + "_HFE")]);
}

TEST_F(RobotDescription, EffortLimitsMatchActuatorCtrlRange) {
  for (int i = 0; i < 18; ++i) {
    SCOPED_TRACE(kJointOrder[i]);
    const auto j = urdf_->getJoint(kJointOrder[i]);
    ASSERT_TRUE(j && j->limits);
    EXPECT_GT(j->limits->effort, 0.0);
    EXPECT_TRUE(model_->actuator_ctrllimited[i]);
    EXPECT_NEAR(model_->actuator_ctrlrange[2 * i], -j->limits->effort, kExact);
    EXPECT_NEAR(model_->actuator_ctrlrange[2 * i + 1], j->limits->effort, kExact);
  }
}

TEST_F(RobotDescription, LinkMassesAndInertiasMatchUrdf) {
  // One MJCF body per URDF link, nothing else (body 0 is the world).
  EXPECT_EQ(model_->nbody - 1, static_cast<int>(urdf_->links_.size()));
  double total = 0.0;
  for (const auto& [name, link] : urdf_->links_) {
    SCOPED_TRACE(name);
    const int b = id(mjOBJ_BODY, name);
    ASSERT_GE(b, 1) << "no MJCF body for URDF link";
    double mass = 0.0;
    Vec3 com = Vec3::Zero();
    Mat3 I = Mat3::Zero();
    if (link->inertial) {
      const auto& in = *link->inertial;
      mass = in.mass;
      const Pose T = toPose(in.origin);
      com = T.p;
      Mat3 Ic;
      Ic << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
      I = T.R * Ic * T.R.transpose();  // in the link frame, about the COM
    }
    total += mass;
    EXPECT_NEAR(model_->body_mass[b], mass, kMassTol);
    if (mass == 0.0) {
      // Massless frames: zero inertia and the inertial frame at the body origin (xfrc_applied on
      // such a body, e.g. the end effector, acts at xipos = the body origin).
      for (int k = 0; k < 3; ++k) EXPECT_EQ(model_->body_inertia[3 * b + k], 0.0);
      for (int k = 0; k < 3; ++k) EXPECT_EQ(model_->body_ipos[3 * b + k], 0.0);
      continue;
    }
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(model_->body_ipos[3 * b + k], com[k], kExact);
    const Mat3 R = mjMat(model_->body_iquat + 4 * b);
    const Vec3 diag(model_->body_inertia[3 * b], model_->body_inertia[3 * b + 1], model_->body_inertia[3 * b + 2]);
    const Mat3 Imj = R * diag.asDiagonal() * R.transpose();
    EXPECT_LT((Imj - I).cwiseAbs().maxCoeff(), kInertiaTol) << "URDF\n" << I << "\nMuJoCo\n" << Imj;
  }
  EXPECT_NEAR(mj_getTotalmass(model_), total, kMassTol);
}

TEST_F(RobotDescription, ForwardKinematicsMatchesUrdfAtRandomConfigurations) {
  std::mt19937 rng(12345);
  std::uniform_real_distribution<double> u(0.0, 1.0), pos(-2.0, 2.0);
  std::normal_distribution<double> gauss;
  for (int trial = 0; trial < 50; ++trial) {
    SCOPED_TRACE("trial " + std::to_string(trial));
    std::vector<double> q(18);
    for (int i = 0; i < 18; ++i) {
      const auto j = urdf_->getJoint(kJointOrder[i]);
      const double lo = unlimited(j) ? -M_PI : j->limits->lower;
      const double hi = unlimited(j) ? M_PI : j->limits->upper;
      q[i] = lo + (hi - lo) * u(rng);
    }
    Pose base;
    base.p = Vec3(pos(rng), pos(rng), pos(rng));
    const Quat bq = Quat(gauss(rng), gauss(rng), gauss(rng), gauss(rng)).normalized();
    base.R = bq.toRotationMatrix();

    mj_resetData(model_, data_);
    for (int k = 0; k < 3; ++k) data_->qpos[k] = base.p[k];
    data_->qpos[3] = bq.w();
    data_->qpos[4] = bq.x();
    data_->qpos[5] = bq.y();
    data_->qpos[6] = bq.z();
    for (int i = 0; i < 18; ++i) data_->qpos[7 + i] = q[i];
    mj_kinematics(model_, data_);

    const auto fk = urdfFk(base, q);
    ASSERT_EQ(fk.size(), urdf_->links_.size());
    for (const auto& [name, T] : fk) {
      const int b = id(mjOBJ_BODY, name);
      ASSERT_GE(b, 1) << name;
      const Vec3 p(data_->xpos[3 * b], data_->xpos[3 * b + 1], data_->xpos[3 * b + 2]);
      EXPECT_LT((p - T.p).norm(), kFkTol) << name << " position";
      EXPECT_LT((mjMat(data_->xquat + 4 * b) - T.R).cwiseAbs().maxCoeff(), kFkTol) << name << " orientation";
    }
  }
}

TEST_F(RobotDescription, SitesAndSensorsExist) {
  const std::map<std::string, std::string> site_body = {
      {"imu", "unitree_imu"}, {"wrist_ft", "wrist_ft_link"}, {"end_effector", "j2n6s300_end_effector"},
      {"RF_foot", "RF_FOOT"}, {"LF_foot", "LF_FOOT"},        {"RH_foot", "RH_FOOT"},
      {"LH_foot", "LH_FOOT"}};
  for (const auto& [site, body] : site_body) {
    SCOPED_TRACE(site);
    const int s = id(mjOBJ_SITE, site);
    ASSERT_GE(s, 0);
    EXPECT_EQ(model_->site_bodyid[s], id(mjOBJ_BODY, body));
    for (int k = 0; k < 3; ++k) EXPECT_EQ(model_->site_pos[3 * s + k], 0.0);  // at the body origin
    EXPECT_EQ(model_->site_quat[4 * s], 1.0);                                 // body orientation
  }
  struct Expect {
    const char* name;
    mjtSensor type;
    int dim;
    const char* site;
  };
  const Expect sensors[] = {{"imu_quat", mjSENS_FRAMEQUAT, 4, "imu"},
                            {"imu_gyro", mjSENS_GYRO, 3, "imu"},
                            {"imu_acc", mjSENS_ACCELEROMETER, 3, "imu"},
                            {"wrist_force", mjSENS_FORCE, 3, "wrist_ft"},
                            {"wrist_torque", mjSENS_TORQUE, 3, "wrist_ft"}};
  EXPECT_EQ(model_->nsensor, 5);
  for (const auto& e : sensors) {
    SCOPED_TRACE(e.name);
    const int s = id(mjOBJ_SENSOR, e.name);
    ASSERT_GE(s, 0);
    EXPECT_EQ(model_->sensor_type[s], e.type);
    EXPECT_EQ(model_->sensor_dim[s], e.dim);
    EXPECT_EQ(model_->sensor_objtype[s], mjOBJ_SITE);
    EXPECT_EQ(model_->sensor_objid[s], id(mjOBJ_SITE, e.site));
    EXPECT_EQ(model_->sensor_noise[s], 0.0);
  }
  // The IMU frame is the trunk frame.
  const int imu_body = id(mjOBJ_BODY, "unitree_imu");
  for (int k = 0; k < 3; ++k) EXPECT_EQ(model_->body_pos[3 * imu_body + k], 0.0);
  EXPECT_EQ(model_->body_quat[4 * imu_body], 1.0);
}

TEST_F(RobotDescription, SceneTimestepFloorAndContactBits) {
  EXPECT_EQ(model_->opt.timestep, 0.001);
  const int floor = id(mjOBJ_GEOM, "floor");
  ASSERT_GE(floor, 0);
  EXPECT_EQ(model_->geom_type[floor], mjGEOM_PLANE);
  EXPECT_EQ(model_->geom_bodyid[floor], 0);
  EXPECT_EQ(model_->geom_contype[floor], 1);
  EXPECT_EQ(model_->geom_conaffinity[floor], 1);
  auto collide = [&](int a, int b) {
    return (model_->geom_contype[a] & model_->geom_conaffinity[b]) ||
           (model_->geom_contype[b] & model_->geom_conaffinity[a]);
  };
  int robot_colliders = 0;
  for (int a = 0; a < model_->ngeom; ++a) {
    if (model_->geom_bodyid[a] == 0) continue;
    if (model_->geom_contype[a] || model_->geom_conaffinity[a]) {
      ++robot_colliders;
      EXPECT_EQ(model_->geom_contype[a], 2) << mj_id2name(model_, mjOBJ_GEOM, a);
      EXPECT_EQ(model_->geom_conaffinity[a], 1) << mj_id2name(model_, mjOBJ_GEOM, a);
      EXPECT_TRUE(collide(a, floor)) << mj_id2name(model_, mjOBJ_GEOM, a);
    }
    for (int b = a + 1; b < model_->ngeom; ++b) {
      if (model_->geom_bodyid[b] == 0) continue;
      EXPECT_FALSE(collide(a, b)) << mj_id2name(model_, mjOBJ_GEOM, a) << " / " << mj_id2name(model_, mjOBJ_GEOM, b);
    }
  }
  EXPECT_GT(robot_colliders, 20);
  for (const auto& leg : kFeet) {
    const int g = id(mjOBJ_GEOM, leg + "_FOOT_collision0");
    ASSERT_GE(g, 0);
    EXPECT_EQ(model_->geom_type[g], mjGEOM_SPHERE);
    EXPECT_EQ(model_->geom_size[3 * g], 0.0265);
  }
}

TEST_F(RobotDescription, StandKeyframeMatchesConfigAndStands) {
  const int key = id(mjOBJ_KEY, "stand");
  ASSERT_GE(key, 0);
  const mjtNum* kq = model_->key_qpos + model_->nq * key;

  // Same numbers as config/robot.toml [nominal] (the generator's source).
  const toml::table cfg = toml::parse_file(kConfigPath);
  const auto* pos = cfg["nominal"]["base_position"].as_array();
  const auto* quat = cfg["nominal"]["base_orientation_wxyz"].as_array();
  const auto* joints = cfg["nominal"]["joint_positions"].as_array();
  ASSERT_TRUE(pos && quat && joints);
  ASSERT_EQ(pos->size(), 3u);
  ASSERT_EQ(quat->size(), 4u);
  ASSERT_EQ(joints->size(), 18u);
  std::vector<double> nominal;
  for (const auto* a : {pos, quat, joints})
    for (const auto& v : *a) nominal.push_back(v.value<double>().value());
  for (int i = 0; i < model_->nq; ++i) EXPECT_EQ(kq[i], nominal[i]) << "qpos[" << i << "]";

  // Within the joint limits.
  for (int i = 0; i < 18; ++i) {
    const int jid = i + 1;
    if (!model_->jnt_limited[jid]) continue;
    EXPECT_GE(kq[7 + i], model_->jnt_range[2 * jid]) << kJointOrder[i];
    EXPECT_LE(kq[7 + i], model_->jnt_range[2 * jid + 1]) << kJointOrder[i];
  }

  mj_resetDataKeyframe(model_, data_, key);
  mj_forward(model_, data_);
  // Trunk level.
  const int base = id(mjOBJ_BODY, "base");
  const Mat3 Rb = mjMat(data_->xquat + 4 * base);
  EXPECT_LT((Rb - Mat3::Identity()).cwiseAbs().maxCoeff(), kExact);
  // Four foot sphere bottoms on the floor, feet under the hips.
  for (const auto& leg : kFeet) {
    const int g = id(mjOBJ_GEOM, leg + "_FOOT_collision0");
    const double bottom = data_->geom_xpos[3 * g + 2] - model_->geom_size[3 * g];
    EXPECT_LT(std::abs(bottom), kFloorTol) << leg;
    const int hip = id(mjOBJ_BODY, leg + "_thigh");
    EXPECT_NEAR(data_->geom_xpos[3 * g], data_->xpos[3 * hip], 1e-9) << leg << " foot under hip (x)";
    EXPECT_NEAR(data_->geom_xpos[3 * g + 1], data_->xpos[3 * hip + 1], 1e-9) << leg << " foot under hip (y)";
  }
  // The only contacts are the four feet on the floor.
  EXPECT_EQ(data_->ncon, 4);
  for (int c = 0; c < data_->ncon; ++c) {
    const std::string g1 = mj_id2name(model_, mjOBJ_GEOM, data_->contact[c].geom1);
    const std::string g2 = mj_id2name(model_, mjOBJ_GEOM, data_->contact[c].geom2);
    EXPECT_TRUE((g1 == "floor" && g2.find("_FOOT_") != std::string::npos) ||
                (g2 == "floor" && g1.find("_FOOT_") != std::string::npos))
        << g1 << " / " << g2;
  }

  // Arm: end effector in front of and above the trunk (box 0.647 x 0.15 x 0.112 at the base origin).
  const Vec3 hb(0.647 / 2, 0.15 / 2, 0.112 / 2);
  const Vec3 pb(data_->xpos[3 * base], data_->xpos[3 * base + 1], data_->xpos[3 * base + 2]);
  const int ee = id(mjOBJ_SITE, "end_effector");
  const Vec3 pee = Rb.transpose() *
                   (Vec3(data_->site_xpos[3 * ee], data_->site_xpos[3 * ee + 1], data_->site_xpos[3 * ee + 2]) - pb);
  EXPECT_GT(pee.x(), 0.2) << "EE in front of the trunk centre";
  EXPECT_GT(pee.z(), hb.z() + 0.2) << "EE above the trunk";
  EXPECT_LT(std::abs(pee.y()), 0.05) << "EE on the trunk's centre line";

  // No arm link (joint_1 onwards) penetrates the trunk box: every point of each cylinder's axis
  // is farther than radius + clearance from the box (the cylinder lies within that swept ball).
  for (int g = 0; g < model_->ngeom; ++g) {
    const std::string body = mj_id2name(model_, mjOBJ_BODY, model_->geom_bodyid[g]);
    if (body.rfind("j2n6s300_link_", 0) != 0 || body == "j2n6s300_link_base") continue;
    ASSERT_EQ(model_->geom_type[g], mjGEOM_CYLINDER) << body;
    const double r = model_->geom_size[3 * g], h = model_->geom_size[3 * g + 1];
    const Vec3 c(data_->geom_xpos[3 * g], data_->geom_xpos[3 * g + 1], data_->geom_xpos[3 * g + 2]);
    const Vec3 axis(data_->geom_xmat[9 * g + 2], data_->geom_xmat[9 * g + 5], data_->geom_xmat[9 * g + 8]);
    for (int s = 0; s <= 20; ++s) {
      const Vec3 pw = c + axis * (-h + 2 * h * s / 20.0);
      const Vec3 p = Rb.transpose() * (pw - pb);
      const Vec3 outside = (p.cwiseAbs() - hb).cwiseMax(0.0);
      EXPECT_GT(outside.norm(), r + kClearance) << body << " sample " << s;
      EXPECT_GT(pw.z(), r + kClearance) << body << " above the floor";
    }
  }
}

// IMU conventions (the IMU frame is the trunk frame): imu_quat = trunk orientation in the world
// (w x y z), imu_gyro = trunk angular velocity in the trunk frame (= free-joint qvel[3:6]),
// imu_acc = specific force in the trunk frame, i.e. +9.81 along the world up axis at rest.
TEST_F(RobotDescription, ImuReadsTrunkOrientationRateAndSpecificForce) {
  const int qs = id(mjOBJ_SENSOR, "imu_quat"), gs = id(mjOBJ_SENSOR, "imu_gyro"), as = id(mjOBJ_SENSOR, "imu_acc");
  ASSERT_GE(qs, 0);
  ASSERT_GE(gs, 0);
  ASSERT_GE(as, 0);
  std::mt19937 rng(3);
  std::normal_distribution<double> gauss;
  for (int trial = 0; trial < 10; ++trial) {
    SCOPED_TRACE("trial " + std::to_string(trial));
    mj_resetDataKeyframe(model_, data_, id(mjOBJ_KEY, "stand"));
    const Quat bq = Quat(gauss(rng), gauss(rng), gauss(rng), gauss(rng)).normalized();
    data_->qpos[2] = 2.0;  // in the air: no contacts
    data_->qpos[3] = bq.w();
    data_->qpos[4] = bq.x();
    data_->qpos[5] = bq.y();
    data_->qpos[6] = bq.z();
    const Vec3 omega(gauss(rng), gauss(rng), gauss(rng));  // trunk frame
    for (int k = 0; k < 3; ++k) data_->qvel[3 + k] = omega[k];
    mj_forward(model_, data_);
    mju_zero(data_->qacc, model_->nv);  // trunk origin (= IMU site) not accelerating
    mj_rnePostConstraint(model_, data_);
    mj_sensorAcc(model_, data_);
    const mjtNum* q = data_->sensordata + model_->sensor_adr[qs];
    EXPECT_NEAR(std::abs(Quat(q[0], q[1], q[2], q[3]).dot(bq)), 1.0, kExact);
    const Vec3 gyro(data_->sensordata + model_->sensor_adr[gs]);
    EXPECT_LT((gyro - omega).norm(), kExact);
    const Vec3 acc(data_->sensordata + model_->sensor_adr[as]);
    const Vec3 g(model_->opt.gravity[0], model_->opt.gravity[1], model_->opt.gravity[2]);
    EXPECT_NEAR(g.z(), -9.81, kExact);
    EXPECT_LT((acc - bq.toRotationMatrix().transpose() * (-g)).norm(), kWrenchTol);
  }
}

// MuJoCo's force/torque sensors report the interaction wrench that the parent body
// (j2n6s300_link_6) exerts on the child subtree (wrist_ft_link + j2n6s300_end_effector),
// expressed in the wrist_ft site frame, torque about the site origin. Everything beyond the
// sensor is massless, so that wrench is exactly minus the external wrench applied beyond the
// sensor, whatever the robot's motion: reading = -(R_site^T f, R_site^T (tau + (p - p_site) x f)).
TEST_F(RobotDescription, WristFtSensorReadsMinusTheAppliedWrench) {
  const int key = id(mjOBJ_KEY, "stand");
  const int ee_body = id(mjOBJ_BODY, "j2n6s300_end_effector");
  const int site = id(mjOBJ_SITE, "wrist_ft");
  const int fs = id(mjOBJ_SENSOR, "wrist_force");
  const int ts = id(mjOBJ_SENSOR, "wrist_torque");
  ASSERT_GE(key, 0);
  ASSERT_GE(ee_body, 0);
  ASSERT_GE(site, 0);
  ASSERT_GE(fs, 0);
  ASSERT_GE(ts, 0);
  const Vec3 f(12.0, -7.0, 25.0), tau(1.5, -0.5, 2.0);  // world frame, applied at the EE body's xipos

  auto check = [&](const char* what) {
    SCOPED_TRACE(what);
    const Mat3 Rs = siteMat(data_, site);
    const Vec3 ps(data_->site_xpos[3 * site], data_->site_xpos[3 * site + 1], data_->site_xpos[3 * site + 2]);
    const Vec3 pa(data_->xipos[3 * ee_body], data_->xipos[3 * ee_body + 1], data_->xipos[3 * ee_body + 2]);
    const Vec3 f_exp = -(Rs.transpose() * f);
    const Vec3 t_exp = -(Rs.transpose() * (tau + (pa - ps).cross(f)));
    const Vec3 f_read(data_->sensordata + model_->sensor_adr[fs]);
    const Vec3 t_read(data_->sensordata + model_->sensor_adr[ts]);
    EXPECT_LT((f_read - f_exp).norm(), kWrenchTol)
        << "read " << f_read.transpose() << " expected " << f_exp.transpose();
    EXPECT_LT((t_read - t_exp).norm(), kWrenchTol)
        << "read " << t_read.transpose() << " expected " << t_exp.transpose();
    // The lever arm is the 0.16 m site -> EE offset, so the torque is not trivially tau.
    EXPECT_NEAR((pa - ps).norm(), 0.16, 1e-12);
  };
  auto apply = [&]() {
    mju_zero(data_->xfrc_applied, 6 * model_->nbody);
    for (int k = 0; k < 3; ++k) {
      data_->xfrc_applied[6 * ee_body + k] = f[k];
      data_->xfrc_applied[6 * ee_body + 3 + k] = tau[k];
    }
  };

  // 1) Static: standing keyframe, zero velocity, zero acceleration imposed (gravity on).
  mj_resetDataKeyframe(model_, data_, key);
  apply();
  mj_forward(model_, data_);
  mju_zero(data_->qacc, model_->nv);
  mj_rnePostConstraint(model_, data_);
  mj_sensorAcc(model_, data_);
  check("static, qacc = 0");

  // 2) Zero wrench reads zero (no tool mass beyond the sensor).
  mju_zero(data_->xfrc_applied, 6 * model_->nbody);
  mj_forward(model_, data_);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(data_->sensordata[model_->sensor_adr[fs] + k], 0.0, kWrenchTol);
    EXPECT_NEAR(data_->sensordata[model_->sensor_adr[ts] + k], 0.0, kWrenchTol);
  }

  // 3) Moving: random joint velocities, the accelerations MuJoCo computes (massless subtree).
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  mj_resetDataKeyframe(model_, data_, key);
  for (int i = 0; i < model_->nv; ++i) data_->qvel[i] = u(rng);
  apply();
  mj_forward(model_, data_);
  check("moving, mj_forward");
}

}  // namespace
