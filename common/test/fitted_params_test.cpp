#include "qm/common/fitted_params.hpp"

#include <fstream>

#include <gtest/gtest.h>

#include "qm/common/config.hpp"

namespace qm {
namespace {

std::string write(const std::string& text) {
  const std::string path = std::string(::testing::TempDir()) + "/qm_fitted_params.toml";
  std::ofstream(path) << text;
  return path;
}

std::string error_of(const std::string& text) {
  try {
    read_fitted_params(write(text));
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(FittedParams, ReadsTheJointsItHasNumbersFor) {
  const auto p = read_fitted_params(
      write("[meta]\nlog = \"run.lcmlog\"\n[joint.RF_KFE]\ngain = 0.9\ngain_sigma = 0.001\noffset = 0.1\n"
            "coulomb = 0.6\nviscous = 0.3\ntermination = \"CONVERGENCE\"\n[not_identified]\n"
            "j2n6s300_joint_6 = \"not excited\"\n"));
  EXPECT_TRUE(p[2].present);
  EXPECT_DOUBLE_EQ(p[2].gain, 0.9);
  EXPECT_DOUBLE_EQ(p[2].gain_sigma, 0.001);
  EXPECT_DOUBLE_EQ(p[2].offset, 0.1);
  EXPECT_DOUBLE_EQ(p[2].coulomb, 0.6);
  EXPECT_DOUBLE_EQ(p[2].viscous, 0.3);
  EXPECT_DOUBLE_EQ(p[2].viscous_sigma, 0);
  EXPECT_FALSE(p[0].present);
  EXPECT_FALSE(p[17].present);
}

TEST(FittedParams, RefusesBadFilesNamingTheJointAndTheReason) {
  const std::string good = "offset = 0.0\ncoulomb = 0.0\nviscous = 0.0\n";
  std::string e = error_of("[joint.NOT_A_JOINT]\ngain = 1.0\n" + good);
  EXPECT_NE(e.find("NOT_A_JOINT"), std::string::npos) << e;
  e = error_of("[joint.RF_KFE]\ngain = -1.0\n" + good);
  EXPECT_NE(e.find("RF_KFE"), std::string::npos) << e;
  EXPECT_NE(e.find("gain must be positive"), std::string::npos) << e;
  e = error_of("[joint.RF_KFE]\ngain = 1.0\noffset = 0.0\ncoulomb = -0.1\nviscous = 0.0\n");
  EXPECT_NE(e.find("non-negative"), std::string::npos) << e;
  e = error_of("[joint.RF_KFE]\ngain = 1.0\noffset = nan\ncoulomb = 0.1\nviscous = 0.0\n");
  EXPECT_NE(e.find("RF_KFE"), std::string::npos) << e;
  e = error_of("[joint.RF_KFE]\ngain = 1.0\ncoulomb = 0.1\nviscous = 0.0\n");  // no offset
  EXPECT_NE(e.find("offset"), std::string::npos) << e;
  e = error_of("[joint.RF_KFE]\ngain = 1.0\n" + good + "[metta]\nx = 1\n");  // misspelled table
  EXPECT_NE(e.find("metta"), std::string::npos) << e;
}

}  // namespace
}  // namespace qm
