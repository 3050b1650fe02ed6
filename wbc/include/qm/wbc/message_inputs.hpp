#pragma once
// From the messages to the controller's inputs: shared by qm_wbc and the WBC benchmark, so that
// what is timed is what runs.
#include <Eigen/Geometry>
#include <qm/base_state_t.hpp>
#include <qm/proxy_state_t.hpp>
#include <qm/robot_state_t.hpp>

#include "qm/robot_model/robot_model.hpp"
#include "qm/wbc/whole_body_controller.hpp"

namespace qm::wbc {

// Trunk from BASE_STATE, joints from ROBOT_STATE. False if any number is not finite.
bool to_generalized_state(const qm::robot_state_t& s, const qm::base_state_t& b, model::GeneralizedState& g);

// The wrist F/T reading (its own frame, about its origin) -> the wrench on the end-effector,
// world frame, about the end-effector point. `ft_in_ee` is the sensor's pose in the EE frame;
// `m` must be updated.
model::Vector6 end_effector_wrench(const model::RobotModel& m, const Eigen::Isometry3d& ft_in_ee,
                                   const qm::robot_state_t& s);

// The pose of site `from` in the frame of site `to` (rigidly attached sites).
Eigen::Isometry3d relative_site_pose(const model::RobotModel& m, const char* from, const char* to);

// PROXY outputs into the inputs (mode ours). False if any is not finite.
bool copy_proxy(const qm::proxy_state_t& p, WbcInputs& in);

}  // namespace qm::wbc
