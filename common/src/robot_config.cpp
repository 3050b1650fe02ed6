#include "qm/common/robot_config.hpp"

#include <cmath>

namespace qm {

NominalPose load_nominal_pose(const Config& c) {
  NominalPose p;
  p.base_position = c.get_array<3>("nominal.base_position");
  p.base_orientation_wxyz = c.get_array<4>("nominal.base_orientation_wxyz");
  p.joint_positions = c.get_array<kNumJoints>("nominal.joint_positions");
  double n = 0;
  for (double x : p.base_orientation_wxyz) n += x * x;
  if (std::abs(std::sqrt(n) - 1.0) > 1e-6) {
    c.fail("nominal.base_orientation_wxyz", "must be a unit quaternion");
  }
  c.reject_unknown_keys();
  return p;
}

std::string resolve_path(const std::string& path, const std::string& relative_to) {
  if (path.empty() || path[0] == '/') return path;
  auto slash = relative_to.find_last_of('/');
  if (slash == std::string::npos) return path;
  return relative_to.substr(0, slash + 1) + path;
}

}  // namespace qm
