#pragma once
// config/robot.toml: the nominal standing configuration (start pose of the simulator, target of
// the stand controller), in the joint order of joint_order.hpp.
#include <array>
#include <string>

#include "qm/common/config.hpp"
#include "qm/common/joint_order.hpp"

namespace qm {

struct NominalPose {
  std::array<double, 3> base_position{};
  std::array<double, 4> base_orientation_wxyz{1, 0, 0, 0};
  std::array<double, kNumJoints> joint_positions{};
};

NominalPose load_nominal_pose(const Config& robot_config);

// `path` if absolute, else relative to the directory of the config file `relative_to`.
std::string resolve_path(const std::string& path, const std::string& relative_to);

}  // namespace qm
