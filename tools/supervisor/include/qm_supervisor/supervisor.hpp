// `qm run`: starts the logger and the processes of a launch file, watches exits and heartbeats,
// stops everything cleanly, prints a summary. See config/launch/README.md.
#pragma once

#include "qm/common/lcm_url.hpp"
#include <string>

#include "qm_supervisor/launch.hpp"
#include "qm_supervisor/process.hpp"

namespace qm::supervisor {

struct RunOptions {
  double duration_s = 0;         // > 0: stop cleanly after this much wall-clock time
  std::string log_path;          // "" -> logs/<stem>-<YYYYmmdd-HHMMSS>.lcmlog
  std::string lcm_url;           // "" -> launch file's, else $LCM_DEFAULT_URL, else kDefaultLcmUrl
  std::string telemetry_url;     // "" -> derived from lcm_url if [run] telemetry_bus, else none
  int heartbeat_timeout_ms = 0;  // > 0 overrides the launch file
  bool quiet = false;            // no child stdout, no progress lines (stderr, failures, summary stay)
  int recv_buf_bytes = 8 << 20;  // requested kernel receive buffer of the logger
  StopTimeouts stop;
  std::vector<std::string> exec_search_dirs;  // before $PATH; "" entries ignored
};

// kExitDegraded: the run ended on schedule, but a process was still DEGRADED when it began to
// stop (a latched safe state: the HAL damping, the WBC's damping request, a fall).
enum ExitCode { kExitOk = 0, kExitFailed = 1, kExitConfig = 2, kExitDegraded = 3 };

// The telemetry bus of a control bus: the same udpm group, port + kTelemetryPortOffset (a
// different port, not a different group: Linux hands a socket bound to a port the packets of
// every group joined on that port). "" for a URL that is not udpm.
constexpr int kTelemetryPortOffset = 1000;
std::string telemetry_url_for(const std::string& control_url);

// The default log path for a launch file at the current local time.
std::string default_log_path(const std::string& launch_path);

// Runs the launch file to its end. Returns an ExitCode.
int run(const LaunchConfig& cfg, const RunOptions& opts);

}  // namespace qm::supervisor
