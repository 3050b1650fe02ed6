// qm_disturb: publishes one DISTURBANCE (a wrench on a named body of the simulated robot).
//   qm_disturb --body base --force 50,0,0 --start 3 --duration 2
// UDP is fire-and-forget, so the message is repeated (--repeat); a disturbance with the same id
// replaces the previous one, so repeats are harmless.
#include <chrono>
#include <cstdio>
#include <thread>

#include <CLI/CLI.hpp>
#include <qm/disturbance_t.hpp>

#include "qm/common/channels.hpp"
#include "qm/common/process.hpp"

int main(int argc, char** argv) {
  CLI::App app{"qm_disturb: publish a DISTURBANCE wrench for the simulator"};
  qm::disturbance_t d{};
  std::vector<double> force{0, 0, 0}, torque{0, 0, 0};
  std::string frame = "world";
  int repeat = 5, interval_ms = 50;
  d.id = 1;
  d.duration = 1.0;
  app.add_option("--body", d.body, "MuJoCo body name (e.g. base, j2n6s300_end_effector)")->required();
  app.add_option("--site", d.site, "point of application: a site on that body (default: body origin)");
  app.add_option("--force", force, "force [N], x,y,z")->delimiter(',')->expected(3);
  app.add_option("--torque", torque, "torque [N m], x,y,z")->delimiter(',')->expected(3);
  app.add_option("--frame", frame, "frame of force and torque: world | body")->check(CLI::IsMember({"world", "body"}));
  app.add_option("--start", d.start_time, "robot time at which it starts [s]")->required();
  app.add_option("--duration", d.duration, "how long it acts [s]")->check(CLI::NonNegativeNumber);
  app.add_option("--id", d.id, "disturbance id (same id replaces)");
  app.add_option("--repeat", repeat, "times to publish")->check(CLI::PositiveNumber);
  app.add_option("--interval-ms", interval_ms, "between repeats")->check(CLI::NonNegativeNumber);
  CLI11_PARSE(app, argc, argv);
  for (int i = 0; i < 3; ++i) {
    d.force[i] = force[i];
    d.torque[i] = torque[i];
  }
  d.frame = frame == "body" ? qm::disturbance_t::FRAME_BODY : qm::disturbance_t::FRAME_WORLD;
  try {
    auto lcm = qm::open_lcm();
    for (int i = 0; i < repeat; ++i) {
      if (i > 0) std::this_thread::sleep_for(std::chrono::milliseconds(interval_ms));
      lcm->publish(qm::channel::kDisturbance, &d);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "qm_disturb: %s\n", e.what());
    return 2;
  }
  return 0;
}
