// qm_bench_estimator [ticks]: BaseEstimator::step time on recorded inputs of the simulated
// robot standing (sim_stand.hpp); prints median and p99 in microseconds.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

#include "../test/sim_stand.hpp"

using namespace qm::estimator;

int main(int argc, char** argv) {
  const int ticks = argc > 1 ? std::atoi(argv[1]) : 5000;
  testing::StandingSim sim;
  std::vector<EstimatorInput> inputs;
  inputs.reserve(ticks);
  for (int k = 0; k < ticks; ++k) {
    inputs.push_back(sim.input());
    sim.tick();
  }
  auto run = [&](bool gait, const char* what) {
    BaseEstimator est(testing::default_config());
    if (gait) est.set_gait({Gait::kStand});
    std::vector<double> us(inputs.size());
    for (std::size_t k = 0; k < inputs.size(); ++k) {
      auto t0 = std::chrono::steady_clock::now();
      est.step(inputs[k]);
      auto t1 = std::chrono::steady_clock::now();
      us[k] = std::chrono::duration<double, std::micro>(t1 - t0).count();
    }
    std::sort(us.begin(), us.end());
    auto at = [&](double q) { return us[std::size_t(q * double(us.size() - 1) + 0.5)]; };
    std::printf("%-44s median %7.2f us   p99 %7.2f us   (n = %zu)\n", what, at(0.5), at(0.99), us.size());
  };
  std::printf("qm_bench_estimator: BaseEstimator::step (IMU check, leg kinematics, KF predict + 4 foot updates)\n");
  run(true, "step, stance from GAIT_STAND");
  run(false, "step, stance from the foot-force fallback");
  return 0;
}
