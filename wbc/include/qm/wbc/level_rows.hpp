#pragma once
// What each equality row of a hierarchy asked for and what the solution gave it: the tool that
// says which tasks a level's least squares traded against each other (docs/algorithm.md,
// "Hierarchical QP"; `qm_redrive wbc --explain SEQ`). Rows are reported unweighted (a task's
// weight scales its rows inside the level only), with the inequalities of each task that are
// active (C x within 1e-7 of d, or beyond).
#include <string>
#include <vector>

#include <Eigen/Core>

#include "qm/wbc/hierarchical_qp.hpp"

namespace qm::wbc {

struct RowReport {
  int level = 0;
  std::string task;
  int row = 0;          // within the task
  double asked = 0;     // b
  double achieved = 0;  // A x
};

struct TaskInequalities {
  int level = 0;
  std::string task;
  int rows = 0, active = 0;
  double worst_violation = 0;  // max(0, max(C x - d))
};

std::vector<RowReport> level_rows(const std::vector<Level>& levels, const Eigen::VectorXd& x);
std::vector<TaskInequalities> level_inequalities(const std::vector<Level>& levels, const Eigen::VectorXd& x);

}  // namespace qm::wbc
