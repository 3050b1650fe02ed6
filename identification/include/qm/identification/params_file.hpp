#pragma once
// The fitted-parameters file qm_fit writes and the HAL's friction compensation reads
// (config/identification/README.md has its format): [meta], then per fitted joint
// [joint.<name>] with gain, offset, coulomb, viscous and their standard deviations; joints the
// data could not identify are listed in [not_identified] with the reason, without numbers.
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "qm/identification/friction_fit.hpp"

namespace qm::ident {

struct FitMeta {
  std::string log_path, log_sha256, model_path;
  double t0 = 0, t1 = 0;
  int64_t seq0 = 0, seq1 = 0, samples = 0;
  double filter_hz = 0, v_min = 0, total_cost = 0, fit_time_s = 0, model_time_s = 0;
  std::string created_by = "qm_fit";
};

// Writes the file (atomically: a temporary, then rename). Only excited joints get numbers.
void write_params(const std::string& path, const FitMeta& meta, const std::vector<JointFit>& fits);

struct FittedJoint {
  bool present = false;
  JointParams p, sigma;
};

// Reads a fitted file (qm/common/fitted_params.hpp, the reader the HAL uses too): per joint
// (joint order) the parameters, present = false for joints the file has no numbers for. Throws
// ConfigError naming the file: unknown joint names, a gain that is not positive, negative friction.
std::array<FittedJoint, kNumJoints> read_params(const std::string& path);

}  // namespace qm::ident
