// qm_render: headless (OSMesa) pictures of the robot at given configurations, e.g. replayed from
// a log's SIM_TRUTH qpos. No physics is stepped: each pose is placed with mj_forward and drawn.
//
//   qm_render --model robots/scene.xml --poses poses.txt --out-dir DIR [--width 640 --height 480]
//
// poses.txt, one pose per line:  <name> <qpos[0] .. qpos[nq-1]> [<body> <fx> <fy> <fz>]
// The optional body and force draw the applied disturbance as MuJoCo's perturbation-force arrow.
// Writes DIR/<name>.ppm (binary P6, top row first).
#include <GL/osmesa.h>
#include <mujoco/mujoco.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

int main(int argc, char** argv) {
  CLI::App app{"qm_render: headless OSMesa renders of robot poses"};
  std::string model_path, poses_path, out_dir;
  int width = 640, height = 480;
  double distance = 2.2, azimuth = 135, elevation = -20;
  std::vector<double> lookat = {0.15, 0.0, 0.45};
  bool track = true;
  app.add_option("--model", model_path, "MJCF scene (robots/scene.xml)")->required();
  app.add_option("--poses", poses_path, "text file: name qpos... [body fx fy fz] per line")->required();
  app.add_option("--out-dir", out_dir, "folder for the PPM images")->required();
  app.add_option("--width", width);
  app.add_option("--height", height);
  app.add_option("--distance", distance, "camera distance [m]");
  app.add_option("--azimuth", azimuth, "camera azimuth [deg]");
  app.add_option("--elevation", elevation, "camera elevation [deg]");
  app.add_option("--lookat", lookat, "camera target, relative to the trunk when tracking [m]")->expected(3);
  app.add_option("--track", track, "keep the trunk's x, y in view (1) or a fixed world point (0)");
  CLI11_PARSE(app, argc, argv);

  char err[1024] = "";
  mjModel* m = mj_loadXML(model_path.c_str(), nullptr, err, sizeof(err));
  if (!m) {
    std::fprintf(stderr, "qm_render: cannot load %s: %s\n", model_path.c_str(), err);
    return 2;
  }
  m->vis.global.offwidth = width;
  m->vis.global.offheight = height;
  mjData* d = mj_makeData(m);

  OSMesaContext ctx = OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 8, nullptr);
  if (!ctx) {
    std::fprintf(stderr, "qm_render: OSMesaCreateContextExt failed\n");
    return 3;
  }
  std::vector<unsigned char> osbuf(std::size_t(width) * height * 4);
  if (!OSMesaMakeCurrent(ctx, osbuf.data(), GL_UNSIGNED_BYTE, width, height)) {
    std::fprintf(stderr, "qm_render: OSMesaMakeCurrent failed\n");
    return 3;
  }
  mjvScene scn;
  mjvCamera cam;
  mjvOption opt;
  mjrContext con;
  mjv_defaultScene(&scn);
  mjv_defaultCamera(&cam);
  mjv_defaultOption(&opt);
  mjr_defaultContext(&con);
  mjv_makeScene(m, &scn, 4000);
  mjr_makeContext(m, &con, mjFONTSCALE_100);
  mjr_setBuffer(mjFB_OFFSCREEN, &con);
  if (con.currentBuffer != mjFB_OFFSCREEN) std::fprintf(stderr, "qm_render: warning: no offscreen buffer\n");
  opt.flags[mjVIS_PERTFORCE] = 1;
  m->vis.map.force = 0.01;  // arrow length per newton [m/N]: 50 N -> 0.5 m

  std::ifstream in(poses_path);
  if (!in) {
    std::fprintf(stderr, "qm_render: cannot read %s\n", poses_path.c_str());
    return 2;
  }
  std::vector<unsigned char> rgb(std::size_t(width) * height * 3);
  std::string line;
  int count = 0;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    std::string name;
    ls >> name;
    for (int i = 0; i < m->nq; ++i) {
      if (!(ls >> d->qpos[i])) {
        std::fprintf(stderr, "qm_render: pose '%s': expected %d qpos values\n", name.c_str(), m->nq);
        return 2;
      }
    }
    mju_zero(d->qvel, m->nv);
    mju_zero(d->xfrc_applied, 6 * m->nbody);
    std::string body;
    double f[3];
    if (ls >> body >> f[0] >> f[1] >> f[2]) {
      int b = mj_name2id(m, mjOBJ_BODY, body.c_str());
      if (b < 0) {
        std::fprintf(stderr, "qm_render: no body '%s'\n", body.c_str());
        return 2;
      }
      for (int i = 0; i < 3; ++i) d->xfrc_applied[6 * b + i] = f[i];
    }
    mj_forward(m, d);
    cam.type = mjCAMERA_FREE;
    cam.distance = distance;
    cam.azimuth = azimuth;
    cam.elevation = elevation;
    for (int i = 0; i < 3; ++i) cam.lookat[i] = lookat[i] + (track && i < 2 ? d->qpos[i] : 0.0);
    // mjVIS_PERTFORCE draws every body's xfrc_applied as an arrow.
    mjrRect viewport = {0, 0, width, height};
    mjv_updateScene(m, d, &opt, nullptr, &cam, mjCAT_ALL, &scn);
    mjr_render(viewport, &scn, &con);
    mjr_readPixels(rgb.data(), nullptr, viewport, &con);
    std::string path = out_dir + "/" + name + ".ppm";
    FILE* fp = std::fopen(path.c_str(), "wb");
    if (!fp) {
      std::fprintf(stderr, "qm_render: cannot write %s\n", path.c_str());
      return 2;
    }
    std::fprintf(fp, "P6\n%d %d\n255\n", width, height);
    for (int r = height - 1; r >= 0; --r) std::fwrite(rgb.data() + std::size_t(r) * width * 3, 1, std::size_t(width) * 3, fp);
    std::fclose(fp);
    ++count;
  }
  mjr_freeContext(&con);
  mjv_freeScene(&scn);
  OSMesaDestroyContext(ctx);
  mj_deleteData(d);
  mj_deleteModel(m);
  std::fprintf(stderr, "qm_render: %d image(s) in %s\n", count, out_dir.c_str());
  return 0;
}
