#include "qm/robot_model/robot_model.hpp"

#include <cstring>
#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>
#include <mujoco/mujoco.h>

namespace qm::model {

GeneralizedState standing_state(const NominalPose& p) {
  GeneralizedState s;
  s.base_position = Eigen::Vector3d(p.base_position[0], p.base_position[1], p.base_position[2]);
  s.base_orientation = Eigen::Quaterniond(p.base_orientation_wxyz[0], p.base_orientation_wxyz[1],
                                          p.base_orientation_wxyz[2], p.base_orientation_wxyz[3]);
  for (int i = 0; i < kNumJoints; ++i) s.q[i] = p.joint_positions[i];
  return s;
}

namespace {

int require_id(const mjModel* m, int type, const std::string& name, const char* what, const std::string& path) {
  int id = mj_name2id(m, type, name.c_str());
  if (id < 0) throw ModelError(path + ": the model has no " + what + " named '" + name + "'");
  return id;
}

// a x b for raw 3-arrays.
inline void cross3(double* out, const double* a, const double* b) {
  out[0] = a[1] * b[2] - a[2] * b[1];
  out[1] = a[2] * b[0] - a[0] * b[2];
  out[2] = a[0] * b[1] - a[1] * b[0];
}

}  // namespace

VectorNv GeneralizedState::velocity() const {
  VectorNv v;
  v.segment<3>(0) = base_linear_velocity;
  v.segment<3>(3) = base_angular_velocity;
  v.segment<kNumJoints>(6) = qd;
  return v;
}

RobotModel::RobotModel(const std::string& mjcf_path) : path_(mjcf_path) {
  char error[1024] = "";
  m_ = mj_loadXML(mjcf_path.c_str(), nullptr, error, sizeof(error));
  if (!m_) throw ModelError("cannot load MJCF '" + mjcf_path + "': " + error);
  try {
    if (m_->nq != kNq || m_->nv != kNv) {
      throw ModelError(mjcf_path + ": expected a floating base and " + std::to_string(kNumJoints) +
                       " hinge joints (nq = 25, nv = 24), got nq = " + std::to_string(m_->nq) +
                       ", nv = " + std::to_string(m_->nv));
    }
    base_body_ = require_id(m_, mjOBJ_BODY, "base", "body", mjcf_path);
    int root = -1;
    for (int j = 0; j < m_->njnt; ++j) {
      if (m_->jnt_type[j] == mjJNT_FREE && m_->jnt_bodyid[j] == base_body_) root = j;
    }
    if (root < 0) throw ModelError(mjcf_path + ": body 'base' has no free joint");
    root_qpos_ = m_->jnt_qposadr[root];
    root_dof_ = m_->jnt_dofadr[root];
    for (int i = 0; i < 6; ++i) dof_of_[i] = root_dof_ + i;
    for (int i = 0; i < kNumJoints; ++i) {
      const std::string name(kJointNames[i]);
      int j = require_id(m_, mjOBJ_JOINT, name, "joint", mjcf_path);
      if (m_->jnt_type[j] != mjJNT_HINGE) throw ModelError(mjcf_path + ": joint '" + name + "' is not a hinge");
      qpos_of_joint_[i] = m_->jnt_qposadr[j];
      dof_of_[6 + i] = m_->jnt_dofadr[j];
    }
    ee_site_ = require_id(m_, mjOBJ_SITE, "end_effector", "site", mjcf_path);
    ee_body_ = m_->site_bodyid[ee_site_];
    for (int f = 0; f < kNumFeet; ++f) {
      foot_site_[f] = require_id(m_, mjOBJ_SITE, std::string(kFootNames[f]) + "_foot", "site", mjcf_path);
      foot_body_[f] = m_->site_bodyid[foot_site_[f]];
    }
  } catch (...) {
    mj_deleteModel(m_);
    throw;
  }
  d_ = mj_makeData(m_);
  mass_ = m_->body_subtreemass[base_body_];
  jacp_.assign(3 * kNv, 0.0);
  jacr_.assign(3 * kNv, 0.0);
  fullM_.assign(kNv * kNv, 0.0);
  bias_mj_.assign(kNv, 0.0);
  cacc_.assign(6 * m_->nbody, 0.0);
  ee_rows_.assign(6 * kNv, 0.0);
  minv_rows_.assign(6 * kNv, 0.0);
  // A valid state (the MJCF's qpos0) so that the accessors hold something consistent.
  GeneralizedState s = from_mujoco(m_->qpos0, d_->qvel);
  update(s);
}

RobotModel::~RobotModel() {
  if (d_) mj_deleteData(d_);
  if (m_) mj_deleteModel(m_);
}

void RobotModel::to_mujoco(const GeneralizedState& s, double* qpos, double* qvel) const {
  Eigen::Quaterniond qn = s.base_orientation.normalized();
  for (int i = 0; i < 3; ++i) qpos[root_qpos_ + i] = s.base_position[i];
  qpos[root_qpos_ + 3] = qn.w();
  qpos[root_qpos_ + 4] = qn.x();
  qpos[root_qpos_ + 5] = qn.y();
  qpos[root_qpos_ + 6] = qn.z();
  for (int i = 0; i < kNumJoints; ++i) qpos[qpos_of_joint_[i]] = s.q[i];
  for (int i = 0; i < 3; ++i) {
    qvel[dof_of_[i]] = s.base_linear_velocity[i];
    qvel[dof_of_[3 + i]] = s.base_angular_velocity[i];
  }
  for (int i = 0; i < kNumJoints; ++i) qvel[dof_of_[6 + i]] = s.qd[i];
}

GeneralizedState RobotModel::from_mujoco(const double* qpos, const double* qvel) const {
  GeneralizedState s;
  s.base_position = Eigen::Vector3d(qpos[root_qpos_], qpos[root_qpos_ + 1], qpos[root_qpos_ + 2]);
  s.base_orientation =
      Eigen::Quaterniond(qpos[root_qpos_ + 3], qpos[root_qpos_ + 4], qpos[root_qpos_ + 5], qpos[root_qpos_ + 6]);
  for (int i = 0; i < 3; ++i) {
    s.base_linear_velocity[i] = qvel[dof_of_[i]];
    s.base_angular_velocity[i] = qvel[dof_of_[3 + i]];
  }
  for (int i = 0; i < kNumJoints; ++i) {
    s.q[i] = qpos[qpos_of_joint_[i]];
    s.qd[i] = qvel[dof_of_[6 + i]];
  }
  return s;
}

void RobotModel::load_state(const GeneralizedState& s) {
  to_mujoco(s, d_->qpos, d_->qvel);
  v_ = s.velocity();
}

// The same bits in every field: the same input, so the same outputs. (Not ==: -0.0 == +0.0, and
// atan2, say, tells them apart.)
bool RobotModel::is_last_state(const GeneralizedState& s) const {
  auto same = [](const auto& a, const auto& b) {
    return std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0;
  };
  return same(s.base_position, last_.base_position) &&
         same(s.base_orientation.coeffs(), last_.base_orientation.coeffs()) &&
         same(s.base_linear_velocity, last_.base_linear_velocity) &&
         same(s.base_angular_velocity, last_.base_angular_velocity) && same(s.q, last_.q) && same(s.qd, last_.qd);
}

void RobotModel::kinematics_at(const GeneralizedState& s) {
  load_state(s);
  mj_kinematics(m_, d_);
  mj_comPos(m_, d_);
  mj_comVel(m_, d_);
  compute_kinematics();
  last_ = s;
  computed_ = Computed::kKinematics;
}

void RobotModel::update(const GeneralizedState& s) {
  const bool same = computed_ != Computed::kNothing && is_last_state(s);
  if (same && computed_ == Computed::kAll) {
    ++reused_updates_;
    return;
  }
  if (!same) kinematics_at(s);  // else the kinematics of this state are in already
  compute_dynamics();
  computed_ = Computed::kAll;
}

void RobotModel::update_kinematics(const GeneralizedState& s) {
  if (computed_ != Computed::kNothing && is_last_state(s)) {
    ++reused_updates_;
    return;
  }
  kinematics_at(s);
}

// Classical acceleration of the point `point` (world) fixed to `body`, at qacc = 0 and without
// gravity, from the com-based spatial acceleration cacc_ (filled by compute_kinematics):
//   a_point = a_c + alpha x (p - c) + w x v_point,  v_point = v_c + w x (p - c),
// where (w, v_c) = cvel and (alpha, a_c) = cacc are spatial vectors at c = subtree_com[root].
void RobotModel::point_jdot_v(int body, const double* point, double* lin, double* ang) const {
  const double* c = d_->subtree_com + 3 * m_->body_rootid[body];
  const double* vel = d_->cvel + 6 * body;
  const double* acc = cacc_.data() + 6 * body;
  double r[3] = {point[0] - c[0], point[1] - c[1], point[2] - c[2]};
  double wxr[3], axr[3], vp[3], wxv[3];
  cross3(wxr, vel, r);
  cross3(axr, acc, r);
  for (int i = 0; i < 3; ++i) vp[i] = vel[3 + i] + wxr[i];
  cross3(wxv, vel, vp);
  for (int i = 0; i < 3; ++i) {
    lin[i] = acc[3 + i] + axr[i] + wxv[i];
    ang[i] = acc[i];
  }
}

void RobotModel::compute_kinematics() {
  compute_body_accelerations();  // first: the Jdot v of every point below use them
  compute_end_effector();
  compute_feet();
  compute_trunk();
  compute_gravity();
  compute_admittance_coordinates();
}

// Spatial accelerations of all bodies at qacc = 0, gravity off: the same recursion as MuJoCo's
// mj_rne, cacc[b] = cacc[parent] + sum over b's dofs of cdof_dot * qvel.
void RobotModel::compute_body_accelerations() {
  std::fill(cacc_.begin(), cacc_.begin() + 6, 0.0);
  for (int b = 1; b < m_->nbody; ++b) {
    double* a = cacc_.data() + 6 * b;
    const double* ap = cacc_.data() + 6 * m_->body_parentid[b];
    for (int i = 0; i < 6; ++i) a[i] = ap[i];
    const int adr = m_->body_dofadr[b];
    for (int k = 0; k < m_->body_dofnum[b]; ++k) {
      const double* cd = d_->cdof_dot + 6 * (adr + k);
      const double qv = d_->qvel[adr + k];
      for (int i = 0; i < 6; ++i) a[i] += cd[i] * qv;
    }
  }
}

// End effector: Jacobian rows kept in MuJoCo order too (for the operational-space terms).
void RobotModel::compute_end_effector() {
  mj_jacSite(m_, d_, jacp_.data(), jacr_.data(), ee_site_);
  std::copy(jacp_.begin(), jacp_.end(), ee_rows_.begin());
  std::copy(jacr_.begin(), jacr_.end(), ee_rows_.begin() + 3 * kNv);
  for (int r = 0; r < 3; ++r) {
    for (int i = 0; i < kNv; ++i) {
      J_ee_(r, i) = jacp_[r * kNv + dof_of_[i]];
      J_ee_(3 + r, i) = jacr_[r * kNv + dof_of_[i]];
    }
  }
  const double* pee = d_->site_xpos + 3 * ee_site_;
  p_ee_ = Eigen::Vector3d(pee[0], pee[1], pee[2]);
  const double* Ree = d_->site_xmat + 9 * ee_site_;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R_ee_(r, c) = Ree[3 * r + c];
  point_jdot_v(ee_body_, pee, Jdv_ee_.data(), Jdv_ee_.data() + 3);
}

void RobotModel::compute_feet() {
  for (int f = 0; f < kNumFeet; ++f) {
    mj_jacSite(m_, d_, jacp_.data(), nullptr, foot_site_[f]);
    for (int r = 0; r < 3; ++r)
      for (int i = 0; i < kNv; ++i) J_foot_[f](r, i) = jacp_[r * kNv + dof_of_[i]];
    const double* pf = d_->site_xpos + 3 * foot_site_[f];
    p_foot_[f] = Eigen::Vector3d(pf[0], pf[1], pf[2]);
    double ang[3];
    point_jdot_v(foot_body_[f], pf, Jdv_foot_[f].data(), ang);
  }
}

// The trunk's Jacobian and Jdot v at its origin, and the robot's centre of mass.
void RobotModel::compute_trunk() {
  mj_jacBody(m_, d_, jacp_.data(), jacr_.data(), base_body_);
  for (int r = 0; r < 3; ++r) {
    for (int i = 0; i < kNv; ++i) {
      J_trunk_(r, i) = jacp_[r * kNv + dof_of_[i]];
      J_trunk_(3 + r, i) = jacr_[r * kNv + dof_of_[i]];
    }
  }
  point_jdot_v(base_body_, d_->xpos + 3 * base_body_, Jdv_trunk_.data(), Jdv_trunk_.data() + 3);

  const double* com = d_->subtree_com + 3 * base_body_;
  com_ = Eigen::Vector3d(com[0], com[1], com[2]);
}

// Gravity alone: each dof carries the weight of the subtree of its body, acting at the
// subtree's centre of mass. With the dof's spatial axis (w, v) at c, the generalized gravity
// force is f . (v + w x (com_sub - c)); g is its negative (it sits in n).
void RobotModel::compute_gravity() {
  const double* grav = m_->opt.gravity;
  for (int i = 0; i < kNv; ++i) {
    const int j = dof_of_[i];
    const int b = m_->dof_bodyid[j];
    const double msub = m_->body_subtreemass[b];
    const double f[3] = {msub * grav[0], msub * grav[1], msub * grav[2]};
    const double* c = d_->subtree_com + 3 * m_->body_rootid[b];
    const double* cs = d_->subtree_com + 3 * b;
    const double r[3] = {cs[0] - c[0], cs[1] - c[1], cs[2] - c[2]};
    const double* cd = d_->cdof + 6 * j;
    double wxr[3];
    cross3(wxr, cd, r);
    double q = 0;
    for (int k = 0; k < 3; ++k) q += f[k] * (cd[3 + k] + wxr[k]);
    g_[i] = -q;
  }
}

// Admittance coordinates y = (trunk position, trunk roll-pitch-yaw, arm joints), ydot = T v and
// Tdot v (header comment).
void RobotModel::compute_admittance_coordinates() {
  Eigen::Matrix3d R;
  const double* xm = d_->xmat + 9 * base_body_;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R(r, c) = xm[3 * r + c];
  const Eigen::Vector3d rpy = rpy_from_rotation(R);
  const Eigen::Vector3d w = v_.segment<3>(3);
  const Eigen::Matrix3d Einv = rpy_rate_from_body_rate(rpy);
  const Eigen::Vector3d rpy_dot = Einv * w;
  y_.segment<3>(0) = Eigen::Vector3d(d_->qpos[root_qpos_], d_->qpos[root_qpos_ + 1], d_->qpos[root_qpos_ + 2]);
  y_.segment<3>(3) = rpy;
  ydot_.segment<3>(0) = v_.segment<3>(0);
  ydot_.segment<3>(3) = rpy_dot;
  for (int i = 0; i < kNumArmJoints; ++i) {
    y_[6 + i] = d_->qpos[qpos_of_joint_[kFirstArmJoint + i]];
    ydot_[6 + i] = v_[6 + kFirstArmJoint + i];
  }
  T_.setZero();
  T_.block<3, 3>(0, 0).setIdentity();
  T_.block<3, 3>(3, 3) = Einv;
  for (int i = 0; i < kNumArmJoints; ++i) T_(6 + i, 6 + kFirstArmJoint + i) = 1.0;
  // Tdot v: only the Euler-rate rows have one, d/dt(E^-1) w.
  const double sr = std::sin(rpy[0]), cr = std::cos(rpy[0]);
  const double sp = std::sin(rpy[1]), cp = std::cos(rpy[1]), tp = sp / cp;
  Eigen::Matrix3d dEr, dEp;
  dEr << 0, cr * tp, -sr * tp, 0, -sr, -cr, 0, cr / cp, -sr / cp;
  dEp << 0, sr / (cp * cp), cr / (cp * cp), 0, 0, 0, 0, sr * sp / (cp * cp), cr * sp / (cp * cp);
  Tdot_v_.setZero();
  Tdot_v_.segment<3>(3) = (dEr * rpy_dot[0] + dEp * rpy_dot[1]) * w;
}

void RobotModel::compute_dynamics() {
  mj_crb(m_, d_);
  mj_factorM(m_, d_);
  mj_fullM(m_, fullM_.data(), d_->qM);
  for (int i = 0; i < kNv; ++i)
    for (int k = 0; k < kNv; ++k) M_(i, k) = fullM_[dof_of_[i] * kNv + dof_of_[k]];

  mj_rne(m_, d_, 0, bias_mj_.data());
  for (int i = 0; i < kNv; ++i) n_[i] = bias_mj_[dof_of_[i]];

  // Operational space of the end effector: (J M^-1) rows by MuJoCo's sparse factorization.
  mj_solveM(m_, d_, minv_rows_.data(), ee_rows_.data(), 6);
  Matrix6 lambda_inv;
  Vector6 jminv_c;  // J M^-1 (n - g)
  for (int r = 0; r < 6; ++r) {
    const double* a = minv_rows_.data() + r * kNv;
    for (int c = 0; c < 6; ++c) {
      const double* b = ee_rows_.data() + c * kNv;
      double s = 0;
      for (int k = 0; k < kNv; ++k) s += a[k] * b[k];
      lambda_inv(r, c) = s;
    }
    double s = 0;
    for (int i = 0; i < kNv; ++i) s += a[dof_of_[i]] * (n_[i] - g_[i]);
    jminv_c[r] = s;
  }
  lambda_inv = 0.5 * (lambda_inv + lambda_inv.transpose());
  Eigen::LLT<Matrix6> llt(lambda_inv);
  lambda_ = llt.solve(Matrix6::Identity());
  lambda_ = 0.5 * (lambda_ + lambda_.transpose());
  mu_xdot_ = lambda_ * (jminv_c - Jdv_ee_);
}

Eigen::Vector3d RobotModel::rpy_from_rotation(const Eigen::Matrix3d& R) {
  const double sp = std::clamp(-R(2, 0), -1.0, 1.0);
  return Eigen::Vector3d(std::atan2(R(2, 1), R(2, 2)), std::asin(sp), std::atan2(R(1, 0), R(0, 0)));
}

Eigen::Matrix3d RobotModel::rotation_from_rpy(const Eigen::Vector3d& rpy) {
  return (Eigen::AngleAxisd(rpy[2], Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(rpy[1], Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rpy[0], Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

// w_body = Rx(r)^T [ rdot e_x + Ry(p)^T ( pdot e_y + Rz^T ydot e_z ) ] written out.
Eigen::Matrix3d RobotModel::body_rate_from_rpy_rate(const Eigen::Vector3d& rpy) {
  const double sr = std::sin(rpy[0]), cr = std::cos(rpy[0]);
  const double sp = std::sin(rpy[1]), cp = std::cos(rpy[1]);
  Eigen::Matrix3d E;
  E << 1, 0, -sp, 0, cr, sr * cp, 0, -sr, cr * cp;
  return E;
}

Eigen::Matrix3d RobotModel::rpy_rate_from_body_rate(const Eigen::Vector3d& rpy) {
  const double sr = std::sin(rpy[0]), cr = std::cos(rpy[0]);
  const double sp = std::sin(rpy[1]), cp = std::cos(rpy[1]);
  Eigen::Matrix3d Einv;
  Einv << 1, sr * sp / cp, cr * sp / cp, 0, cr, -sr, 0, sr / cp, cr / cp;
  return Einv;
}

void RobotModel::to_admittance(const GeneralizedState& s, VectorAdm& y, VectorAdm& ydot) {
  const Eigen::Vector3d rpy = rpy_from_rotation(s.base_orientation.normalized().toRotationMatrix());
  y.segment<3>(0) = s.base_position;
  y.segment<3>(3) = rpy;
  y.segment<kNumArmJoints>(6) = s.q.segment<kNumArmJoints>(kFirstArmJoint);
  ydot.segment<3>(0) = s.base_linear_velocity;
  ydot.segment<3>(3) = rpy_rate_from_body_rate(rpy) * s.base_angular_velocity;
  ydot.segment<kNumArmJoints>(6) = s.qd.segment<kNumArmJoints>(kFirstArmJoint);
}

GeneralizedState RobotModel::from_admittance(const VectorAdm& y, const VectorAdm& ydot, const GeneralizedState& legs) {
  GeneralizedState s = legs;
  const Eigen::Vector3d rpy = y.segment<3>(3);
  s.base_position = y.segment<3>(0);
  s.base_orientation = Eigen::Quaterniond(rotation_from_rpy(rpy));
  s.base_linear_velocity = ydot.segment<3>(0);
  s.base_angular_velocity = body_rate_from_rpy_rate(rpy) * ydot.segment<3>(3);
  s.q.segment<kNumArmJoints>(kFirstArmJoint) = y.segment<kNumArmJoints>(6);
  s.qd.segment<kNumArmJoints>(kFirstArmJoint) = ydot.segment<kNumArmJoints>(6);
  return s;
}

}  // namespace qm::model
