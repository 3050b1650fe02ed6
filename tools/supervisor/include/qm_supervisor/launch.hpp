// Launch files for `qm run`: parsing, validation and ${VAR} substitution (see config/launch/README.md).
#pragma once

#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace qm::supervisor {

enum class OnExit { Fail, Finish };

struct ProcessSpec {
  std::string name;               // launch name; heartbeats are matched by heartbeat_t.process
  std::string exec;               // after substitution, not yet resolved to a path
  std::vector<std::string> args;  // after substitution
  bool heartbeat = true;
  OnExit on_exit = OnExit::Fail;
};

struct LaunchConfig {
  std::string path;  // the file it came from (for messages)
  std::string description;
  std::optional<std::string> lcm_url;
  // A second bus for what only logs and tools read (QM_TELEMETRY_URL of the children, logged
  // too): the control URL with its port + kTelemetryPortOffset.
  bool telemetry_bus = false;
  int heartbeat_timeout_ms = 1000;
  int startup_timeout_ms = 10000;
  bool ordered_start = false;  // start each process after the previous one's first heartbeat
  std::vector<ProcessSpec> processes;
};

// Any problem with a launch file; what() names the file, the process and the key.
struct LaunchError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

using Vars = std::map<std::string, std::string>;

// QM_SOURCE_DIR and QM_BUILD_DIR (compiled-in defaults, overridden by env vars of the same name)
// and LAUNCH_DIR (absolute directory of launch_path).
Vars default_vars(const std::string& launch_path);

// Replaces every ${NAME} by vars[NAME]. Throws std::invalid_argument for an unknown name or an
// unterminated "${". A '$' not followed by '{' is kept as is.
std::string substitute(const std::string& text, const Vars& vars);

// Parses TOML text; source_name is used in error messages. Throws LaunchError.
LaunchConfig parse_launch(const std::string& toml_text, const std::string& source_name, const Vars& vars);
// Reads and parses a file with default_vars(path). Throws LaunchError.
LaunchConfig load_launch_file(const std::string& path);
LaunchConfig load_launch_file(const std::string& path, const Vars& vars);

// Resolves exec to an executable path: one containing '/' is taken as is; otherwise each of
// search_dirs in order, then $PATH. Returns "" when nothing executable is found.
std::string resolve_executable(const std::string& exec, const std::vector<std::string>& search_dirs);

}  // namespace qm::supervisor
