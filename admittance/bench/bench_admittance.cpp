// qm_bench_admittance: the step time of the admittance: the 12 set-valued coordinates, the
// commanded force tau_d (given an updated robot model), and both with the model update, at
// states near the nominal pose. Prints median and p99 of each.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>
#include <vector>

#include "qm/admittance/commanded_force.hpp"
#include "qm/common/robot_config.hpp"

using namespace qm;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  const std::string source = argc > 1 ? argv[1] : QM_SOURCE_DIR;
  const int n = argc > 2 ? std::atoi(argv[2]) : 50000;
  auto config = admittance::load_admittance_config(Config::load(source + "/config/admittance.toml"));
  NominalPose pose = load_nominal_pose(Config::load(source + "/config/robot.toml"));
  model::RobotModel m(source + "/robots/scene.xml");
  model::GeneralizedState s = model::standing_state(pose);
  m.update(s);
  admittance::EndEffectorTarget target;
  target.position = m.ee_position();
  target.orientation = Eigen::Quaterniond(m.ee_rotation());

  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(-1, 1);
  admittance::BankState bank;
  std::vector<double> t_bank, t_force, t_total;
  t_bank.reserve(n);
  t_force.reserve(n);
  t_total.reserve(n);
  double sink = 0;
  for (int k = 0; k < n; ++k) {
    model::GeneralizedState x = s;
    for (int i = 0; i < kNumJoints; ++i) {
      x.q[i] += 0.02 * U(rng);
      x.qd[i] = 0.2 * U(rng);
    }
    x.base_linear_velocity = 0.05 * Eigen::Vector3d(U(rng), U(rng), U(rng));
    const auto t0 = Clock::now();
    m.update(x);
    const auto t1 = Clock::now();
    admittance::BankInputs in;
    in.tau_d = admittance::commanded_force(m, target, config.impedance_stiffness, config.impedance_damping);
    const auto t2 = Clock::now();
    for (int i = 0; i < admittance::kNumCoordinates; ++i) {
      in.q[i] = m.admittance_position()[i];
      in.qd[i] = m.admittance_velocity()[i];
      in.q0[i] = in.q[i];
    }
    in.tau_f = admittance::to_admittance_force(m, m.gravity());
    in.fz = 268;
    const auto t3 = Clock::now();
    admittance::BankOutputs out = admittance::step(config, bank, in);
    const auto t4 = Clock::now();
    sink += out.tau[7];
    auto us = [](auto a, auto b) { return std::chrono::duration<double, std::micro>(b - a).count(); };
    t_bank.push_back(us(t3, t4));
    t_force.push_back(us(t1, t2));
    t_total.push_back(us(t0, t4));
  }
  auto report = [](const char* what, std::vector<double>& v) {
    std::sort(v.begin(), v.end());
    std::printf("%-44s median %7.2f us   p99 %7.2f us\n", what, v[v.size() / 2], v[std::size_t(0.99 * (v.size() - 1))]);
  };
  std::printf("admittance step, %d ticks at states near the nominal pose\n", n);
  report("12 set-valued coordinates (bank step)", t_bank);
  report("commanded force tau_d (model updated)", t_force);
  report("model update + tau_d + tau_f + bank step", t_total);
  return sink == 12345.678 ? 1 : 0;  // keeps the work observable
}
