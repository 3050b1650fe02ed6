#pragma once
// The fitted-parameters file (config/identification/README.md has its format), read once for
// its two users: qm_fit --evaluate and the HAL's friction compensation. [meta], then per fitted
// joint [joint.<name>] with gain, offset, coulomb, viscous and optionally their standard
// deviations (<key>_sigma); joints the data could not identify are listed in [not_identified]
// with the reason, without numbers.
#include <array>
#include <string>

#include "qm/common/joint_order.hpp"

namespace qm {

struct FittedJointParams {
  bool present = false;  // the file has numbers for this joint
  double gain = 1, offset = 0, coulomb = 0, viscous = 0;
  double gain_sigma = 0, offset_sigma = 0, coulomb_sigma = 0, viscous_sigma = 0;
};

// Per joint, in joint order. Throws ConfigError naming the file and the joint: an unknown joint
// name, a missing value, a gain that is not positive, negative or non-finite friction or offset,
// an unknown key.
std::array<FittedJointParams, kNumJoints> read_fitted_params(const std::string& path);

}  // namespace qm
