// qm_supervisor: `qm run <launch.toml>`. All logic is in qm_supervisor_lib.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <climits>
#include <cstdio>
#include <string>

#include "qm_supervisor/launch.hpp"
#include "qm_supervisor/supervisor.hpp"

namespace sup = qm::supervisor;

static std::string self_dir() {
  char buf[PATH_MAX];
  ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) return "";
  std::string p(buf, static_cast<size_t>(n));
  return p.substr(0, p.find_last_of('/'));
}

int main(int argc, char** argv) {
  CLI::App app{
      "qm run: start the processes of a launch file under supervision.\n"
      "Starts an LCM logger (all channels) first, then the processes in file order; forwards\n"
      "their output as '[name] line'; stops everything (SIGINT, then SIGTERM, then SIGKILL)\n"
      "when a process fails (exits, is killed, misses heartbeats, reports FAULT), on Ctrl-C,\n"
      "after --duration, or when an on_exit=\"finish\" process exits 0.\n"
      "Exit code: 0 clean end, 1 a process failed, 2 bad launch file or arguments, 3 the run ended\n"
      "on schedule but a process was still DEGRADED (a HAL in damping, a fall, a WBC that asked for damping).\n"
      "Launch file format: config/launch/README.md",
      "qm_supervisor"};
  std::string launch;
  double duration = 0;
  std::string log_path, lcm_url, telemetry_url;
  int hb_timeout = 0;
  bool quiet = false;
  app.add_option("launch", launch, "launch file (TOML)")->required();
  app.add_option("--duration", duration, "stop cleanly after SECONDS of wall-clock time (exit 0)")
      ->check(CLI::PositiveNumber);
  app.add_option("--log", log_path, "LCM log file (default: logs/<launch-stem>-<YYYYmmdd-HHMMSS>.lcmlog)");
  app.add_option("--lcm-url", lcm_url,
                 "LCM URL for the logger and the children (LCM_DEFAULT_URL); overrides [run] lcm_url");
  app.add_option("--telemetry-url", telemetry_url,
                 "second LCM URL for telemetry (QM_TELEMETRY_URL of the children; logged too); overrides "
                 "[run] telemetry_bus's port + 1000");
  app.add_option("--heartbeat-timeout-ms", hb_timeout, "override [run] heartbeat_timeout_ms")
      ->check(CLI::PositiveNumber);
  app.add_flag("-q,--quiet", quiet, "do not forward the processes' stdout nor print progress lines");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    int rc = app.exit(e);
    return rc == 0 ? 0 : sup::kExitConfig;
  }

  sup::LaunchConfig cfg;
  sup::Vars vars = sup::default_vars(launch);
  try {
    cfg = sup::load_launch_file(launch, vars);
  } catch (const sup::LaunchError& e) {
    std::fprintf(stderr, "qm run: error: %s\n", e.what());
    return sup::kExitConfig;
  }
  sup::RunOptions opts;
  opts.duration_s = duration;
  opts.log_path = log_path;
  opts.lcm_url = lcm_url;
  opts.telemetry_url = telemetry_url;
  opts.heartbeat_timeout_ms = hb_timeout;
  opts.quiet = quiet;
  opts.exec_search_dirs = {vars["QM_BUILD_DIR"] + "/bin", self_dir()};
  return sup::run(cfg, opts);
}
