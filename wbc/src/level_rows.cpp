#include "qm/wbc/level_rows.hpp"

#include <algorithm>

namespace qm::wbc {

std::vector<RowReport> level_rows(const std::vector<Level>& levels, const Eigen::VectorXd& x) {
  std::vector<RowReport> out;
  for (std::size_t k = 0; k < levels.size(); ++k) {
    for (const Task& t : levels[k].tasks) {
      if (t.A.cols() != x.size()) continue;  // a task sized for another stance set: not part of this solve
      const Eigen::VectorXd ax = t.A * x;
      for (Eigen::Index i = 0; i < t.A.rows(); ++i) out.push_back({int(k), t.name, int(i), t.b[i], ax[i]});
    }
  }
  return out;
}

std::vector<TaskInequalities> level_inequalities(const std::vector<Level>& levels, const Eigen::VectorXd& x) {
  std::vector<TaskInequalities> out;
  for (std::size_t k = 0; k < levels.size(); ++k) {
    for (const Task& t : levels[k].tasks) {
      if (t.C.rows() == 0 || t.C.cols() != x.size()) continue;
      TaskInequalities r{int(k), t.name, int(t.C.rows()), 0, 0.0};
      const Eigen::VectorXd slack = t.C * x - t.d;
      for (Eigen::Index i = 0; i < slack.size(); ++i) {
        r.active += slack[i] > -1e-7;
        r.worst_violation = std::max(r.worst_violation, slack[i]);
      }
      out.push_back(r);
    }
  }
  return out;
}

}  // namespace qm::wbc
