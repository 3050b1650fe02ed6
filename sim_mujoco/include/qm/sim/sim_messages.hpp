#pragma once
// The simulator's LCM messages, shared by the sim HAL and the virtual CAN robot: SIM_TRUTH out,
// DISTURBANCE in.
#include <qm/disturbance_t.hpp>
#include <qm/sim_truth_t.hpp>

#include "qm/sim/mujoco_sim.hpp"

namespace qm::sim {

void to_message(const TruthSample& t, int64_t seq, qm::sim_truth_t& m);
Disturbance from_message(const qm::disturbance_t& m);

}  // namespace qm::sim
