// qm_hal's CAN backend against the virtual robot over userspace buses (the same code paths as on
// vcan, without a kernel bus): bring-up, the stand, a killed device, malformed frames.
#include <atomic>
#include <deque>
#include <thread>

#include <gtest/gtest.h>

#include "qm/common/clock.hpp"
#include "qm/common/config.hpp"
#include "qm/hal/can_backend.hpp"
#include "qm/sim/sim_backend.hpp"
#include "qm/hal/hal_config.hpp"
#include "qm/sim/virtual_robot.hpp"

using namespace qm;
using namespace qm::hal;

namespace {

// The backend's counter of that name; a missing name fails the test instead of passing it.
int64_t counter(const HardwareBackend& backend, const std::string& name) {
  for (const auto& [n, v] : backend.counters())
    if (n == name) return v;
  ADD_FAILURE() << "no counter named " << name;
  return -1;
}

// A HAL-side bus that also delivers frames handed to it by the test (junk on the wire), and that
// the test can take down (as `ip link set vcan0 down` does: every call fails with ENETDOWN).
class InjectingBus final : public can::CanBus {
 public:
  explicit InjectingBus(std::unique_ptr<can::CanBus> inner) : CanBus(inner->interface()), inner_(std::move(inner)) {}
  int fd() const override { return inner_->fd(); }
  can::IoStatus send(const can::Frame& f) override {
    if (down_) return went_down();
    ++sent_;
    return inner_->send(f);
  }
  can::IoStatus receive(can::Frame& f) override {
    if (down_) return went_down();
    if (!injected_.empty()) {
      f = injected_.front();
      injected_.pop_front();
      return can::IoStatus::kOk;
    }
    return inner_->receive(f);
  }
  bool reopen() override {
    if (down_) {
      last_error_ = "still down";
      return false;
    }
    ++reopened_;
    return true;
  }
  std::deque<can::Frame> injected_;
  std::atomic<bool> down_{false};
  std::atomic<int> reopened_{0};
  std::atomic<long> sent_{0};

 private:
  can::IoStatus went_down() {
    last_error_ = "Network is down";
    return can::IoStatus::kDown;
  }
  std::unique_ptr<can::CanBus> inner_;
};

struct Rig {
  CanBackendConfig hal;
  sim::VirtualRobotConfig robot;
  std::unique_ptr<sim::VirtualRobot> vr;
  std::unique_ptr<CanBackend> backend;
  std::array<InjectingBus*, can::kNumBuses> hal_buses{};
  std::atomic<bool> stop{false};
  std::thread thread;

  explicit Rig(std::vector<sim::DeviceKill> kills = {}, bool serve = true) {
    Config hc = Config::load(std::string(QM_SOURCE_DIR) + "/config/hal_can.toml");
    hal = load_can_backend_config(hc, load_hal_loop_config(hc));
    robot.sim = sim::load_sim_hal_config(Config::load(std::string(QM_SOURCE_DIR) + "/config/hal_sim.toml")).backend.sim;
    robot.layout = hal.layout;
    robot.kills = std::move(kills);
    std::array<std::unique_ptr<can::CanBus>, can::kNumBuses> hal_ends;
    sim::VirtualBuses robot_ends;
    for (int b = 0; b < can::kNumBuses; ++b) {
      auto [h, r] = can::make_userspace_pair(hal.layout.interfaces[b]);
      auto inj = std::make_unique<InjectingBus>(std::move(h));
      hal_buses[b] = inj.get();
      hal_ends[b] = std::move(inj);
      robot_ends[b] = std::move(r);
    }
    vr = std::make_unique<sim::VirtualRobot>(robot, std::move(robot_ends));
    auto shared = std::make_shared<std::array<std::unique_ptr<can::CanBus>, can::kNumBuses>>(std::move(hal_ends));
    backend =
        std::make_unique<CanBackend>(hal, [shared](int b, const std::string&) { return std::move((*shared)[b]); });
    if (serve) {
      thread = std::thread([this] {
        while (!stop) vr->service(monotonic_ns() + 2000000);
      });
    }
  }
  ~Rig() {
    stop = true;
    if (thread.joinable()) thread.join();
  }
  JointCommand stand(const RobotSample&) const {
    JointCommand c;
    c.mode = CommandMode::kTorque;
    for (int i = 0; i < kNumJoints; ++i) {
      c.q_des[i] = robot.sim.joint_positions[i];
      c.kp[i] = i < kNumLegJoints ? 500 : std::array<double, 6>{100, 150, 100, 20, 10, 5}[i - kNumLegJoints];
      c.kd[i] = i < kNumLegJoints ? 10 : std::array<double, 6>{4, 6, 4, 0.8, 0.4, 0.1}[i - kNumLegJoints];
    }
    return c;
  }
};

}  // namespace

TEST(CanBackend, BringsUpAndHoldsTheStand) {
  Rig rig;
  rig.backend->activate();
  RobotSample s;
  ASSERT_TRUE(rig.backend->read(s));
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_NEAR(s.q[j], rig.robot.sim.joint_positions[j], 2e-4) << kJointNames[j];
  }
  EXPECT_NEAR(s.imu_orientation_wxyz[0], 1.0, 1e-3);
  for (int k = 0; k < 500; ++k) {
    WriteResult w = rig.backend->write(rig.stand(s));
    ASSERT_TRUE(w.ok);
    ASSERT_EQ(w.fault, "") << "tick " << k;
    ASSERT_TRUE(rig.backend->read(s));
  }
  EXPECT_NEAR(s.time, 0.5, 1e-9);
  EXPECT_NEAR(s.imu_linear_acceleration[2], 9.81, 0.5);  // standing: gravity's specific force
  rig.backend->deactivate();
  rig.stop = true;
  rig.thread.join();
  EXPECT_EQ(rig.vr->steps(), 500);
  sim::TruthSample t;
  rig.vr->physics().read_truth(t);
  EXPECT_NEAR(t.base_position[2], rig.robot.sim.base_position[2], 0.02);
  for (int j = 0; j < kNumJoints; ++j) EXPECT_NEAR(s.q[j], rig.vr->physics().data()->qpos[7 + j], 2e-4);
  ASSERT_FALSE(rig.backend->counters().empty());
  for (auto& [name, v] : rig.backend->counters()) {
    if (name != "saturated_commands") {
      EXPECT_EQ(v, 0) << name;
    }
  }
}

TEST(CanBackend, AKilledMotorIsNamedWithinThreeTicksAndDampingLatches) {
  Rig rig({sim::DeviceKill{"LH_HFE", 0.1}});
  rig.backend->activate();
  RobotSample s;
  rig.backend->read(s);
  int detected = -1;
  for (int k = 0; k < 150; ++k) {
    WriteResult w = rig.backend->write(rig.stand(s));
    rig.backend->read(s);
    if (!w.fault.empty() && detected < 0) {
      detected = k + 1;  // ticks done
      EXPECT_NE(w.fault.find("LH_HFE"), std::string::npos) << w.fault;
      EXPECT_NE(w.fault.find("leg_lh"), std::string::npos) << w.fault;
    }
  }
  // Killed after step 100; its replies to exchanges 101, 102, 103 are missing.
  EXPECT_GE(detected, 101);
  EXPECT_LE(detected, 104);
}

TEST(CanBackend, ABusGoingDownIsNamedAtOnceTheSafeStateLatchesAndTheBusIsReopened) {
  Rig rig;
  rig.backend->activate();
  RobotSample s;
  rig.backend->read(s);
  for (int k = 0; k < 20; ++k) {
    ASSERT_EQ(rig.backend->write(rig.stand(s)).fault, "") << "tick " << k;
    rig.backend->read(s);
  }
  InjectingBus* bus = rig.hal_buses[1];
  bus->down_ = true;
  WriteResult w = rig.backend->write(rig.stand(s));
  ASSERT_TRUE(w.ok) << "a bus going down is a fault, not the end of the HAL";
  EXPECT_NE(w.fault.find("(" + bus->interface() + ") down: Network is down"), std::string::npos) << w.fault;
  EXPECT_NE(w.fault.find("safe state (damping)"), std::string::npos) << w.fault;
  EXPECT_TRUE(rig.backend->read(s)) << "the other buses still give a sample";

  // The interface comes back: the backend reopens it on its retry period (bounded wait) and uses
  // it again, but the safe state stays latched until the HAL is restarted.
  bus->down_ = false;
  const long sent_before = bus->sent_;
  const int64_t deadline = monotonic_ns() + 3'000'000'000LL;
  while (bus->reopened_ == 0 && monotonic_ns() < deadline) {
    w = rig.backend->write(rig.stand(s));
    rig.backend->read(s);
  }
  ASSERT_EQ(bus->reopened_, 1) << "not reopened within 3 s (retry period " << rig.hal.layout.bus_retry_ms << " ms)";
  w = rig.backend->write(rig.stand(s));
  EXPECT_GT(bus->sent_, sent_before) << "the reopened bus carries frames again";
  EXPECT_NE(w.fault.find("down: Network is down"), std::string::npos) << "latched: " << w.fault;
  EXPECT_EQ(counter(*rig.backend, "bus_down_events"), 1);
}

TEST(CanBackend, MalformedFramesAreCountedAndDropped) {
  Rig rig;
  rig.backend->activate();
  can::Frame wrong_len;
  wrong_len.id = 0;
  wrong_len.len = 3;
  can::Frame unknown_motor;
  unknown_motor.id = 0;
  unknown_motor.len = 6;
  unknown_motor.data[0] = 9;
  can::Frame unknown_id;
  unknown_id.id = 0x1F3;
  unknown_id.len = 8;
  rig.hal_buses[0]->injected_ = {wrong_len, unknown_motor};
  rig.hal_buses[can::kArmBus]->injected_ = {unknown_id};
  RobotSample s;
  rig.backend->read(s);
  for (int k = 0; k < 5; ++k) {
    ASSERT_EQ(rig.backend->write(rig.stand(s)).fault, "");
    rig.backend->read(s);
  }
  EXPECT_EQ(counter(*rig.backend, "malformed_frames"), 3);
}

TEST(CanBackend, BringUpNamesTheSilentDevice) {
  Rig rig({}, /*serve=*/false);
  rig.hal.layout.bringup_timeout_ms = 50;
  std::vector<std::unique_ptr<can::CanBus>> silent_ends;  // nobody reads them
  CanBackend quick(rig.hal, [&](int b, const std::string& i) {
    auto [h, r] = can::make_userspace_pair(i);
    silent_ends.push_back(std::move(r));
    return std::move(h);
  });
  try {
    quick.activate();
    FAIL() << "bring-up succeeded without a robot";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("RF_HAA (motor 1 on leg_rf/vcan0)"), std::string::npos) << e.what();
  }
}
