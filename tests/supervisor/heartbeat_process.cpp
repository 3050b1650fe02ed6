// qm_test_heartbeat_process: a stand-in for a qm process, used by the supervisor tests.
// Publishes qm::heartbeat_t on HEARTBEAT (name from --name) and optionally a sequenced
// qm::robot_state_t stream on a channel; can be told to crash, exit, go silent, report FAULT,
// or ignore SIGINT/SIGTERM.
#include <signal.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <lcm/lcm-cpp.hpp>
#include <qm/heartbeat_t.hpp>
#include <qm/robot_state_t.hpp>
#include <thread>

static std::atomic<int> g_signal{0};
static void on_signal(int sig) {
  g_signal = sig;
}

static int64_t wall_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

int main(int argc, char** argv) {
  CLI::App app{"Test fixture for qm_supervisor: heartbeats, traffic, and scripted failures.",
               "qm_test_heartbeat_process"};
  std::string name = "hbtest", url, channel = "TRAFFIC", fault_status = "test fault";
  double hb_hz = 20, traffic_hz = 1000;
  int64_t crash_after = -1, exit_after = -1, silent_after = -1, fault_after = -1, degraded_after = -1,
          traffic_count = 0;
  int exit_code = 0;
  bool ignore_int = false, ignore_term = false, exit_after_traffic = false;
  app.add_option("--name", name, "process name in the heartbeats");
  app.add_option("--lcm-url", url, "LCM URL (default: $LCM_DEFAULT_URL)");
  app.add_option("--heartbeat-hz", hb_hz, "heartbeat rate");
  app.add_option("--crash-after-ms", crash_after, "abort() after N ms");
  app.add_option("--exit-after-ms", exit_after, "exit with --exit-code after N ms");
  app.add_option("--exit-code", exit_code, "code for --exit-after-ms / --exit-after-traffic");
  app.add_option("--stop-heartbeat-after-ms", silent_after, "stop sending heartbeats after N ms (stay alive)");
  app.add_option("--fault-after-ms", fault_after, "send STATE_FAULT heartbeats after N ms");
  app.add_option("--degraded-after-ms", degraded_after,
                 "send STATE_DEGRADED heartbeats (with --fault-status) after N ms");
  app.add_option("--fault-status", fault_status, "status text of the FAULT heartbeats");
  app.add_option("--traffic-count", traffic_count, "publish N robot_state_t (seq 0..N-1) on --traffic-channel");
  app.add_option("--traffic-channel", channel, "channel of the traffic");
  app.add_option("--traffic-hz", traffic_hz, "traffic rate");
  app.add_flag("--exit-after-traffic", exit_after_traffic, "exit with --exit-code once all traffic is sent");
  app.add_flag("--ignore-sigint", ignore_int, "ignore SIGINT");
  app.add_flag("--ignore-sigterm", ignore_term, "ignore SIGTERM");
  CLI11_PARSE(app, argc, argv);

  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  struct sigaction ign {};
  ign.sa_handler = SIG_IGN;
  sigaction(SIGINT, ignore_int ? &ign : &sa, nullptr);
  sigaction(SIGTERM, ignore_term ? &ign : &sa, nullptr);

  lcm::LCM lc(url);
  if (!lc.good()) {
    std::fprintf(stderr, "cannot create LCM\n");
    return 1;
  }
  std::printf("running pid=%d name=%s\n", getpid(), name.c_str());
  std::fflush(stdout);

  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  auto ms_since = [&] { return std::chrono::duration_cast<std::chrono::milliseconds>(clock::now() - t0).count(); };
  const auto hb_period = std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(1.0 / hb_hz));
  const auto tr_period = std::chrono::duration_cast<clock::duration>(std::chrono::duration<double>(1.0 / traffic_hz));
  auto next_hb = t0, next_tr = t0;
  int64_t sent = 0, ticks = 0;
  qm::robot_state_t rs{};
  std::optional<clock::time_point> traffic_done;

  while (true) {
    if (int s = g_signal.load()) {
      std::printf("got signal %d, exiting\n", s);
      std::fflush(stdout);
      return 0;
    }
    int64_t ms = ms_since();
    if (crash_after >= 0 && ms >= crash_after) {
      std::fprintf(stderr, "crashing as asked\n");
      std::abort();
    }
    if (exit_after >= 0 && ms >= exit_after) {
      std::printf("exiting with code %d as asked\n", exit_code);
      std::fflush(stdout);
      return exit_code;
    }
    auto now = clock::now();
    if (now >= next_hb) {
      next_hb += hb_period;
      if (next_hb < now) next_hb = now + hb_period;
      if (silent_after < 0 || ms < silent_after) {
        qm::heartbeat_t hb{};
        hb.utime = wall_us();
        hb.process = name;
        hb.pid = getpid();
        bool fault = fault_after >= 0 && ms >= fault_after;
        bool degraded = degraded_after >= 0 && ms >= degraded_after;
        hb.state = fault      ? qm::heartbeat_t::STATE_FAULT
                   : degraded ? qm::heartbeat_t::STATE_DEGRADED
                              : qm::heartbeat_t::STATE_RUNNING;
        hb.status = fault || degraded ? fault_status : "ok";
        hb.ticks = ticks;
        hb.num_counters = 1;
        hb.counter_name = {"traffic_sent"};
        hb.counter_value = {sent};
        lc.publish("HEARTBEAT", &hb);
      }
    }
    while (sent < traffic_count && now >= next_tr) {
      rs.seq = sent;
      rs.utime = sent * 1000;
      rs.q[0] = static_cast<double>(sent);
      lc.publish(channel, &rs);
      ++sent;
      next_tr += tr_period;
      // Late by more than 10 periods (noisy machine): resume the rate instead of bursting.
      if (now - next_tr > 10 * tr_period) next_tr = now;
    }
    if (traffic_count > 0 && sent >= traffic_count && !traffic_done) traffic_done = clock::now();
    // Leave time for a last heartbeat after the traffic before exiting.
    if (exit_after_traffic && traffic_done && clock::now() - *traffic_done > std::chrono::milliseconds(100)) {
      std::printf("traffic done (%lld messages), exiting with code %d\n", static_cast<long long>(sent), exit_code);
      std::fflush(stdout);
      return exit_code;
    }
    ++ticks;
    auto wake = next_hb;
    if (sent < traffic_count && next_tr < wake) wake = next_tr;
    auto cap = clock::now() + std::chrono::milliseconds(5);
    std::this_thread::sleep_until(std::min(wake, cap));
  }
}
