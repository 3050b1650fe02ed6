// qm_bench_robot_model [scene.xml] [iterations]: time of RobotModel::update (everything) and
// update_kinematics at random states; prints median and p99 in microseconds.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "qm/robot_model/robot_model.hpp"

using qm::model::GeneralizedState;
using qm::model::RobotModel;

static void report(const char* what, std::vector<double>& us) {
  std::sort(us.begin(), us.end());
  auto at = [&](double q) { return us[std::size_t(q * double(us.size() - 1) + 0.5)]; };
  std::printf("%-34s median %7.2f us   p99 %7.2f us   (n = %zu)\n", what, at(0.5), at(0.99), us.size());
}

int main(int argc, char** argv) {
  const std::string scene = argc > 1 ? argv[1] : std::string(QM_SOURCE_DIR) + "/robots/scene.xml";
  const int n = argc > 2 ? std::atoi(argv[2]) : 20000;
  RobotModel model(scene);
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<GeneralizedState> states(256);
  for (auto& s : states) {
    s.base_position = Eigen::Vector3d(u(rng), u(rng), 0.4);
    s.base_orientation = Eigen::Quaterniond(1, 0.1 * u(rng), 0.1 * u(rng), 0.1 * u(rng)).normalized();
    s.base_linear_velocity = Eigen::Vector3d(u(rng), u(rng), u(rng));
    s.base_angular_velocity = Eigen::Vector3d(u(rng), u(rng), u(rng));
    for (int i = 0; i < qm::kNumJoints; ++i) {
      s.q[i] = u(rng);
      s.qd[i] = u(rng);
    }
    for (int l = 0; l < 4; ++l) s.q[3 * l + 2] = -1.6 + 0.5 * u(rng);
    s.q[13] = 2.9;
    s.q[14] = 1.0;
  }
  std::vector<double> full(n), kin(n);
  double sink = 0;
  for (int k = 0; k < n; ++k) {
    const auto& s = states[k % states.size()];
    auto t0 = std::chrono::steady_clock::now();
    model.update(s);
    auto t1 = std::chrono::steady_clock::now();
    sink += model.ee_lambda()(0, 0);
    full[k] = std::chrono::duration<double, std::micro>(t1 - t0).count();
  }
  for (int k = 0; k < n; ++k) {
    const auto& s = states[k % states.size()];
    auto t0 = std::chrono::steady_clock::now();
    model.update_kinematics(s);
    auto t1 = std::chrono::steady_clock::now();
    sink += model.foot_position(0)[2];
    kin[k] = std::chrono::duration<double, std::micro>(t1 - t0).count();
  }
  std::printf("qm_bench_robot_model: %s\n", scene.c_str());
  report("RobotModel::update (full)", full);
  report("RobotModel::update_kinematics", kin);
  if (!std::isfinite(sink)) return 1;
  return 0;
}
