#pragma once
// A strict hierarchy of quadratic programs (Bellicoso et al. 2016 style), solved with qpOASES.
//
// A level stacks tasks: equalities A x = b (least squares, weighted) and inequalities C x <= d.
// Level p is solved in the null space Z of the equalities of all higher levels,
//     x = x* + Z z,
//     min_{z, w}  |A_p (x* + Z z) - b_p|^2 + |w|^2 + eps |z|^2
//     s.t.        C_p (x* + Z z) - d_p <= w,   w >= 0                    (this level, slack w)
//                 C_i (x* + Z z) - d_i <= w_i*  for every higher level i (their optimal slack)
// so an inequality this level cannot meet costs slack here and never changes a higher level's
// optimum: higher equalities hold through Z, higher inequalities keep their own slack w_i*.
// A level of inequalities only first tries the last call's solution, moved into its null space:
// any point that meets them is its optimum (hierarchical_qp.cpp).
// Each level keeps its qpOASES problem between calls and hot-starts it when the dimensions are
// unchanged (same contact set), cold-starting otherwise or when the hot start fails.
// After the first calls with the largest dimensions, solve() does not allocate on the heap
// outside qpOASES (whose hot start and cold start allocate internally, see hierarchical_qp.cpp).
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace qpOASES {
class SQProblem;
}

namespace qm::wbc {

struct Task {
  std::string name;
  Eigen::MatrixXd A;  // m_eq x n (may have 0 rows)
  Eigen::VectorXd b;
  Eigen::MatrixXd C;  // m_in x n (may have 0 rows)
  Eigen::VectorXd d;
  double weight = 1.0;  // scales this task's equality rows within its level (sqrt(weight) on A, b)
};

struct Level {
  std::vector<Task> tasks;
};

struct LevelReport {
  static constexpr int kClosedForm = -1;    // no inequality active: the least-squares step is the optimum
  static constexpr int kLastSolution = -2;  // inequalities only, met by the last solution (hierarchical_qp.cpp)
  int status = 0;                           // qpOASES returnValue (0: SUCCESSFUL_RETURN), or one of the above
  int working_set_changes = 0;              // qpOASES nWSR spent
  double equality_residual = 0;             // |A_p x - b_p| at the final solution (weighted rows)
  double inequality_violation = 0;          // max(0, max(C_p x - d_p)) at the final solution
  int active_inequalities = 0;              // rows of C_p with C x - d within 1e-7 of 0 or above
  int null_space_dim = 0;                   // dimension of z at this level
  bool used_reliable_options = false;       // the fast cold start failed and was redone
  bool new_problem = false;                 // a qpOASES problem was made (sizes changed, or back from the reliable
                                            // options): its constructor allocates, unlike every other tick
  int hot_starts = 0;                       // qpOASES hotstart calls that succeeded at this level, this tick
  int cold_starts = 0;                      // qpOASES init calls (first tick, new sizes, a failed hot start, the hard
                                            // QP found infeasible and redone with slack)
  double time_us = 0;                       // wall time spent on this level (stacking, steps, QPs, null space)
};

struct HqpOptions {
  double regularization = 1e-8;  // eps on |z|^2 (keeps each QP strictly convex, and qpOASES's factorizations sane)
  int max_working_set_changes = 500;
  double rank_tolerance = 1e-9;  // relative, for the null-space bases
  double infinity = 1e20;
  double feasibility_margin = 1e-8;  // relative slack added to higher inequalities for lower levels
};

class HierarchicalQp {
 public:
  explicit HierarchicalQp(const HqpOptions& options = {});
  ~HierarchicalQp();

  // Solves the hierarchy for x (size n, all tasks must have n columns). Returns false when a
  // level's QP failed; x then holds the solution of the levels above it.
  bool solve(const std::vector<Level>& levels, int n, Eigen::VectorXd& x);
  const std::vector<LevelReport>& reports() const { return reports_; }
  // Forget the warm starts (e.g. after a failure).
  void reset();

 private:
  struct LevelQp;
  struct Workspace;  // every matrix of a solve, kept between calls so that a tick does not allocate
  struct LevelData;  // views of one level's data in the workspace
  struct Progress;   // the null space and the inequalities of the levels solved so far
  struct QpArrays;   // views of one level's QP in the workspace

  // solve(), level by level.
  static void check_columns(const std::vector<Level>& levels, int n);
  Progress start(const std::vector<Level>& levels, int n, Eigen::VectorXd& x);
  bool solve_level(std::size_t k, const Level& level, int n, Progress& p, Eigen::VectorXd& x);
  bool step_in_null_space(std::size_t k, LevelData& level, Eigen::VectorXd& x, LevelReport& rep);
  void least_squares_step(LevelData& level);
  bool last_solution_meets(LevelData& level, const Eigen::VectorXd& x);
  bool satisfies_inequalities(const LevelData& level, const Eigen::Map<Eigen::VectorXd, Eigen::AlignedMax>& x,
                              double own_margin = 0.0);
  void add_to_higher_inequalities(LevelData& level, const Eigen::VectorXd& x, Progress& p);
  void shrink_null_space(const LevelData& level, Progress& p);
  void report_residuals(const std::vector<Level>& levels, const Eigen::VectorXd& x);
  // The QP of a level whose least-squares step violates an inequality.
  bool solve_level_qp(std::size_t k, bool with_slack, LevelData& level, const Eigen::VectorXd& x, LevelReport& rep);
  QpArrays qp_arrays(int nv, int nc);
  void fill_objective(const LevelData& level, int m_w, QpArrays& qp);
  void fill_constraints(const LevelData& level, const Eigen::VectorXd& x, bool with_slack, QpArrays& qp);
  HqpOptions options_;
  std::vector<std::unique_ptr<LevelQp>> qps_, hard_qps_;
  std::vector<LevelReport> reports_;
  Eigen::Index last_n_ = 0;  // size of the last solution (in the workspace), 0: none
  std::unique_ptr<Workspace> ws_;
};

}  // namespace qm::wbc
