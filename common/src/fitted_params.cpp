#include "qm/common/fitted_params.hpp"

#include <cmath>

#include "qm/common/config.hpp"

namespace qm {

std::array<FittedJointParams, kNumJoints> read_fitted_params(const std::string& path) {
  const Config c = Config::load(path);
  std::array<FittedJointParams, kNumJoints> out{};
  c.tolerate("meta");
  c.tolerate("not_identified");
  for (const std::string& name : c.keys("joint")) {
    const int j = joint_index(name);
    if (j < 0) throw ConfigError(path + ": [joint." + name + "]: no joint of that name");
    const std::string k = "joint." + name + ".";
    FittedJointParams& f = out[j];
    f.present = true;
    f.gain = c.get_double(k + "gain");
    f.offset = c.get_double(k + "offset");
    f.coulomb = c.get_double(k + "coulomb");
    f.viscous = c.get_double(k + "viscous");
    f.gain_sigma = c.get_double(k + "gain_sigma", 0);
    f.offset_sigma = c.get_double(k + "offset_sigma", 0);
    f.coulomb_sigma = c.get_double(k + "coulomb_sigma", 0);
    f.viscous_sigma = c.get_double(k + "viscous_sigma", 0);
    c.tolerate("joint." + name);  // fit metadata per joint
    if (!(f.gain > 0) || !std::isfinite(f.gain))
      throw ConfigError(path + ": joint " + name + ": gain must be positive");
    if (!(f.coulomb >= 0) || !(f.viscous >= 0) || !std::isfinite(f.offset) || !std::isfinite(f.coulomb) ||
        !std::isfinite(f.viscous)) {
      throw ConfigError(path + ": joint " + name + ": friction must be non-negative and finite");
    }
  }
  c.reject_unknown_keys();
  return out;
}

}  // namespace qm
