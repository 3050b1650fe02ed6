#pragma once
// Angles of continuous coordinates (the trunk's yaw), compared across the +-pi seam.
#include <cmath>

namespace qm {

// a mapped to [-pi, pi]: the difference of two angles the short way round.
inline double wrap_angle(double a) {
  return std::remainder(a, 2 * M_PI);
}

}  // namespace qm
