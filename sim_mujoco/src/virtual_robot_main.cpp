// qm_virtual_robot: the simulated robot on the other side of the CAN buses (can/CAN_PROTOCOL.md).
// Publishes SIM_TRUTH (seq = physics steps, = the HAL's seq in lockstep) and a heartbeat, takes
// DISTURBANCE like the sim HAL does, and emulates every device on its buses.
#include <cmath>
#include <cstdio>

#include <CLI/CLI.hpp>
#include <lcm/lcm-cpp.hpp>
#include <qm/disturbance_t.hpp>
#include <qm/sim_truth_t.hpp>

#include "qm/common/channels.hpp"
#include "qm/common/clock.hpp"
#include "qm/common/process.hpp"
#include "qm/common/robot_config.hpp"
#include "qm/sim/disturbance_schedule.hpp"
#include "qm/sim/sim_messages.hpp"
#include "qm/sim/virtual_robot.hpp"
#include "qm/sim/virtual_robot_config.hpp"

namespace {

using namespace qm;
using namespace qm::sim;

class DisturbanceHandler {
 public:
  DisturbanceHandler(VirtualRobot& robot, HeartbeatPublisher& hb) : robot_(robot), hb_(hb) {
    ok_ = hb.add_counter("disturbances");
    bad_ = hb.add_counter("rejected_disturbances");
  }
  void on(const lcm::ReceiveBuffer*, const std::string&, const qm::disturbance_t* m) {
    Disturbance d = from_message(*m);
    try {
      robot_.physics().add_disturbance(d);
      hb_.increment_counter(ok_);
    } catch (const SimError& e) {
      hb_.increment_counter(bad_);
      std::fprintf(stderr, "qm_virtual_robot: rejected DISTURBANCE: %s\n", e.what());
    }
  }

 private:
  VirtualRobot& robot_;
  HeartbeatPublisher& hb_;
  int ok_, bad_;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"qm_virtual_robot: the MuJoCo robot behind CAN buses, every device emulated frame for frame"};
  std::vector<std::string> config_paths;
  std::string mode, name = "robot", disturbances;
  std::vector<std::string> kills;
  double duration = 0, friction = -1;
  app.add_option("--config", config_paths,
                 "virtual robot configuration (config/virtual_robot.toml); repeat it to overlay files, "
                 "later ones overriding earlier ones key by key")
      ->required();
  app.add_option("--mode", mode, "lockstep | realtime, overrides the config");
  app.add_option("--name", name, "process name in heartbeats");
  app.add_option("--kill", kills, "DEVICE@SECONDS: the device goes silent at that simulated time (RF_KFE@1.5, ft@2, imu@2)");
  app.add_option("--duration", duration, "stop after this much simulated time [s] (0: run until stopped)");
  app.add_option("--friction", friction, "floor sliding friction, overrides the config");
  app.add_option("--disturbances", disturbances, "scenario file whose [[disturbance]] tables are applied at their start time");
  CLI11_PARSE(app, argc, argv);
  install_stop_signals();
  try {
    VirtualRobotConfig vc = load_virtual_robot_config(Config::load_layers(config_paths));
    if (!mode.empty()) {
      if (mode != "lockstep" && mode != "realtime") {
        throw std::runtime_error("--mode: '" + mode + "' is neither 'lockstep' nor 'realtime'");
      }
      vc.lockstep = mode == "lockstep";
    }
    if (friction > 0) vc.sim.floor_friction = friction;
    if (!disturbances.empty()) vc.disturbances = load_disturbances(Config::load(disturbances));
    for (const std::string& k : kills) vc.kills.push_back(parse_device_kill(k));

    VirtualBuses buses;
    for (int b = 0; b < can::kNumBuses; ++b) {
      try {
        buses[b] = can::open_socketcan(vc.layout.interfaces[b], VirtualRobot::receive_filters(b, vc.layout), false);
      } catch (const std::exception& e) {
        throw std::runtime_error(std::string("bus ") + can::kBusNames[b] + ": " + e.what());
      }
    }
    VirtualRobot robot(vc, std::move(buses));
    auto lcm = open_lcm();
    HeartbeatPublisher hb(*lcm, name);
    DisturbanceHandler dist(robot, hb);
    lcm->subscribe(channel::kDisturbance, &DisturbanceHandler::on, &dist);
    std::vector<int> counters;
    for (auto& [n, v] : robot.counters()) counters.push_back(hb.add_counter(n));
    hb.set_state(qm::heartbeat_t::STATE_RUNNING, std::string(vc.lockstep ? "lockstep" : "realtime") + ", waiting for the host");
    qm::sim_truth_t truth_msg{};
    TruthSample truth;
    const int64_t duration_steps = duration > 0 ? std::llround(duration / 0.001) : -1;
    std::string last_event;
    while (!stop_requested()) {
      bool lcm_ready = false;
      bool stepped = robot.service(monotonic_ns() + 5000000, lcm->getFileno(), &lcm_ready);
      if (lcm_ready) {
        while (handle_lcm_until_ns(*lcm, 0)) {
        }
      }
      if (stepped) {
        robot.physics().read_truth(truth);
        to_message(truth, robot.steps(), truth_msg);
        lcm->publish(channel::kSimTruth, &truth_msg);
        hb.add_tick();
        if (robot.event() != last_event) {
          last_event = robot.event();
          hb.set_state(qm::heartbeat_t::STATE_RUNNING, last_event);
        }
      }
      auto values = robot.counters();
      for (std::size_t i = 0; i < counters.size(); ++i) hb.set_counter(counters[i], values[i].second);
      hb.maybe_publish();
      if (duration_steps >= 0 && robot.steps() >= duration_steps) break;
    }
    hb.set_state(qm::heartbeat_t::STATE_STOPPING, "stopping");
    hb.publish_now();
    std::string line;
    for (auto& [n, v] : robot.counters()) line += " " + n + " " + std::to_string(v);
    std::fprintf(stderr, "qm_virtual_robot: %lld steps;%s\n", (long long)robot.steps(), line.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "qm_virtual_robot: %s\n", e.what());
    return 2;
  }
}
