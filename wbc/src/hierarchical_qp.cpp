#include "qm/wbc/hierarchical_qp.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <Eigen/Dense>
#include <qpOASES.hpp>

namespace qm::wbc {

using RowMajorMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct HierarchicalQp::LevelQp {
  int nv = -1, nc = -1;
  std::unique_ptr<qpOASES::SQProblem> qp;
  bool initialized = false;
};

HierarchicalQp::HierarchicalQp(const HqpOptions& options) : options_(options) {
  // A failed hot start is expected now and then (it falls back to a cold start) and reported in
  // LevelReport; qpOASES must not print about it on every tick.
  qpOASES::getGlobalMessageHandler()->setErrorVisibilityStatus(qpOASES::VS_HIDDEN);
  qpOASES::getGlobalMessageHandler()->setWarningVisibilityStatus(qpOASES::VS_HIDDEN);
  qpOASES::getGlobalMessageHandler()->setInfoVisibilityStatus(qpOASES::VS_HIDDEN);
  // Some qpOASES paths make messages visible again; send whatever it prints nowhere.
  static FILE* const sink = std::fopen("/dev/null", "w");
  if (sink) qpOASES::getGlobalMessageHandler()->setOutputFile(sink);
}
HierarchicalQp::~HierarchicalQp() = default;

void HierarchicalQp::reset() {
  for (auto& q : qps_) q->initialized = false;
  for (auto& q : hard_qps_) q->initialized = false;
}

namespace {

void stack(const Level& level, int n, Eigen::MatrixXd& A, Eigen::VectorXd& b, Eigen::MatrixXd& C,
           Eigen::VectorXd& d) {
  int m_eq = 0, m_in = 0;
  for (const Task& t : level.tasks) {
    m_eq += int(t.A.rows());
    m_in += int(t.C.rows());
  }
  A.resize(m_eq, n);
  b.resize(m_eq);
  C.resize(m_in, n);
  d.resize(m_in);
  int r_eq = 0, r_in = 0;
  for (const Task& t : level.tasks) {
    const double s = std::sqrt(t.weight);
    if (t.A.rows()) {
      A.middleRows(r_eq, t.A.rows()) = s * t.A;
      b.segment(r_eq, t.b.size()) = s * t.b;
      r_eq += int(t.A.rows());
    }
    if (t.C.rows()) {
      C.middleRows(r_in, t.C.rows()) = t.C;
      d.segment(r_in, t.d.size()) = t.d;
      r_in += int(t.C.rows());
    }
  }
}

// Orthonormal basis of the null space of M (rows x cols): cols x (cols - rank).
Eigen::MatrixXd null_space(const Eigen::MatrixXd& M, double tolerance) {
  if (M.rows() == 0) return Eigen::MatrixXd::Identity(M.cols(), M.cols());
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(M.transpose());
  qr.setThreshold(tolerance);
  const int rank = int(qr.rank());
  Eigen::MatrixXd Q = qr.householderQ();
  return Q.rightCols(M.cols() - rank);
}

}  // namespace

bool HierarchicalQp::solve_level_qp(std::size_t k, bool with_slack, const Eigen::MatrixXd& AZ, const Eigen::VectorXd& residual0,
                                    const Eigen::MatrixXd& C, const Eigen::VectorXd& d, const Eigen::MatrixXd& C_acc,
                                    const Eigen::VectorXd& d_acc, const Eigen::VectorXd& x, const Eigen::MatrixXd& Z,
                                    Eigen::VectorXd& z, Eigen::VectorXd& w, LevelReport& rep) {
  const int r = int(Z.cols()), m_acc = int(C_acc.rows());
  const int m_in = int(C.rows());
  const int m_w = with_slack ? m_in : 0;  // slack variables
  const int nv = r + m_w, nc = m_in + m_acc;
  RowMajorMatrix H = RowMajorMatrix::Zero(nv, nv);
  if (AZ.rows()) H.topLeftCorner(r, r) = AZ.transpose() * AZ;
  H.diagonal().head(r).array() += options_.regularization;
  H.diagonal().tail(m_w).array() += 1.0;
  Eigen::VectorXd g = Eigen::VectorXd::Zero(nv);
  if (AZ.rows()) g.head(r) = AZ.transpose() * residual0;
  RowMajorMatrix Ac = RowMajorMatrix::Zero(nc, nv);
  Eigen::VectorXd ubA(nc), lbA = Eigen::VectorXd::Constant(nc, -options_.infinity);
  if (m_in) {
    Ac.topLeftCorner(m_in, r) = C * Z;
    if (with_slack) Ac.block(0, r, m_in, m_in) = -Eigen::MatrixXd::Identity(m_in, m_in);
    ubA.head(m_in) = d - C * x;
  }
  if (m_acc) {
    Ac.bottomLeftCorner(m_acc, r) = C_acc * Z;
    ubA.tail(m_acc) = d_acc - C_acc * x;
  }
  Eigen::VectorXd lb(nv), ub(nv);
  lb.head(r).setConstant(-options_.infinity);
  ub.head(r).setConstant(options_.infinity);
  lb.tail(m_w).setZero();
  ub.tail(m_w).setConstant(options_.infinity);

  LevelQp& lq = with_slack ? *qps_[k] : *hard_qps_[k];
  // Fast options first; a cold start that fails with them is retried with the reliable set.
  auto make_qp = [&](bool reliable) {
    lq.qp = std::make_unique<qpOASES::SQProblem>(nv, nc);
    qpOASES::Options o;
    if (reliable) o.setToReliable(); else o.setToMPC();
    o.printLevel = qpOASES::PL_NONE;
    o.enableRegularisation = qpOASES::BT_TRUE;
    lq.qp->setOptions(o);
    lq.qp->setPrintLevel(qpOASES::PL_NONE);
    lq.nv = nv;
    lq.nc = nc;
    lq.initialized = false;
  };
  if (!lq.qp || lq.nv != nv || lq.nc != nc) make_qp(false);
  qpOASES::int_t nwsr = options_.max_working_set_changes;
  qpOASES::returnValue ret;
  rep.hot_started = lq.initialized;
  if (lq.initialized) {
    ret = lq.qp->hotstart(H.data(), g.data(), Ac.data(), lb.data(), ub.data(), lbA.data(), ubA.data(), nwsr);
    if (ret != qpOASES::SUCCESSFUL_RETURN) {
      rep.hot_started = false;
      nwsr = options_.max_working_set_changes;
      ret = lq.qp->init(H.data(), g.data(), Ac.data(), lb.data(), ub.data(), lbA.data(), ubA.data(), nwsr);
    }
  } else {
    ret = lq.qp->init(H.data(), g.data(), Ac.data(), lb.data(), ub.data(), lbA.data(), ubA.data(), nwsr);
  }
  if (ret != qpOASES::SUCCESSFUL_RETURN && with_slack) {
    make_qp(true);
    nwsr = options_.max_working_set_changes;
    ret = lq.qp->init(H.data(), g.data(), Ac.data(), lb.data(), ub.data(), lbA.data(), ubA.data(), nwsr);
    rep.used_reliable_options = true;
  }
  rep.status = int(ret);
  rep.working_set_changes = int(nwsr);
  if (ret != qpOASES::SUCCESSFUL_RETURN) {
    lq.initialized = false;
    return false;
  }
  lq.initialized = true;
  Eigen::VectorXd sol(nv);
  lq.qp->getPrimalSolution(sol.data());
  // The reliable options are slow: back to the fast ones (a cold start) on the next call.
  if (rep.used_reliable_options) lq.nv = -1;
  z = sol.head(r);
  w = with_slack ? Eigen::VectorXd(sol.tail(m_in)) : Eigen::VectorXd::Zero(m_in);
  return true;
}

bool HierarchicalQp::solve(const std::vector<Level>& levels, int n, Eigen::VectorXd& x) {
  x = Eigen::VectorXd::Zero(n);
  Eigen::MatrixXd Z = Eigen::MatrixXd::Identity(n, n);
  Eigen::MatrixXd C_acc(0, n);
  Eigen::VectorXd d_acc(0);  // higher inequalities' bounds, already relaxed by their slack
  reports_.assign(levels.size(), LevelReport{});
  while (qps_.size() < levels.size()) qps_.push_back(std::make_unique<LevelQp>());
  while (hard_qps_.size() < levels.size()) hard_qps_.push_back(std::make_unique<LevelQp>());

  Eigen::MatrixXd A, C;
  Eigen::VectorXd b, d;
  for (std::size_t k = 0; k < levels.size(); ++k) {
    LevelReport& rep = reports_[k];
    stack(levels[k], n, A, b, C, d);
    for (const Task& t : levels[k].tasks) {
      if (t.A.rows() && t.A.cols() != n) throw std::invalid_argument("task '" + t.name + "': wrong column count");
      if (t.C.rows() && t.C.cols() != n) throw std::invalid_argument("task '" + t.name + "': wrong column count");
    }
    const int r = int(Z.cols());
    const int m_in = int(C.rows());
    const int m_acc = int(C_acc.rows());
    rep.null_space_dim = r;
    Eigen::VectorXd z = Eigen::VectorXd::Zero(r);
    Eigen::VectorXd w = Eigen::VectorXd::Zero(m_in);

    if (r > 0 && (A.rows() > 0 || m_in > 0)) {
      const Eigen::MatrixXd AZ = A * Z;
      const Eigen::VectorXd residual0 = A * x - b;
      // The unconstrained least-squares step (exact, minimum norm; zero for a level of
      // inequalities only). When it satisfies this level's and every higher inequality it is
      // the optimum of the QP below (convex, with w = 0), and no QP is needed: the common case
      // while no limit is active.
      if (A.rows() > 0) z = -AZ.completeOrthogonalDecomposition().solve(residual0);
      const Eigen::VectorXd x_ls = x + Z * z;
      const bool feasible = (m_in == 0 || ((C * x_ls - d).array() <= 0).all()) &&
                            (m_acc == 0 || ((C_acc * x_ls - d_acc).array() <= 0).all());
      if (feasible) {
        rep.status = -1;
      } else if (!(m_in > 0 && solve_level_qp(k, false, AZ, residual0, C, d, C_acc, d_acc, x, Z, z, w, rep)) &&
                 !solve_level_qp(k, true, AZ, residual0, C, d, C_acc, d_acc, x, Z, z, w, rep)) {
        // This level's own inequalities are tried as hard constraints first (a QP of r
        // variables instead of r + m_in); only if they cannot all hold do they take slack.
        return false;
      }
      x += Z * z;
    }
    if (m_in) {
      // The slack this level needs at its optimum (>= 0), computed at the solution itself.
      w = (C * x - d).cwiseMax(0.0);
      C_acc.conservativeResize(m_acc + m_in, n);
      d_acc.conservativeResize(m_acc + m_in);
      C_acc.bottomRows(m_in) = C;
      // A margin of solver tolerance, so that the lower levels start from a strictly feasible z = 0.
      d_acc.tail(m_in) = (d + w).array() + options_.feasibility_margin * (1.0 + d.array().abs());
    }
    if (A.rows() > 0 && r > 0) Z = Z * null_space(A * Z, options_.rank_tolerance);
  }
  // Residuals of every level at the final solution.
  for (std::size_t k = 0; k < levels.size(); ++k) {
    stack(levels[k], n, A, b, C, d);
    reports_[k].equality_residual = A.rows() ? (A * x - b).norm() : 0.0;
    if (C.rows()) {
      const Eigen::VectorXd v = C * x - d;
      reports_[k].inequality_violation = std::max(0.0, v.maxCoeff());
      reports_[k].active_inequalities = int((v.array() > -1e-7).count());
    }
  }
  return true;
}

}  // namespace qm::wbc
