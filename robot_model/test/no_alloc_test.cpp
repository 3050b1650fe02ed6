// RobotModel::update and update_kinematics must not allocate (they run in 1 kHz loops).
// This binary replaces glibc's malloc family with counting wrappers around the __libc_*
// implementations (glibc supports replacing malloc this way) and counts calls while armed.
#include <cstddef>
#include <cstdlib>
#include <random>

#include <gtest/gtest.h>

#include "qm/robot_model/robot_model.hpp"

extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);
void __libc_free(void*);
}

namespace {
bool g_armed = false;
long g_allocations = 0;
inline void count() {
  if (g_armed) ++g_allocations;
}
}  // namespace

extern "C" {
void* malloc(size_t n) {
  count();
  return __libc_malloc(n);
}
void* calloc(size_t a, size_t b) {
  count();
  return __libc_calloc(a, b);
}
void* realloc(void* p, size_t n) {
  count();
  return __libc_realloc(p, n);
}
void free(void* p) { __libc_free(p); }
void* memalign(size_t a, size_t n) {
  count();
  return __libc_memalign(a, n);
}
void* aligned_alloc(size_t a, size_t n) {
  count();
  return __libc_memalign(a, n);
}
int posix_memalign(void** out, size_t a, size_t n) {
  count();
  void* p = __libc_memalign(a, n);
  if (!p) return 12;  // ENOMEM
  *out = p;
  return 0;
}
}

namespace {

TEST(RobotModelAllocation, CountingWorks) {
  g_allocations = 0;
  g_armed = true;
  void* volatile p = std::malloc(100);
  g_armed = false;
  std::free(p);
  EXPECT_EQ(g_allocations, 1);
}

TEST(RobotModelAllocation, UpdateDoesNotAllocate) {
  qm::model::RobotModel model(std::string(QM_SOURCE_DIR) + "/robots/scene.xml");
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  qm::model::GeneralizedState s;
  for (int k = 0; k < 100; ++k) {
    s.base_position = Eigen::Vector3d(u(rng), u(rng), 0.4);
    s.base_orientation = Eigen::Quaterniond(1, u(rng), u(rng), u(rng)).normalized();
    s.base_angular_velocity = Eigen::Vector3d(u(rng), u(rng), u(rng));
    for (int i = 0; i < qm::kNumJoints; ++i) s.qd[i] = u(rng);
    g_allocations = 0;
    g_armed = true;
    model.update(s);
    model.update_kinematics(s);
    g_armed = false;
    ASSERT_EQ(g_allocations, 0) << "iteration " << k;
  }
}

}  // namespace
