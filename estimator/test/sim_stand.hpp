#pragma once
// Test/bench helper: the MuJoCo robot (qm_sim, the HAL's physics) held standing by a joint PD
// with the gains of config/stand.toml, producing the estimator's inputs and the ground truth
// tick by tick like the sim HAL does (sample, control, step, forward).
#include <array>
#include <string>

#include "qm/common/config.hpp"
#include "qm/common/robot_config.hpp"
#include "qm/estimator/base_estimator.hpp"
#include "qm/sim/mujoco_sim.hpp"

namespace qm::estimator::testing {

inline sim::SimConfig stand_sim_config() {
  const std::string root = QM_SOURCE_DIR;
  NominalPose nominal = load_nominal_pose(Config::load(root + "/config/robot.toml"));
  sim::SimConfig c;
  c.scene_path = root + "/robots/scene.xml";
  c.base_position = nominal.base_position;
  c.base_orientation_wxyz = nominal.base_orientation_wxyz;
  c.joint_positions = nominal.joint_positions;
  return c;
}

class StandingSim {
 public:
  StandingSim() : sim_(stand_sim_config()) {
    const std::string root = QM_SOURCE_DIR;
    Config stand = Config::load(root + "/config/stand.toml");
    kp_ = stand.get_array<kNumJoints>("gains.kp");
    kd_ = stand.get_array<kNumJoints>("gains.kd");
    q_nom_ = stand_sim_config().joint_positions;
    sim_.forward();
  }

  // The current sample as an EstimatorInput, and the truth of the same physics state.
  EstimatorInput input() const {
    sim::SensorSample s;
    sim_.read_sensors(s);
    EstimatorInput in;
    in.utime = static_cast<int64_t>(s.time * 1e6 + 0.5);
    in.q = s.q;
    in.qd = s.qd;
    in.tau = s.tau;
    in.imu_orientation_wxyz = s.imu_orientation_wxyz;
    in.imu_angular_velocity = s.imu_angular_velocity;
    in.imu_linear_acceleration = s.imu_linear_acceleration;
    return in;
  }
  sim::TruthSample truth() const {
    sim::TruthSample t;
    sim_.read_truth(t);
    return t;
  }

  // One 1 ms control tick of the joint PD.
  void tick() {
    sim::SensorSample s;
    sim_.read_sensors(s);
    std::array<double, kNumJoints> tau{};
    const auto& lim = sim_.effort_limits();
    for (int i = 0; i < kNumJoints; ++i) {
      double t = kp_[i] * (q_nom_[i] - s.q[i]) - kd_[i] * s.qd[i];
      tau[i] = std::max(-lim[i], std::min(lim[i], t));
    }
    sim_.set_joint_torques(tau);
    sim_.step();
    sim_.forward();
  }

  sim::MujocoSim& physics() { return sim_; }

 private:
  sim::MujocoSim sim_;
  std::array<double, kNumJoints> kp_{}, kd_{}, q_nom_{};
};

inline EstimatorConfig default_config() {
  return load_estimator_config(Config::load(std::string(QM_SOURCE_DIR) + "/config/estimator.toml"));
}

}  // namespace qm::estimator::testing
