#pragma once
// Headless (OSMesa) pictures of the robot at given configurations, e.g. replayed from a log's
// SIM_TRUTH qpos (tools: python/qmtools/experiments/render.py). No physics is stepped: each pose is
// placed with mj_forward and drawn.
//
// A pose file has one pose per line:  <name> <qpos[0] .. qpos[nq-1]> [<body> <fx> <fy> <fz>]
// The optional body and force draw the applied disturbance as MuJoCo's perturbation-force arrow.
// Each pose becomes <out_dir>/<name>.ppm (binary P6, top row first).
#include <array>
#include <stdexcept>
#include <string>

namespace qm::sim {

struct CameraOptions {
  int width = 640, height = 480;                  // image size [px]
  double distance = 2.2;                          // camera distance [m]
  double azimuth = 135, elevation = -20;          // [deg]
  std::array<double, 3> lookat{0.15, 0.0, 0.45};  // camera target [m], relative to the trunk when tracking
  bool track = true;                              // keep the trunk's x, y in view (else a fixed world point)
};

// What went wrong, with the exit code a tool should give: 2 bad input, 3 no offscreen OpenGL.
class RenderError : public std::runtime_error {
 public:
  RenderError(int code, const std::string& what) : std::runtime_error(what), code_(code) {}
  int code() const { return code_; }

 private:
  int code_;
};

// Renders every pose of `poses_path`; returns the number of images written. Throws RenderError.
int render_pose_file(const std::string& model_path, const std::string& poses_path, const std::string& out_dir,
                     const CameraOptions& camera);

}  // namespace qm::sim
