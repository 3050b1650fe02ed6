#include "qm/wbc/hierarchical_qp.hpp"

#include <random>

#include <gtest/gtest.h>

namespace qm::wbc {
namespace {

Task equality(const Eigen::MatrixXd& A, const Eigen::VectorXd& b) {
  Task t;
  t.A = A;
  t.b = b;
  return t;
}
Task inequality(const Eigen::MatrixXd& C, const Eigen::VectorXd& d) {
  Task t;
  t.C = C;
  t.d = d;
  return t;
}
Eigen::MatrixXd row(std::initializer_list<double> v) {
  Eigen::MatrixXd m(1, v.size());
  int i = 0;
  for (double x : v) m(0, i++) = x;
  return m;
}
Eigen::VectorXd vec(double v) {
  return Eigen::VectorXd::Constant(1, v);
}

TEST(HierarchicalQp, LowerLevelsWorkInTheNullSpaceOfHigherOnes) {
  HierarchicalQp hqp;
  std::vector<Level> levels(2);
  levels[0].tasks = {equality(row({1, 0}), vec(1))};
  levels[1].tasks = {equality(row({1, 1}), vec(5))};
  Eigen::VectorXd x;
  ASSERT_TRUE(hqp.solve(levels, 2, x));
  EXPECT_NEAR(x[0], 1, 1e-9);
  EXPECT_NEAR(x[1], 4, 1e-9);
}

TEST(HierarchicalQp, HigherInequalitiesBindLowerLevels) {
  HierarchicalQp hqp;
  std::vector<Level> levels(2);
  levels[0].tasks = {inequality(row({0, 1}), vec(2))};  // x1 <= 2
  levels[1].tasks = {equality(row({0, 1}), vec(5))};    // wants x1 = 5
  Eigen::VectorXd x;
  ASSERT_TRUE(hqp.solve(levels, 2, x));
  EXPECT_NEAR(x[1], 2, 1e-7);
}

TEST(HierarchicalQp, AnInfeasibleLowerInequalityTakesSlackInsteadOfMovingAHigherOptimum) {
  HierarchicalQp hqp;
  std::vector<Level> levels(2);
  levels[0].tasks = {equality(row({1, 0}), vec(1))};     // x0 = 1
  levels[1].tasks = {inequality(row({-1, 0}), vec(-3)),  // x0 >= 3: impossible now
                     equality(row({0, 1}), vec(7))};
  Eigen::VectorXd x;
  ASSERT_TRUE(hqp.solve(levels, 2, x));
  EXPECT_NEAR(x[0], 1, 1e-9);
  EXPECT_NEAR(x[1], 7, 1e-7);
  EXPECT_NEAR(hqp.reports()[1].inequality_violation, 2, 1e-7);
}

// Random hierarchies: solving more levels never changes what the higher ones achieved.
TEST(HierarchicalQp, ALowerLevelNeverWorsensAHigherLevelsResidual) {
  std::mt19937 rng(7);
  std::normal_distribution<double> N(0, 1);
  auto random = [&](int r, int c) {
    Eigen::MatrixXd m(r, c);
    for (int i = 0; i < r; ++i)
      for (int j = 0; j < c; ++j) m(i, j) = N(rng);
    return m;
  };
  auto rvec = [&](int r) {
    Eigen::VectorXd v(r);
    for (int i = 0; i < r; ++i) v[i] = N(rng);
    return v;
  };
  const int n = 12;
  for (int trial = 0; trial < 100; ++trial) {
    std::vector<Level> levels(3);
    // Level 1: a rank-deficient equality block (more rows than rank) and feasible inequalities.
    Eigen::MatrixXd A1 = random(3, 2) * random(2, n);
    levels[0].tasks = {equality(A1, rvec(3)),
                       inequality(random(4, n), rvec(4).cwiseAbs() + Eigen::VectorXd::Constant(4, 1))};
    // Level 2: an equality block that conflicts with level 1, and inequalities.
    levels[1].tasks = {equality(random(5, n), rvec(5)), inequality(random(3, n), rvec(3))};
    // Level 3: tasks that would like to pull everything elsewhere, and a box.
    levels[2].tasks = {equality(Eigen::MatrixXd::Identity(n, n), 10 * rvec(n)),
                       inequality(random(6, n), rvec(6) - Eigen::VectorXd::Constant(6, 5))};
    std::vector<double> alone_eq, alone_in;
    for (int k = 1; k <= 3; ++k) {
      HierarchicalQp hqp;
      std::vector<Level> prefix(levels.begin(), levels.begin() + k);
      Eigen::VectorXd x;
      ASSERT_TRUE(hqp.solve(prefix, n, x)) << "trial " << trial;
      alone_eq.push_back(hqp.reports()[k - 1].equality_residual);
      alone_in.push_back(hqp.reports()[k - 1].inequality_violation);
      for (int j = 0; j < k - 1; ++j) {
        // Adding level k changed neither residual of level j (solver tolerance).
        EXPECT_NEAR(hqp.reports()[j].equality_residual, alone_eq[j], 1e-6 * (1 + alone_eq[j])) << trial << " " << j;
        EXPECT_LE(hqp.reports()[j].inequality_violation, alone_in[j] + 1e-6) << trial << " " << j;
      }
    }
  }
}

TEST(HierarchicalQp, HotStartsWhenTheStructureRepeats) {
  HierarchicalQp hqp;
  std::vector<Level> levels(2);
  levels[0].tasks = {inequality(row({0, 1}), vec(2))};
  levels[1].tasks = {equality(row({0, 1}), vec(5)), equality(row({1, 0}), vec(3))};
  Eigen::VectorXd x1, x2;
  ASSERT_TRUE(hqp.solve(levels, 2, x1));
  EXPECT_EQ(hqp.reports()[1].hot_starts, 0);
  levels[1].tasks[1].b[0] = 4;
  ASSERT_TRUE(hqp.solve(levels, 2, x2));
  EXPECT_EQ(hqp.reports()[1].hot_starts, 1);
  EXPECT_NEAR(x2[0], 4, 1e-7);
  EXPECT_NEAR(x2[1], 2, 1e-7);
}

TEST(HierarchicalQp, CountsItsColdAndHotStarts) {
  HierarchicalQp hqp;
  std::vector<Level> levels(2);
  levels[0].tasks = {inequality(row({0, 1}), vec(2))};
  levels[1].tasks = {equality(row({0, 1}), vec(5)), equality(row({1, 0}), vec(3))};
  Eigen::VectorXd x;
  ASSERT_TRUE(hqp.solve(levels, 2, x));
  EXPECT_EQ(hqp.reports()[0].cold_starts + hqp.reports()[0].hot_starts, 0);  // closed form
  EXPECT_EQ(hqp.reports()[1].cold_starts, 1);
  EXPECT_EQ(hqp.reports()[1].hot_starts, 0);
  levels[1].tasks[1].b[0] = 4;
  ASSERT_TRUE(hqp.solve(levels, 2, x));
  EXPECT_EQ(hqp.reports()[1].cold_starts, 0);
  EXPECT_EQ(hqp.reports()[1].hot_starts, 1);
  // The lower inequality cannot hold: the hard QP (never used before: cold) fails and the level
  // is solved again with slack (the same sizes as before: hot). Two QPs, both counted.
  levels[0].tasks = {equality(row({1, 0}), vec(1))};
  levels[1].tasks = {inequality(row({-1, 0}), vec(-3)), equality(row({0, 1}), vec(7))};
  ASSERT_TRUE(hqp.solve(levels, 2, x));
  EXPECT_EQ(hqp.reports()[1].cold_starts, 1);
  EXPECT_EQ(hqp.reports()[1].hot_starts, 1);
  EXPECT_EQ(hqp.reports()[1].status, 0);
}

// A level of inequalities only below an equality: the equality's minimum-norm point (0, 0)
// violates x0 + x1 >= 2, so the first solve needs a QP. On the next solve the last solution,
// moved into the new null space, meets them and is taken; when it no longer does, a QP again.
TEST(HierarchicalQp, ALevelOfInequalitiesOnlyStartsFromTheLastSolution) {
  HierarchicalQp hqp;
  std::vector<Level> levels(3);
  levels[0].tasks = {equality(row({1, -1, 0}), vec(0))};      // x0 = x1
  levels[1].tasks = {inequality(row({-1, -1, 0}), vec(-2))};  // x0 + x1 >= 2
  levels[2].tasks = {equality(Eigen::MatrixXd::Identity(3, 3), Eigen::Vector3d(0, 0, 3))};
  Eigen::VectorXd x;
  ASSERT_TRUE(hqp.solve(levels, 3, x));
  EXPECT_EQ(hqp.reports()[1].cold_starts, 1);
  EXPECT_NEAR(x[0], 1, 1e-7);
  EXPECT_NEAR(x[1], 1, 1e-7);
  EXPECT_NEAR(x[2], 3, 1e-7);

  levels[0].tasks[0].b[0] = 0.5;  // x0 = x1 + 0.5: (1, 1, 3) moved into it is (1.25, 0.75, 3)
  ASSERT_TRUE(hqp.solve(levels, 3, x));
  EXPECT_EQ(hqp.reports()[1].status, LevelReport::kLastSolution);
  EXPECT_EQ(hqp.reports()[1].cold_starts + hqp.reports()[1].hot_starts, 0);
  EXPECT_NEAR(x[0] - x[1], 0.5, 1e-9);  // the higher equality still holds
  EXPECT_GE(x[0] + x[1], 2 - 1e-7);     // and the inequality
  EXPECT_NEAR(x[0] + x[1], 2, 1e-7);    // the lowest level pulls toward 0 until it binds
  EXPECT_NEAR(x[2], 3, 1e-7);

  levels[1].tasks[0].d[0] = -4;  // x0 + x1 >= 4: the last solution no longer meets it
  ASSERT_TRUE(hqp.solve(levels, 3, x));
  EXPECT_GE(hqp.reports()[1].status, 0);
  EXPECT_NEAR(x[0] + x[1], 4, 1e-7);
  EXPECT_NEAR(x[0] - x[1], 0.5, 1e-9);

  hqp.reset();  // forgets the last solution too
  ASSERT_TRUE(hqp.solve(levels, 3, x));
  EXPECT_GE(hqp.reports()[1].status, 0);
}

}  // namespace
}  // namespace qm::wbc
