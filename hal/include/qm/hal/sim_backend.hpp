#pragma once
// The simulated robot behind the HAL: MuJoCo physics stepped inside write(), the joint control
// law evaluated at every physics step like a motor driver's inner loop.
#include <memory>
#include <vector>

#include "qm/hal/hardware_interface.hpp"
#include "qm/sim/mujoco_sim.hpp"

namespace qm::hal {

class SimulationAccess {
 public:
  virtual ~SimulationAccess() = default;
  // Throws sim::SimError (unknown body or site, bad numbers); nothing changes then.
  virtual void add_disturbance(const sim::Disturbance& d) = 0;
  virtual void read_truth(sim::TruthSample& out) = 0;
};

struct SimBackendConfig {
  sim::SimConfig sim;
  double control_period = 0.001;  // [s]; a whole multiple of the physics timestep
  JointArray default_damping{};   // [N m s/rad] for damping mode
  // Applied from activate() on, at their simulated start times (a scenario's [[disturbance]]).
  std::vector<sim::Disturbance> scheduled_disturbances;
};

class SimBackend final : public HardwareBackend, public SimulationAccess {
 public:
  // Throws sim::SimError: a bad model, or a scheduled disturbance on an unknown body or site.
  explicit SimBackend(const SimBackendConfig& config);

  std::string name() const override { return "sim"; }
  double control_period() const override { return config_.control_period; }
  const JointArray& effort_limits() const override { return sim_.effort_limits(); }
  void activate() override;
  bool read(RobotSample& out) override;
  WriteResult write(const JointCommand& command) override;
  void deactivate() override {}
  SimulationAccess* simulation() override { return this; }

  void add_disturbance(const sim::Disturbance& d) override { sim_.add_disturbance(d); }
  void read_truth(sim::TruthSample& out) override { sim_.read_truth(out); }

  sim::MujocoSim& physics() { return sim_; }

 private:
  SimBackendConfig config_;
  sim::MujocoSim sim_;
  int substeps_ = 1;
  sim::SensorSample sensors_;
};

}  // namespace qm::hal
