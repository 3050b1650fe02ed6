#pragma once
// The one joint order of the whole stack (robots/README.md): every 18-vector in a message,
// a config file or a library uses it.
#include <array>
#include <string_view>

namespace qm {

inline constexpr int kNumLegJoints = 12;
inline constexpr int kNumArmJoints = 6;
inline constexpr int kNumJoints = kNumLegJoints + kNumArmJoints;
inline constexpr int kNumFeet = 4;
inline constexpr int kFirstArmJoint = kNumLegJoints;

inline constexpr std::array<std::string_view, kNumJoints> kJointNames = {
    "RF_HAA",           "RF_HFE",           "RF_KFE",           "LF_HAA",           "LF_HFE",
    "LF_KFE",           "RH_HAA",           "RH_HFE",           "RH_KFE",           "LH_HAA",
    "LH_HFE",           "LH_KFE",           "j2n6s300_joint_1", "j2n6s300_joint_2", "j2n6s300_joint_3",
    "j2n6s300_joint_4", "j2n6s300_joint_5", "j2n6s300_joint_6"};

// The index of a joint in kJointNames, or -1 when no joint has that name.
constexpr int joint_index(std::string_view name) {
  for (int i = 0; i < kNumJoints; ++i) {
    if (kJointNames[i] == name) return i;
  }
  return -1;
}
static_assert(joint_index("LF_HAA") == 3 && joint_index("j2n6s300_joint_1") == kFirstArmJoint &&
              joint_index("no such joint") == -1);

// Foot order of every 4-array: RF, LF, RH, LH (the leg order above).
inline constexpr std::array<std::string_view, kNumFeet> kFootNames = {"RF", "LF", "RH", "LH"};
inline constexpr std::array<std::string_view, kNumFeet> kFootBodies = {"RF_FOOT", "LF_FOOT", "RH_FOOT", "LH_FOOT"};

}  // namespace qm
