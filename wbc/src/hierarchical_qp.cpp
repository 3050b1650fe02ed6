#include "qm/wbc/hierarchical_qp.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <stdexcept>

#include <Eigen/Dense>
#include <qpOASES.hpp>

namespace qm::wbc {

using Eigen::Index;
using RowMajorMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using MatrixView = Eigen::Map<Eigen::MatrixXd, Eigen::AlignedMax>;
using RowMajorView = Eigen::Map<RowMajorMatrix, Eigen::AlignedMax>;
using VectorView = Eigen::Map<Eigen::VectorXd, Eigen::AlignedMax>;
// Rows appended level by level without moving the rows already there.
using StackedView = Eigen::Map<Eigen::MatrixXd, Eigen::AlignedMax, Eigen::OuterStride<>>;
using Cod = Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd>;
using Qr = Eigen::ColPivHouseholderQR<Eigen::MatrixXd>;

namespace {

// Heap memory that only grows. A view of it is laid out as a new matrix of that size would be
// (contiguous, from an aligned start), so Eigen takes the same code paths in the same order of
// operations as with the temporaries these views replace: the solution does not change by a bit.
class Buffer {
 public:
  double* reserve(Index size) {
    if (storage_.size() < size) storage_.resize(size);
    return storage_.data();
  }
  MatrixView matrix(Index rows, Index cols) { return MatrixView(reserve(rows * cols), rows, cols); }
  RowMajorView row_major(Index rows, Index cols) { return RowMajorView(reserve(rows * cols), rows, cols); }
  VectorView vector(Index size) { return VectorView(reserve(size), size); }

 private:
  Eigen::VectorXd storage_;
};

// Eigen's decompositions resize (reallocate) their storage when the matrix size changes; one
// object per size seen lets the levels' sizes change (stance feet) without allocating again.
template <typename Decomposition>
class DecompositionCache {
 public:
  Decomposition& get(Index rows, Index cols) {
    for (Entry& e : entries_)
      if (e.rows == rows && e.cols == cols) return *e.decomposition;
    entries_.push_back({rows, cols, std::make_unique<Decomposition>(rows, cols)});
    return *entries_.back().decomposition;
  }

 private:
  struct Entry {
    Index rows, cols;
    std::unique_ptr<Decomposition> decomposition;
  };
  std::vector<Entry> entries_;
};

}  // namespace

struct HierarchicalQp::LevelQp {
  int nv = -1, nc = -1;
  // hotstart with plain arrays wraps them in a new SymDenseMat and DenseMatrix on every call;
  // these wrappers of the workspace are rebuilt in place instead (they do not own the data).
  std::optional<qpOASES::SymDenseMat> H;
  std::optional<qpOASES::DenseMatrix> A;
  std::unique_ptr<qpOASES::SQProblem> qp;
  bool initialized = false;
};

struct HierarchicalQp::Workspace {
  Buffer A, b, C, d, C_acc, d_acc, Z, Z_next, AZ, residual0, z, w, x_ls, product_n, product_in, product_acc;
  Buffer Q, N, householder, cod_c, cod_temp, cod_copy;  // null space and least-squares step
  Buffer H, g, Ac, lb, ub, lbA, ubA, sol, AtA, Atr, CZ, Cx;  // a level's QP
  DecompositionCache<Cod> cods;
  DecompositionCache<Qr> qrs;
};

// Views of the workspace for the level being solved.
struct HierarchicalQp::LevelData {
  MatrixView AZ;
  VectorView residual0;
  MatrixView C;
  VectorView d;
  StackedView C_acc;
  VectorView d_acc;
  MatrixView Z;
  VectorView z, w;
};

HierarchicalQp::HierarchicalQp(const HqpOptions& options) : options_(options), ws_(std::make_unique<Workspace>()) {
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

void count_rows(const Level& level, Index& m_eq, Index& m_in) {
  m_eq = m_in = 0;
  for (const Task& t : level.tasks) {
    m_eq += t.A.rows();
    m_in += t.C.rows();
  }
}

void stack(const Level& level, MatrixView& A, VectorView& b, MatrixView& C, VectorView& d) {
  Index r_eq = 0, r_in = 0;
  for (const Task& t : level.tasks) {
    const double s = std::sqrt(t.weight);
    if (t.A.rows()) {
      A.middleRows(r_eq, t.A.rows()) = s * t.A;
      b.segment(r_eq, t.b.size()) = s * t.b;
      r_eq += t.A.rows();
    }
    if (t.C.rows()) {
      C.middleRows(r_in, t.C.rows()) = t.C;
      d.segment(r_in, t.d.size()) = t.d;
      r_in += t.C.rows();
    }
  }
}

// MatrixBase::applyHouseholderOnTheLeft on a vector (Eigen 3.4), operation for operation. Eigen's
// own evaluates tau * essential into a heap temporary when the vector is a block with a run-time
// number of columns, which is how HouseholderSequence::applyThisOnTheLeft passes it.
template <typename Vector, typename Essential>
void apply_householder_on_the_left(Vector&& v, const Essential& essential, double tau) {
  if (v.size() == 1) {
    v *= 1.0 - tau;
    return;
  }
  if (tau == 0.0) return;
  auto bottom = v.tail(v.size() - 1);
  double t = 0.0;  // Eigen: the product zeroed, then the dot product added
  t += 1.0 * essential.dot(bottom);
  t += v(0);
  v(0) -= tau * t;
  for (Index i = 0; i < bottom.size(); ++i) bottom(i) -= (tau * essential(i)) * t;
}

// CompleteOrthogonalDecomposition::solve for one right-hand side, Eigen 3.4's _solve_impl step
// for step (so the result is the same to the bit), with its temporaries given: Eigen's own
// allocates on every call (the copy of rhs, Z's workspace, the permutation's mask, the
// reflectors' temporaries).
void cod_solve(const Cod& cod, const VectorView& rhs, VectorView& dst, Buffer& c_buffer, Buffer& temp_buffer,
               Buffer& copy_buffer) {
  const Index rank = cod.rank();
  if (rank == 0) {
    dst.setZero();
    return;
  }
  VectorView c = c_buffer.vector(rhs.size());
  c = rhs;
  // c.applyOnTheLeft(cod.matrixQ().setLength(rank).adjoint()): the reflectors in order.
  const Index rows = cod.rows();
  for (Index k = 0; k < rank; ++k)
    apply_householder_on_the_left(c.tail(rows - k), cod.matrixQTZ().col(k).tail(rows - k - 1), cod.hCoeffs()(k));
  dst.topRows(rank) =
      cod.matrixT().topLeftCorner(rank, rank).template triangularView<Eigen::Upper>().solve(c.topRows(rank));
  const Index cols = cod.cols();
  if (rank < cols) {
    // applyZAdjointOnTheLeftInPlace
    dst.bottomRows(cols - rank).setZero();
    VectorView temp = temp_buffer.vector(cols);
    for (Index k = 0; k < rank; ++k) {
      if (k != rank - 1) dst.row(k).swap(dst.row(rank - 1));
      dst.middleRows(rank - 1, cols - rank + 1)
          .applyHouseholderOnTheLeft(cod.matrixQTZ().row(k).tail(cols - rank).adjoint(), cod.zCoeffs()(k), &temp(0));
      if (k != rank - 1) dst.row(k).swap(dst.row(rank - 1));
    }
  }
  // dst = P * dst, which Eigen does in place with a heap-allocated mask; only moves values.
  VectorView copy = copy_buffer.vector(cols);
  copy = dst;
  for (Index i = 0; i < cols; ++i) dst(cod.colsPermutation().indices()(i)) = copy(i);
}

}  // namespace

bool HierarchicalQp::solve_level_qp(std::size_t k, bool with_slack, LevelData& L, const Eigen::VectorXd& x,
                                    LevelReport& rep) {
  Workspace& ws = *ws_;
  const int r = int(L.Z.cols()), m_acc = int(L.C_acc.rows());
  const int m_in = int(L.C.rows());
  const int m_w = with_slack ? m_in : 0;  // slack variables
  const int nv = r + m_w, nc = m_in + m_acc;
  // Each product goes through a temporary as before (the assignments into blocks assumed
  // aliasing), so that it is evaluated exactly as it was.
  RowMajorView H = ws.H.row_major(nv, nv);
  H.setZero();
  if (L.AZ.rows()) {
    MatrixView AtA = ws.AtA.matrix(r, r);
    AtA.noalias() = L.AZ.transpose() * L.AZ;
    H.topLeftCorner(r, r) = AtA;
  }
  H.diagonal().head(r).array() += options_.regularization;
  H.diagonal().tail(m_w).array() += 1.0;
  VectorView g = ws.g.vector(nv);
  g.setZero();
  if (L.AZ.rows()) {
    VectorView Atr = ws.Atr.vector(r);
    Atr.noalias() = L.AZ.transpose() * L.residual0;
    g.head(r) = Atr;
  }
  RowMajorView Ac = ws.Ac.row_major(nc, nv);
  Ac.setZero();
  VectorView ubA = ws.ubA.vector(nc), lbA = ws.lbA.vector(nc);
  lbA.setConstant(-options_.infinity);
  if (m_in) {
    MatrixView CZ = ws.CZ.matrix(m_in, r);
    CZ.noalias() = L.C * L.Z;
    Ac.topLeftCorner(m_in, r) = CZ;
    if (with_slack) Ac.block(0, r, m_in, m_in) = -Eigen::MatrixXd::Identity(m_in, m_in);
    VectorView Cx = ws.Cx.vector(m_in);
    Cx.noalias() = L.C * x;
    ubA.head(m_in) = L.d - Cx;
  }
  if (m_acc) {
    MatrixView CZ = ws.CZ.matrix(m_acc, r);
    CZ.noalias() = L.C_acc * L.Z;
    Ac.bottomLeftCorner(m_acc, r) = CZ;
    VectorView Cx = ws.Cx.vector(m_acc);
    Cx.noalias() = L.C_acc * x;
    ubA.tail(m_acc) = L.d_acc - Cx;
  }
  VectorView lb = ws.lb.vector(nv), ub = ws.ub.vector(nv);
  lb.head(r).setConstant(-options_.infinity);
  ub.head(r).setConstant(options_.infinity);
  lb.tail(m_w).setZero();
  ub.tail(m_w).setConstant(options_.infinity);

  LevelQp& lq = with_slack ? *qps_[k] : *hard_qps_[k];
  // Fast options first; a cold start that fails with them is retried with the reliable set.
  auto make_qp = [&](bool reliable) {
    lq.qp = std::make_unique<qpOASES::SQProblem>(nv, nc);
    rep.new_problem = true;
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
  // The cold starts keep the plain-array init: with matrix objects qpOASES also disables the
  // all-zero rows of A, which would change the solution.
  if (lq.initialized) {
    lq.H.emplace(nv, nv, nv, H.data());
    lq.A.emplace(nc, nv, nv, Ac.data());
    ret = lq.qp->hotstart(&*lq.H, g.data(), &*lq.A, lb.data(), ub.data(), lbA.data(), ubA.data(), nwsr);
    if (ret == qpOASES::SUCCESSFUL_RETURN) {
      ++rep.hot_starts;
    } else {
      nwsr = options_.max_working_set_changes;
      ret = lq.qp->init(H.data(), g.data(), Ac.data(), lb.data(), ub.data(), lbA.data(), ubA.data(), nwsr);
      ++rep.cold_starts;
    }
  } else {
    ret = lq.qp->init(H.data(), g.data(), Ac.data(), lb.data(), ub.data(), lbA.data(), ubA.data(), nwsr);
    ++rep.cold_starts;
  }
  if (ret != qpOASES::SUCCESSFUL_RETURN && with_slack) {
    make_qp(true);
    nwsr = options_.max_working_set_changes;
    ret = lq.qp->init(H.data(), g.data(), Ac.data(), lb.data(), ub.data(), lbA.data(), ubA.data(), nwsr);
    ++rep.cold_starts;
    rep.used_reliable_options = true;
  }
  rep.status = int(ret);
  rep.working_set_changes = int(nwsr);
  if (ret != qpOASES::SUCCESSFUL_RETURN) {
    lq.initialized = false;
    return false;
  }
  lq.initialized = true;
  VectorView sol = ws.sol.vector(nv);
  lq.qp->getPrimalSolution(sol.data());
  // The reliable options are slow: back to the fast ones (a cold start) on the next call.
  if (rep.used_reliable_options) lq.nv = -1;
  L.z = sol.head(r);
  if (with_slack) {
    L.w = sol.tail(m_in);
  } else {
    L.w.setZero();
  }
  return true;
}

bool HierarchicalQp::solve(const std::vector<Level>& levels, int n, Eigen::VectorXd& x) {
  for (const Level& level : levels) {
    for (const Task& t : level.tasks) {
      if (t.A.rows() && t.A.cols() != n) throw std::invalid_argument("task '" + t.name + "': wrong column count");
      if (t.C.rows() && t.C.cols() != n) throw std::invalid_argument("task '" + t.name + "': wrong column count");
    }
  }
  x = Eigen::VectorXd::Zero(n);
  reports_.assign(levels.size(), LevelReport{});
  while (qps_.size() < levels.size()) qps_.push_back(std::make_unique<LevelQp>());
  while (hard_qps_.size() < levels.size()) hard_qps_.push_back(std::make_unique<LevelQp>());

  Workspace& ws = *ws_;
  Index total_in = 0;
  for (const Level& level : levels) {
    Index m_eq, m_in;
    count_rows(level, m_eq, m_in);
    total_in += m_in;
  }
  // Sized for the whole hierarchy here, so that no view below is invalidated by a later one.
  const Index acc_stride = std::max<Index>(total_in, 1);
  double* const C_acc_data = ws.C_acc.reserve(acc_stride * n);
  double* const d_acc_data = ws.d_acc.reserve(total_in);
  double* Z_data = ws.Z.reserve(Index(n) * n);
  double* Z_next_data = ws.Z_next.reserve(Index(n) * n);
  MatrixView(Z_data, n, n).setIdentity();
  int r = n;       // columns of Z
  Index m_acc = 0;  // rows of the higher inequalities (C_acc, d_acc), already relaxed by their slack

  for (std::size_t k = 0; k < levels.size(); ++k) {
    LevelReport& rep = reports_[k];
    Index m_eq, m_in;
    count_rows(levels[k], m_eq, m_in);
    MatrixView A = ws.A.matrix(m_eq, n), C = ws.C.matrix(m_in, n);
    VectorView b = ws.b.vector(m_eq), d = ws.d.vector(m_in);
    stack(levels[k], A, b, C, d);
    LevelData L{ws.AZ.matrix(m_eq, r),
                ws.residual0.vector(m_eq),
                C,
                d,
                StackedView(C_acc_data, m_acc, n, Eigen::OuterStride<>(acc_stride)),
                VectorView(d_acc_data, m_acc),
                MatrixView(Z_data, n, r),
                ws.z.vector(r),
                ws.w.vector(m_in)};
    rep.null_space_dim = r;
    L.z.setZero();
    L.w.setZero();

    if (r > 0 && (m_eq > 0 || m_in > 0)) {
      L.AZ.noalias() = A * L.Z;
      L.residual0.noalias() = A * x;
      L.residual0 -= b;
      // The unconstrained least-squares step (exact, minimum norm; zero for a level of
      // inequalities only). When it satisfies this level's and every higher inequality it is
      // the optimum of the QP below (convex, with w = 0), and no QP is needed: the common case
      // while no limit is active.
      if (m_eq > 0) {
        Cod& cod = ws.cods.get(m_eq, r);
        cod.compute(L.AZ);
        cod_solve(cod, L.residual0, L.z, ws.cod_c, ws.cod_temp, ws.cod_copy);
        L.z = -L.z;
      }
      VectorView Zz = ws.product_n.vector(n), x_ls = ws.x_ls.vector(n);
      Zz.noalias() = L.Z * L.z;
      x_ls = x + Zz;
      bool feasible = true;
      if (m_in > 0) {
        VectorView Cx = ws.product_in.vector(m_in);
        Cx.noalias() = C * x_ls;
        feasible = ((Cx - d).array() <= 0).all();
      }
      if (feasible && m_acc > 0) {
        VectorView Cx = ws.product_acc.vector(m_acc);
        Cx.noalias() = L.C_acc * x_ls;
        feasible = ((Cx - L.d_acc).array() <= 0).all();
      }
      if (feasible) {
        rep.status = -1;
      } else if (!(m_in > 0 && solve_level_qp(k, false, L, x, rep)) && !solve_level_qp(k, true, L, x, rep)) {
        // This level's own inequalities are tried as hard constraints first (a QP of r
        // variables instead of r + m_in); only if they cannot all hold do they take slack.
        return false;
      }
      Zz.noalias() = L.Z * L.z;
      x += Zz;
    }
    if (m_in) {
      // The slack this level needs at its optimum (>= 0), computed at the solution itself.
      VectorView Cx = ws.product_in.vector(m_in);
      Cx.noalias() = C * x;
      L.w = (Cx - d).cwiseMax(0.0);
      StackedView C_acc(C_acc_data, m_acc + m_in, n, Eigen::OuterStride<>(acc_stride));
      VectorView d_acc(d_acc_data, m_acc + m_in);
      C_acc.bottomRows(m_in) = C;
      // A margin of solver tolerance, so that the lower levels start from a strictly feasible z = 0.
      d_acc.tail(m_in) = (d + L.w).array() + options_.feasibility_margin * (1.0 + d.array().abs());
      m_acc += m_in;
    }
    if (m_eq > 0 && r > 0) {
      // Z <- Z N, N an orthonormal basis of the null space of A Z (computed above, unchanged).
      Qr& qr = ws.qrs.get(r, m_eq);
      qr.compute(L.AZ.transpose());
      qr.setThreshold(options_.rank_tolerance);
      const int rank = int(qr.rank());
      MatrixView Q = ws.Q.matrix(r, r);
      VectorView householder = ws.householder.vector(r);
      qr.householderQ().evalTo(Q, householder);
      MatrixView N = ws.N.matrix(r, r - rank);
      N = Q.rightCols(r - rank);
      MatrixView(Z_next_data, n, r - rank).noalias() = L.Z * N;
      std::swap(Z_data, Z_next_data);
      r -= rank;
    }
  }
  // Residuals of every level at the final solution, task by task (the stacked rows' norm is the
  // root of the tasks' weighted squared norms), without stacking every level a second time.
  for (std::size_t k = 0; k < levels.size(); ++k) {
    LevelReport& rep = reports_[k];
    double squared = 0.0, violation = 0.0;
    int active = 0;
    for (const Task& t : levels[k].tasks) {
      if (t.A.rows()) {
        VectorView Ax = ws.residual0.vector(t.A.rows());
        Ax.noalias() = t.A * x;
        Ax -= t.b;
        squared += t.weight * Ax.squaredNorm();
      }
      if (t.C.rows()) {
        VectorView v = ws.product_in.vector(t.C.rows());
        v.noalias() = t.C * x;
        v -= t.d;
        violation = std::max(violation, v.maxCoeff());
        active += int((v.array() > -1e-7).count());
      }
    }
    rep.equality_residual = std::sqrt(squared);
    rep.inequality_violation = violation;
    rep.active_inequalities = active;
  }
  return true;
}

}  // namespace qm::wbc
