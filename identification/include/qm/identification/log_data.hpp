#pragma once
// What an identification needs from a recorded run: the ROBOT_STATE stream (and how many
// JOINT_CMD arrived), read from an LCM log by qm_fit. Errors name the file and the problem.
#include <array>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "qm/common/joint_order.hpp"

namespace qm::ident {

class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct StateSample {
  int64_t seq = 0;
  double t = 0;  // robot time [s]
  std::array<double, kNumJoints> q{}, qd{}, tau{};
  uint32_t clamped_mask = 0;
  int8_t hal_state = 0;
};

struct JointCommandSample {  // what the drives were asked for (the PD fit of the vcan path)
  int64_t seq = 0;
  int8_t mode = 0;
  std::array<double, kNumJoints> tau_ff{}, q_des{}, qd_des{}, kp{}, kd{};
};

struct LogData {
  std::string path;
  std::string sha256;                        // of the whole file
  std::vector<StateSample> states;           // by seq, each seq once (the HAL repeats state 0)
  std::vector<JointCommandSample> commands;  // by seq, each once
  int64_t events = 0;
  int64_t undecodable = 0;  // ROBOT_STATE / JOINT_CMD payloads that did not decode
};

// Reads the log. Throws InputError: no such file, not an LCM log, no ROBOT_STATE.
LogData read_log(const std::string& path);

// SHA-256 of a file as 64 hex digits (the log's identity in the fitted file's metadata).
std::string sha256_file(const std::string& path);

}  // namespace qm::ident
