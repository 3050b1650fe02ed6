// Test helper shared by the WBC tests: the shipped config/wbc.toml and config/admittance.toml.
#pragma once

#include <array>
#include <string>

#include "qm/common/robot_config.hpp"
#include "qm/wbc/whole_body_controller.hpp"

namespace qm::wbc::test_support {

// Effort limits as qm_wbc reads them from the model's actuator ranges: the legs' exactly
// (robots/aliengo_kinova.xml: 35.278 N m hips and thighs, 44.4 N m knees); for the arm any value
// above config/wbc.toml's 20 N m arm limit, which is the one that applies.
inline WbcConfig shipped_wbc_config(Mode mode) {
  const std::string source = QM_SOURCE_DIR;
  std::array<double, kNumJoints> effort;
  for (int i = 0; i < kNumJoints; ++i) effort[i] = i < kFirstArmJoint ? (i % 3 == 2 ? 44.4 : 35.278) : 40.0;
  WbcConfig c = load_wbc_config(Config::load(source + "/config/wbc.toml"),
                                Config::load(source + "/config/admittance.toml"), effort);
  c.mode = mode;
  return c;
}

}  // namespace qm::wbc::test_support
