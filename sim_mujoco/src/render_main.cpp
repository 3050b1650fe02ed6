// qm_render: headless (OSMesa) pictures of robot poses (qm/sim/pose_renderer.hpp).
//
//   qm_render --model robots/scene.xml --poses poses.txt --out-dir DIR [--width 640 --height 480]
#include <cstdio>
#include <vector>

#include <CLI/CLI.hpp>

#include "qm/sim/pose_renderer.hpp"

int main(int argc, char** argv) {
  CLI::App app{"qm_render: headless OSMesa renders of robot poses"};
  std::string model_path, poses_path, out_dir;
  qm::sim::CameraOptions camera;
  std::vector<double> lookat(camera.lookat.begin(), camera.lookat.end());
  app.add_option("--model", model_path, "MJCF scene (robots/scene.xml)")->required();
  app.add_option("--poses", poses_path, "text file: name qpos... [body fx fy fz] per line")->required();
  app.add_option("--out-dir", out_dir, "folder for the PPM images")->required();
  app.add_option("--width", camera.width)->check(CLI::Range(16, 8192));
  app.add_option("--height", camera.height)->check(CLI::Range(16, 8192));
  app.add_option("--distance", camera.distance, "camera distance [m]");
  app.add_option("--azimuth", camera.azimuth, "camera azimuth [deg]");
  app.add_option("--elevation", camera.elevation, "camera elevation [deg]");
  app.add_option("--lookat", lookat, "camera target, relative to the trunk when tracking [m]")->expected(3);
  app.add_option("--track", camera.track, "keep the trunk's x, y in view (1) or a fixed world point (0)");
  CLI11_PARSE(app, argc, argv);
  for (int i = 0; i < 3; ++i) camera.lookat[i] = lookat[i];
  try {
    const int count = qm::sim::render_pose_file(model_path, poses_path, out_dir, camera);
    std::fprintf(stderr, "qm_render: %d image(s) in %s\n", count, out_dir.c_str());
    return 0;
  } catch (const qm::sim::RenderError& e) {
    std::fprintf(stderr, "qm_render: %s\n", e.what());
    return e.code();
  }
}
