#pragma once
// The one test of an OPERATOR_CMD's targets, shared by qm_wbc and qm_admittance so that both
// modes refuse the same commands: every number finite, and an end-effector orientation that is a
// usable quaternion (norm above 0.5; it is normalized by the user of the command).
#include <cmath>

#include <qm/operator_command_t.hpp>

namespace qm {

inline bool operator_targets_valid(const qm::operator_command_t& m) {
  double norm2 = 0;
  for (double x : m.ee_target_orientation_wxyz) {
    if (!std::isfinite(x)) return false;
    norm2 += x * x;
  }
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(m.ee_target_position[i]) || !std::isfinite(m.base_target_position[i]) ||
        !std::isfinite(m.base_target_rpy[i])) {
      return false;
    }
  }
  return norm2 > 0.25;
}

}  // namespace qm
