#include "qm/sim/pose_renderer.hpp"

#include <GL/osmesa.h>
#include <mujoco/mujoco.h>

#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>
#include <vector>

namespace qm::sim {
namespace {

// The model, its data and an offscreen OpenGL context, released in reverse order.
class OffscreenScene {
 public:
  OffscreenScene(const std::string& model_path, const CameraOptions& camera) : camera_(camera) {
    char err[1024] = "";
    m_ = mj_loadXML(model_path.c_str(), nullptr, err, sizeof(err));
    if (!m_) throw RenderError(2, "cannot load " + model_path + ": " + err);
    m_->vis.global.offwidth = camera.width;
    m_->vis.global.offheight = camera.height;
    m_->vis.map.force = 0.01;  // arrow length per newton [m/N]: 50 N -> 0.5 m
    d_ = mj_makeData(m_);
    gl_ = OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 8, nullptr);
    if (!gl_) throw RenderError(3, "OSMesaCreateContextExt failed");
    buffer_.resize(std::size_t(camera.width) * camera.height * 4);
    if (!OSMesaMakeCurrent(gl_, buffer_.data(), GL_UNSIGNED_BYTE, camera.width, camera.height)) {
      throw RenderError(3, "OSMesaMakeCurrent failed");
    }
    mjv_defaultScene(&scn_);
    mjv_defaultCamera(&cam_);
    mjv_defaultOption(&opt_);
    mjr_defaultContext(&con_);
    mjv_makeScene(m_, &scn_, 4000);
    mjr_makeContext(m_, &con_, mjFONTSCALE_100);
    mjr_setBuffer(mjFB_OFFSCREEN, &con_);
    if (con_.currentBuffer != mjFB_OFFSCREEN) std::fprintf(stderr, "qm_render: warning: no offscreen buffer\n");
    opt_.flags[mjVIS_PERTFORCE] = 1;  // draws every body's xfrc_applied as an arrow
  }
  ~OffscreenScene() {
    mjr_freeContext(&con_);
    mjv_freeScene(&scn_);
    if (gl_) OSMesaDestroyContext(gl_);
    if (d_) mj_deleteData(d_);
    if (m_) mj_deleteModel(m_);
  }
  OffscreenScene(const OffscreenScene&) = delete;
  OffscreenScene& operator=(const OffscreenScene&) = delete;

  // Places the pose of one line of a pose file; returns its name.
  std::string place(const std::string& line) {
    std::istringstream ls(line);
    std::string name;
    ls >> name;
    for (int i = 0; i < m_->nq; ++i) {
      if (!(ls >> d_->qpos[i]))
        throw RenderError(2, "pose '" + name + "': expected " + std::to_string(m_->nq) + " qpos values");
    }
    mju_zero(d_->qvel, m_->nv);
    mju_zero(d_->xfrc_applied, 6 * m_->nbody);
    std::string body;
    double f[3];
    if (ls >> body >> f[0] >> f[1] >> f[2]) {
      const int b = mj_name2id(m_, mjOBJ_BODY, body.c_str());
      if (b < 0) throw RenderError(2, "no body '" + body + "'");
      for (int i = 0; i < 3; ++i) d_->xfrc_applied[6 * b + i] = f[i];
    }
    mj_forward(m_, d_);
    return name;
  }

  // Draws the placed pose into `rgb` (bottom row first, as OpenGL reads it).
  void draw(std::vector<unsigned char>& rgb) {
    cam_.type = mjCAMERA_FREE;
    cam_.distance = camera_.distance;
    cam_.azimuth = camera_.azimuth;
    cam_.elevation = camera_.elevation;
    for (int i = 0; i < 3; ++i) cam_.lookat[i] = camera_.lookat[i] + (camera_.track && i < 2 ? d_->qpos[i] : 0.0);
    const mjrRect viewport = {0, 0, camera_.width, camera_.height};
    mjv_updateScene(m_, d_, &opt_, nullptr, &cam_, mjCAT_ALL, &scn_);
    mjr_render(viewport, &scn_, &con_);
    rgb.resize(std::size_t(camera_.width) * camera_.height * 3);
    mjr_readPixels(rgb.data(), nullptr, viewport, &con_);
  }

 private:
  CameraOptions camera_;
  mjModel* m_ = nullptr;
  mjData* d_ = nullptr;
  OSMesaContext gl_ = nullptr;
  std::vector<unsigned char> buffer_;
  mjvScene scn_;
  mjvCamera cam_;
  mjvOption opt_;
  mjrContext con_;
};

void write_ppm(const std::string& path, const std::vector<unsigned char>& rgb, int width, int height) {
  FILE* fp = std::fopen(path.c_str(), "wb");
  if (!fp) throw RenderError(2, "cannot write " + path);
  std::fprintf(fp, "P6\n%d %d\n255\n", width, height);
  for (int r = height - 1; r >= 0; --r)
    std::fwrite(rgb.data() + std::size_t(r) * width * 3, 1, std::size_t(width) * 3, fp);
  std::fclose(fp);
}

}  // namespace

int render_pose_file(const std::string& model_path, const std::string& poses_path, const std::string& out_dir,
                     const CameraOptions& camera) {
  OffscreenScene scene(model_path, camera);
  std::ifstream in(poses_path);
  if (!in) throw RenderError(2, "cannot read " + poses_path);
  std::vector<unsigned char> rgb;
  std::string line;
  int count = 0;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    const std::string name = scene.place(line);
    scene.draw(rgb);
    write_ppm(out_dir + "/" + name + ".ppm", rgb, camera.width, camera.height);
    ++count;
  }
  return count;
}

}  // namespace qm::sim
