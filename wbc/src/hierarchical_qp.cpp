#include "qm/wbc/hierarchical_qp.hpp"

#include <algorithm>
#include <chrono>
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
using Qr = Eigen::ColPivHouseholderQR<Eigen::MatrixXd>;
using SmallQr = Eigen::HouseholderQR<Eigen::MatrixXd>;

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

// One level's qpOASES problem, kept between calls for its hot start.
struct HierarchicalQp::LevelQp {
  int nv = -1, nc = -1;
  // hotstart with plain arrays wraps them in a new SymDenseMat and DenseMatrix on every call;
  // these wrappers of the workspace are rebuilt in place instead (they do not own the data).
  std::optional<qpOASES::SymDenseMat> H;
  std::optional<qpOASES::DenseMatrix> A;
  std::unique_ptr<qpOASES::SQProblem> qp;
  bool initialized = false;

  // Solves the QP of a (sizes nv x nc), counting the starts in rep.
  qpOASES::returnValue solve(QpArrays& a, bool with_slack, const HqpOptions& options, LevelReport& rep);

 private:
  void make(int nv, int nc, bool reliable, LevelReport& rep);  // fast (MPC) or reliable options
  qpOASES::returnValue cold_start(QpArrays& a, qpOASES::int_t& nwsr, LevelReport& rep);
  qpOASES::returnValue hot_start(QpArrays& a, qpOASES::int_t& nwsr);
};

struct HierarchicalQp::Workspace {
  Buffer A, b, C, d, C_acc, d_acc, Z, Z_next, AZ, residual0, z, w, x_ls, product_n, product_in, product_acc;
  Buffer N, rhs, y, Rt, reflector_temp, last_x, to_last;     // null space and least-squares step
  Buffer H, g, Ac, lb, ub, lbA, ubA, sol, AtA, Atr, CZ, Cx;  // a level's QP
  DecompositionCache<Qr> qrs;                                // of (A Z)^T, one per size
  DecompositionCache<SmallQr> small_qrs;                     // of R^T, for rank-deficient rows
};

// Views of the workspace for the level being solved.
struct HierarchicalQp::LevelData {
  MatrixView A;  // the level's equalities, stacked and weighted
  VectorView b;
  MatrixView AZ;
  VectorView residual0;
  MatrixView C;
  VectorView d;
  StackedView C_acc;
  VectorView d_acc;
  MatrixView Z;
  VectorView z, w;
  bool Z_is_identity;  // the first level with equalities: A Z = A, Z N = N
  Qr* qr = nullptr;    // of (A Z)^T, from the least-squares step, for the null space after it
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
  last_n_ = 0;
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

}  // namespace

// The arrays of one level's QP in the workspace, row-major as qpOASES wants them.
struct HierarchicalQp::QpArrays {
  RowMajorView H;
  VectorView g;
  RowMajorView A;
  VectorView lb, ub, lbA, ubA;
};

void HierarchicalQp::LevelQp::make(int nv_, int nc_, bool reliable, LevelReport& rep) {
  qp = std::make_unique<qpOASES::SQProblem>(nv_, nc_);
  rep.new_problem = true;
  qpOASES::Options o;
  if (reliable)
    o.setToReliable();
  else
    o.setToMPC();
  o.printLevel = qpOASES::PL_NONE;
  o.enableRegularisation = qpOASES::BT_TRUE;
  qp->setOptions(o);
  qp->setPrintLevel(qpOASES::PL_NONE);
  nv = nv_;
  nc = nc_;
  initialized = false;
}

// The cold starts keep the plain-array init: with matrix objects qpOASES also disables the
// all-zero rows of A, which would change the solution.
qpOASES::returnValue HierarchicalQp::LevelQp::cold_start(QpArrays& a, qpOASES::int_t& nwsr, LevelReport& rep) {
  ++rep.cold_starts;
  return qp->init(a.H.data(), a.g.data(), a.A.data(), a.lb.data(), a.ub.data(), a.lbA.data(), a.ubA.data(), nwsr);
}

qpOASES::returnValue HierarchicalQp::LevelQp::hot_start(QpArrays& a, qpOASES::int_t& nwsr) {
  H.emplace(nv, nv, nv, a.H.data());
  A.emplace(nc, nv, nv, a.A.data());
  return qp->hotstart(&*H, a.g.data(), &*A, a.lb.data(), a.ub.data(), a.lbA.data(), a.ubA.data(), nwsr);
}

// Hot start when the sizes are those of the last call, else (or when that fails) a cold start
// with the fast options; a failed cold start of the slack QP is retried with the reliable ones.
qpOASES::returnValue HierarchicalQp::LevelQp::solve(QpArrays& a, bool with_slack, const HqpOptions& options,
                                                    LevelReport& rep) {
  const int nv_ = int(a.H.rows()), nc_ = int(a.A.rows());
  if (!qp || nv != nv_ || nc != nc_) make(nv_, nc_, false, rep);
  qpOASES::int_t nwsr = options.max_working_set_changes;
  qpOASES::returnValue ret;
  if (initialized) {
    ret = hot_start(a, nwsr);
    if (ret == qpOASES::SUCCESSFUL_RETURN) {
      ++rep.hot_starts;
    } else {
      nwsr = options.max_working_set_changes;
      ret = cold_start(a, nwsr, rep);
    }
  } else {
    ret = cold_start(a, nwsr, rep);
  }
  if (ret != qpOASES::SUCCESSFUL_RETURN && with_slack) {
    make(nv_, nc_, true, rep);
    nwsr = options.max_working_set_changes;
    ret = cold_start(a, nwsr, rep);
    rep.used_reliable_options = true;
  }
  rep.status = int(ret);
  rep.working_set_changes = int(nwsr);
  return ret;
}

HierarchicalQp::QpArrays HierarchicalQp::qp_arrays(int nv, int nc) {
  Workspace& ws = *ws_;
  return QpArrays{ws.H.row_major(nv, nv), ws.g.vector(nv),   ws.Ac.row_major(nc, nv), ws.lb.vector(nv),
                  ws.ub.vector(nv),       ws.lbA.vector(nc), ws.ubA.vector(nc)};
}

// min |AZ z + residual0|^2 + eps |z|^2 + |w|^2 (m_w slack variables w). Each product goes
// through a temporary as before (the assignments into blocks assumed aliasing), so that it is
// evaluated exactly as it was.
void HierarchicalQp::fill_objective(const LevelData& L, int m_w, QpArrays& a) {
  Workspace& ws = *ws_;
  const int r = int(L.Z.cols());
  a.H.setZero();
  if (L.AZ.rows()) {
    MatrixView AtA = ws.AtA.matrix(r, r);
    AtA.noalias() = L.AZ.transpose() * L.AZ;
    a.H.topLeftCorner(r, r) = AtA;
  }
  a.H.diagonal().head(r).array() += options_.regularization;
  a.H.diagonal().tail(m_w).array() += 1.0;
  a.g.setZero();
  if (L.AZ.rows()) {
    VectorView Atr = ws.Atr.vector(r);
    Atr.noalias() = L.AZ.transpose() * L.residual0;
    a.g.head(r) = Atr;
  }
}

// This level's inequalities at x + Z z (relaxed by w when with_slack), the higher ones at their
// optimal slack; z free, w >= 0.
void HierarchicalQp::fill_constraints(const LevelData& L, const Eigen::VectorXd& x, bool with_slack, QpArrays& a) {
  Workspace& ws = *ws_;
  const int r = int(L.Z.cols()), m_acc = int(L.C_acc.rows()), m_in = int(L.C.rows());
  const int m_w = with_slack ? m_in : 0;
  a.A.setZero();
  a.lbA.setConstant(-options_.infinity);
  if (m_in) {
    MatrixView CZ = ws.CZ.matrix(m_in, r);
    CZ.noalias() = L.C * L.Z;
    a.A.topLeftCorner(m_in, r) = CZ;
    if (with_slack) a.A.block(0, r, m_in, m_in) = -Eigen::MatrixXd::Identity(m_in, m_in);
    VectorView Cx = ws.Cx.vector(m_in);
    Cx.noalias() = L.C * x;
    a.ubA.head(m_in) = L.d - Cx;
  }
  if (m_acc) {
    MatrixView CZ = ws.CZ.matrix(m_acc, r);
    CZ.noalias() = L.C_acc * L.Z;
    a.A.bottomLeftCorner(m_acc, r) = CZ;
    VectorView Cx = ws.Cx.vector(m_acc);
    Cx.noalias() = L.C_acc * x;
    a.ubA.tail(m_acc) = L.d_acc - Cx;
  }
  a.lb.head(r).setConstant(-options_.infinity);
  a.ub.head(r).setConstant(options_.infinity);
  a.lb.tail(m_w).setZero();
  a.ub.tail(m_w).setConstant(options_.infinity);
}

bool HierarchicalQp::solve_level_qp(std::size_t k, bool with_slack, LevelData& L, const Eigen::VectorXd& x,
                                    LevelReport& rep) {
  const int r = int(L.Z.cols()), m_in = int(L.C.rows());
  const int m_w = with_slack ? m_in : 0;  // slack variables
  QpArrays a = qp_arrays(r + m_w, m_in + int(L.C_acc.rows()));
  fill_objective(L, m_w, a);
  fill_constraints(L, x, with_slack, a);
  LevelQp& lq = with_slack ? *qps_[k] : *hard_qps_[k];
  if (lq.solve(a, with_slack, options_, rep) != qpOASES::SUCCESSFUL_RETURN) {
    lq.initialized = false;
    return false;
  }
  lq.initialized = true;
  VectorView sol = ws_->sol.vector(r + m_w);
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

// Where the hierarchy stands between levels: the null space Z (n x r) of the equalities solved
// so far, in one of two buffers swapped level by level, and the inequalities solved so far
// (C_acc, d_acc: m_acc rows, relaxed by their slack), in storage for the whole hierarchy.
struct HierarchicalQp::Progress {
  Index acc_stride;
  double* C_acc_data;
  double* d_acc_data;
  double* Z_data;
  double* Z_next_data;
  int r;
  Index m_acc;
  bool Z_is_identity;  // no equality solved yet
};

bool HierarchicalQp::solve(const std::vector<Level>& levels, int n, Eigen::VectorXd& x) {
  check_columns(levels, n);
  Progress p = start(levels, n, x);
  for (std::size_t k = 0; k < levels.size(); ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    const bool ok = solve_level(k, levels[k], n, p, x);
    reports_[k].time_us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    if (!ok) return false;
  }
  last_n_ = n;
  VectorView(ws_->last_x.reserve(n), n) = x;
  report_residuals(levels, x);
  return true;
}

void HierarchicalQp::check_columns(const std::vector<Level>& levels, int n) {
  for (const Level& level : levels) {
    for (const Task& t : level.tasks) {
      if (t.A.rows() && t.A.cols() != n) throw std::invalid_argument("task '" + t.name + "': wrong column count");
      if (t.C.rows() && t.C.cols() != n) throw std::invalid_argument("task '" + t.name + "': wrong column count");
    }
  }
}

// x = 0 and Z = I; a report and a pair of qpOASES problems per level.
HierarchicalQp::Progress HierarchicalQp::start(const std::vector<Level>& levels, int n, Eigen::VectorXd& x) {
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
  Progress p;
  p.acc_stride = std::max<Index>(total_in, 1);
  p.C_acc_data = ws.C_acc.reserve(p.acc_stride * n);
  p.d_acc_data = ws.d_acc.reserve(total_in);
  p.Z_data = ws.Z.reserve(Index(n) * n);
  p.Z_next_data = ws.Z_next.reserve(Index(n) * n);
  MatrixView(p.Z_data, n, n).setIdentity();
  p.r = n;
  p.m_acc = 0;
  p.Z_is_identity = true;
  return p;
}

bool HierarchicalQp::solve_level(std::size_t k, const Level& level, int n, Progress& p, Eigen::VectorXd& x) {
  Workspace& ws = *ws_;
  LevelReport& rep = reports_[k];
  Index m_eq, m_in;
  count_rows(level, m_eq, m_in);
  MatrixView A = ws.A.matrix(m_eq, n), C = ws.C.matrix(m_in, n);
  VectorView b = ws.b.vector(m_eq), d = ws.d.vector(m_in);
  stack(level, A, b, C, d);
  LevelData L{A,
              b,
              ws.AZ.matrix(m_eq, p.r),
              ws.residual0.vector(m_eq),
              C,
              d,
              StackedView(p.C_acc_data, p.m_acc, n, Eigen::OuterStride<>(p.acc_stride)),
              VectorView(p.d_acc_data, p.m_acc),
              MatrixView(p.Z_data, n, p.r),
              ws.z.vector(p.r),
              ws.w.vector(m_in),
              p.Z_is_identity};
  rep.null_space_dim = p.r;
  L.z.setZero();
  L.w.setZero();
  if (p.r > 0 && (m_eq > 0 || m_in > 0) && !step_in_null_space(k, L, x, rep)) return false;
  if (m_in) add_to_higher_inequalities(L, x, p);
  if (m_eq > 0 && p.r > 0) shrink_null_space(L, p);
  return true;
}

// x += Z z, z the optimum of this level. The unconstrained least-squares step (exact, minimum
// norm; zero for a level of inequalities only) is that optimum when it satisfies this level's
// and every higher inequality (the QP is convex, with w = 0), and no QP is needed: the common
// case while no limit is active. Otherwise this level's own inequalities are tried as hard
// constraints first (a QP of r variables instead of r + m_in); only if they cannot all hold do
// they take slack. Returns false when the QP failed.
bool HierarchicalQp::step_in_null_space(std::size_t k, LevelData& L, Eigen::VectorXd& x, LevelReport& rep) {
  Workspace& ws = *ws_;
  const Index n = L.Z.rows(), m_in = L.C.rows();
  if (L.Z_is_identity)
    L.AZ = L.A;
  else
    L.AZ.noalias() = L.A * L.Z;
  L.residual0.noalias() = L.A * x;
  L.residual0 -= L.b;
  if (L.A.rows() > 0) least_squares_step(L);
  VectorView Zz = ws.product_n.vector(n), x_ls = ws.x_ls.vector(n);
  Zz.noalias() = L.Z * L.z;
  x_ls = x + Zz;
  if (satisfies_inequalities(L, x_ls)) {
    rep.status = LevelReport::kClosedForm;
  } else if (L.A.rows() == 0 && last_solution_meets(L, x)) {
    rep.status = LevelReport::kLastSolution;
  } else if (!(m_in > 0 && solve_level_qp(k, false, L, x, rep)) && !solve_level_qp(k, true, L, x, rep)) {
    return false;
  }
  Zz.noalias() = L.Z * L.z;
  x += Zz;
  return true;
}

// A level of inequalities only is optimal at any point that meets them all (its objective is
// its slack; eps |z|^2 only makes the QP's answer unique). The last solution, moved into this
// null space (z = Z^T (x_last - x), Z orthonormal), is such a point on most ticks: the state
// moved little since. If it meets them, it is this level's step, and no QP is solved.
bool HierarchicalQp::last_solution_meets(LevelData& L, const Eigen::VectorXd& x) {
  Workspace& ws = *ws_;
  const Index n = L.Z.rows();
  if (last_n_ != n) return false;
  VectorView to_last = ws.to_last.vector(n);
  to_last = VectorView(ws.last_x.reserve(n), n) - x;
  L.z.noalias() = L.Z.transpose() * to_last;
  VectorView Zz = ws.product_n.vector(n), x_c = ws.x_ls.vector(n);
  Zz.noalias() = L.Z * L.z;
  x_c = x + Zz;
  // Within the margin the lower levels were given (add_to_higher_inequalities): a last solution
  // on one of these bounds sits on it up to that margin, which is the solver's tolerance.
  if (satisfies_inequalities(L, x_c, options_.feasibility_margin)) return true;
  L.z.setZero();
  return false;
}

// z = -(AZ)^+ residual0, the minimum-norm least-squares step, from the column-pivoted QR of
// (AZ)^T that the null-space update reuses (one factorization per level):
//     (AZ)^T P = Q R,  R = [R_k; 0] (its first k = rank rows),  so  AZ = P R_k^T Q_k^T
// and with z = Q [y; 0] (orthogonal to the null space, hence of minimum norm)
//     |AZ z + residual0| = |R_k^T y + P^T residual0|,
// a triangular solve when the rows are independent (k = rows), else a small least squares.
void HierarchicalQp::least_squares_step(LevelData& L) {
  Workspace& ws = *ws_;
  const Index r = L.AZ.cols(), m = L.AZ.rows();
  Qr& qr = ws.qrs.get(r, m);
  qr.setThreshold(options_.rank_tolerance);
  qr.compute(L.AZ.transpose());
  L.qr = &qr;
  const Index k = qr.rank();
  L.z.setZero();
  if (k == 0) return;
  VectorView c = ws.rhs.vector(m);  // -P^T residual0
  const auto& perm = qr.colsPermutation().indices();
  for (Index j = 0; j < m; ++j) c(j) = -L.residual0(perm(j));
  VectorView y = ws.y.vector(k);
  const auto R_k = qr.matrixQR().topRows(k);  // k x m, upper trapezoidal
  if (k == m) {
    y = c;
    R_k.leftCols(k).transpose().template triangularView<Eigen::Lower>().solveInPlace(y);
  } else {
    SmallQr& small = ws.small_qrs.get(m, k);
    MatrixView Rt = ws.Rt.matrix(m, k);
    Rt = R_k.transpose().template triangularView<Eigen::Lower>();  // zeroes the reflectors' part
    small.compute(Rt);
    // y = argmin |R_k^T y - c|: apply the small Q^T to c, then solve its triangle.
    for (Index i = 0; i < k; ++i)
      apply_householder_on_the_left(c.tail(m - i), small.matrixQR().col(i).tail(m - i - 1), small.hCoeffs()(i));
    y = c.head(k);
    small.matrixQR().topLeftCorner(k, k).template triangularView<Eigen::Upper>().solveInPlace(y);
  }
  // z = Q [y; 0]: the reflectors, last first.
  L.z.head(k) = y;
  for (Index i = qr.hCoeffs().size() - 1; i >= 0; --i)
    apply_householder_on_the_left(L.z.tail(r - i), qr.matrixQR().col(i).tail(r - i - 1), qr.hCoeffs()(i));
}

// This level's inequalities within own_margin (relative: own_margin (1 + |d|)), the higher ones
// within the margin already in d_acc.
bool HierarchicalQp::satisfies_inequalities(const LevelData& L, const VectorView& x_ls, double own_margin) {
  Workspace& ws = *ws_;
  const Index m_in = L.C.rows(), m_acc = L.C_acc.rows();
  bool feasible = true;
  if (m_in > 0) {
    VectorView Cx = ws.product_in.vector(m_in);
    Cx.noalias() = L.C * x_ls;
    feasible = ((Cx - L.d).array() <= own_margin * (1.0 + L.d.array().abs())).all();
  }
  if (feasible && m_acc > 0) {
    VectorView Cx = ws.product_acc.vector(m_acc);
    Cx.noalias() = L.C_acc * x_ls;
    feasible = ((Cx - L.d_acc).array() <= 0).all();
  }
  return feasible;
}

// Appends this level's inequalities, relaxed by the slack w (>= 0) they need at the solution x
// itself, to those every lower level must keep.
void HierarchicalQp::add_to_higher_inequalities(LevelData& L, const Eigen::VectorXd& x, Progress& p) {
  Workspace& ws = *ws_;
  const Index m_in = L.C.rows(), n = L.C.cols();
  VectorView Cx = ws.product_in.vector(m_in);
  Cx.noalias() = L.C * x;
  L.w = (Cx - L.d).cwiseMax(0.0);
  StackedView C_acc(p.C_acc_data, p.m_acc + m_in, n, Eigen::OuterStride<>(p.acc_stride));
  VectorView d_acc(p.d_acc_data, p.m_acc + m_in);
  C_acc.bottomRows(m_in) = L.C;
  // A margin of solver tolerance, so that the lower levels start from a strictly feasible z = 0.
  d_acc.tail(m_in) = (L.d + L.w).array() + options_.feasibility_margin * (1.0 + L.d.array().abs());
  p.m_acc += m_in;
}

// Z <- Z N, N = Q [0; I] an orthonormal basis of the null space of A Z, Q from the QR of the
// least-squares step (unchanged since). N is made by applying Q's reflectors to [0; I], last
// first; Q itself is never formed.
void HierarchicalQp::shrink_null_space(const LevelData& L, Progress& p) {
  Workspace& ws = *ws_;
  const Qr& qr = *L.qr;
  const int r = p.r, rank = int(qr.rank());
  if (rank == 0) return;
  const Index n = L.Z.rows();
  const int dim = r - rank;
  MatrixView N = L.Z_is_identity ? MatrixView(p.Z_next_data, n, dim) : ws.N.matrix(r, dim);
  N.setZero();
  N.bottomRows(dim).setIdentity();
  VectorView temp = ws.reflector_temp.vector(std::max(dim, 1));
  for (Index i = qr.hCoeffs().size() - 1; i >= 0; --i)
    N.bottomRows(r - i).applyHouseholderOnTheLeft(qr.matrixQR().col(i).tail(r - i - 1), qr.hCoeffs()(i), &temp(0));
  if (!L.Z_is_identity) MatrixView(p.Z_next_data, n, dim).noalias() = L.Z * N;
  std::swap(p.Z_data, p.Z_next_data);
  p.r = dim;
  p.Z_is_identity = false;
}

// Residuals of every level at the final solution, task by task (the stacked rows' norm is the
// root of the tasks' weighted squared norms), without stacking every level a second time.
void HierarchicalQp::report_residuals(const std::vector<Level>& levels, const Eigen::VectorXd& x) {
  Workspace& ws = *ws_;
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
}

}  // namespace qm::wbc
