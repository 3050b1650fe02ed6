#include "qm/wbc/level_rows.hpp"

#include <gtest/gtest.h>

namespace qm::wbc {
namespace {

TEST(LevelRows, EachRowWithWhatItAskedAndWhatTheSolutionGaveIt) {
  // Level 1 asks x0 = 1 and x0 + x1 = 5 and x1 = 0: least squares gives them what it can.
  std::vector<Level> levels(2);
  Task a;
  a.name = "first";
  a.A = Eigen::MatrixXd::Identity(1, 2);
  a.b = Eigen::VectorXd::Constant(1, 1.0);
  a.C = Eigen::MatrixXd(2, 2);
  a.C << 1, 0, 0, 1;
  a.d = Eigen::Vector2d(1.0, 10.0);  // x0 <= 1 active at x0 = 1, x1 <= 10 not
  levels[0].tasks = {a};
  Task b;
  b.name = "second";
  b.A = Eigen::MatrixXd(2, 2);
  b.A << 1, 1, 0, 1;
  b.b = Eigen::Vector2d(5.0, 0.0);
  b.weight = 4.0;  // reported unweighted
  levels[1].tasks = {b};
  const Eigen::Vector2d x(1.0, 2.0);
  const std::vector<RowReport> rows = level_rows(levels, x);
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0].task, "first");
  EXPECT_DOUBLE_EQ(rows[0].asked, 1.0);
  EXPECT_DOUBLE_EQ(rows[0].achieved, 1.0);
  EXPECT_EQ(rows[2].level, 1);
  EXPECT_EQ(rows[2].row, 1);
  EXPECT_DOUBLE_EQ(rows[1].achieved, 3.0);
  EXPECT_DOUBLE_EQ(rows[2].asked, 0.0);
  EXPECT_DOUBLE_EQ(rows[2].achieved, 2.0);
  const std::vector<TaskInequalities> in = level_inequalities(levels, x);
  ASSERT_EQ(in.size(), 1u);
  EXPECT_EQ(in[0].rows, 2);
  EXPECT_EQ(in[0].active, 1);
  EXPECT_DOUBLE_EQ(in[0].worst_violation, 0.0);
  EXPECT_GT(level_inequalities(levels, Eigen::Vector2d(1.5, 0))[0].worst_violation, 0.49);
}

TEST(LevelRows, ATaskSizedForAnotherSolutionIsLeftOut) {
  std::vector<Level> levels(1);
  Task t;
  t.A = Eigen::MatrixXd::Identity(2, 3);
  t.b = Eigen::Vector2d(1, 1);
  levels[0].tasks = {t};
  EXPECT_TRUE(level_rows(levels, Eigen::Vector2d(0, 0)).empty());
}

}  // namespace
}  // namespace qm::wbc
