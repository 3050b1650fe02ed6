// Launch-file parsing, validation and ${VAR} substitution.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <string>

#include "qm_supervisor/launch.hpp"
#include "qm_supervisor/supervisor.hpp"

using namespace qm::supervisor;

namespace {

const Vars kVars = {{"QM_SOURCE_DIR", "/src"}, {"QM_BUILD_DIR", "/bld"}, {"LAUNCH_DIR", "/src/config/launch"}};

LaunchConfig parse(const std::string& text) {
  return parse_launch(text, "test.toml", kVars);
}

// Parses text that must be rejected; returns the error message.
std::string error_of(const std::string& text) {
  try {
    parse(text);
  } catch (const LaunchError& e) {
    return e.what();
  }
  ADD_FAILURE() << "accepted a bad launch file:\n" << text;
  return "";
}

std::string temp_dir() {
  char tmpl[] = "/tmp/qm_launch_test_XXXXXX";
  const char* d = mkdtemp(tmpl);
  EXPECT_NE(d, nullptr);
  return d ? d : "/tmp";
}

}  // namespace

TEST(LaunchParse, GoodFileAllKeys) {
  LaunchConfig c = parse(R"(
[run]
description = "sim HAL + PD stand controller, lockstep"
lcm_url = "udpm://239.255.76.67:7667?ttl=0"
heartbeat_timeout_ms = 500
startup_timeout_ms = 3000
telemetry_bus = true

[[process]]
name = "hal"
exec = "qm_hal"
args = ["--backend", "sim", "--config", "${QM_SOURCE_DIR}/config/hal_sim.toml"]
heartbeat = true
on_exit = "finish"

[[process]]
name = "logger-tool"
exec = "${QM_BUILD_DIR}/bin/tool"
args = ["${LAUNCH_DIR}/x.toml"]
heartbeat = false
)");
  EXPECT_EQ(c.path, "test.toml");
  EXPECT_EQ(c.description, "sim HAL + PD stand controller, lockstep");
  ASSERT_TRUE(c.lcm_url.has_value());
  EXPECT_EQ(*c.lcm_url, "udpm://239.255.76.67:7667?ttl=0");
  EXPECT_EQ(c.heartbeat_timeout_ms, 500);
  EXPECT_EQ(c.startup_timeout_ms, 3000);
  EXPECT_TRUE(c.telemetry_bus);
  ASSERT_EQ(c.processes.size(), 2u);
  const ProcessSpec& hal = c.processes[0];
  EXPECT_EQ(hal.name, "hal");
  EXPECT_EQ(hal.exec, "qm_hal");
  ASSERT_EQ(hal.args.size(), 4u);
  EXPECT_EQ(hal.args[3], "/src/config/hal_sim.toml");
  EXPECT_TRUE(hal.heartbeat);
  EXPECT_EQ(hal.on_exit, OnExit::Finish);
  const ProcessSpec& tool = c.processes[1];
  EXPECT_EQ(tool.exec, "/bld/bin/tool");
  EXPECT_EQ(tool.args.at(0), "/src/config/launch/x.toml");
  EXPECT_FALSE(tool.heartbeat);
  EXPECT_EQ(tool.on_exit, OnExit::Fail);
}

TEST(LaunchParse, Defaults) {
  LaunchConfig c = parse("[[process]]\nname = \"a\"\nexec = \"prog\"\n");
  EXPECT_FALSE(c.lcm_url.has_value());
  EXPECT_EQ(c.heartbeat_timeout_ms, 1000);
  EXPECT_EQ(c.startup_timeout_ms, 10000);
  EXPECT_FALSE(c.telemetry_bus);
  ASSERT_EQ(c.processes.size(), 1u);
  EXPECT_TRUE(c.processes[0].args.empty());
  EXPECT_TRUE(c.processes[0].heartbeat);
  EXPECT_EQ(c.processes[0].on_exit, OnExit::Fail);
}

TEST(TelemetryUrl, SameGroupPortPlus1000OptionsKept) {
  EXPECT_EQ(telemetry_url_for("udpm://239.255.76.67:7667?ttl=0"), "udpm://239.255.76.67:8667?ttl=0");
  EXPECT_EQ(telemetry_url_for("udpm://239.255.76.67:7911"), "udpm://239.255.76.67:8911");
  EXPECT_EQ(telemetry_url_for("memq://"), "") << "no second bus where the first is not udpm";
}

TEST(LaunchParse, UnknownKeysAreNamed) {
  std::string e = error_of("[[process]]\nname = \"hal\"\nexec = \"x\"\narg = [\"a\"]\n");
  EXPECT_NE(e.find("test.toml"), std::string::npos) << e;
  EXPECT_NE(e.find("'hal'"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key 'arg'"), std::string::npos) << e;

  e = error_of("[run]\nheartbeat_timeout = 5\n[[process]]\nname = \"a\"\nexec = \"x\"\n");
  EXPECT_NE(e.find("[run]"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key 'heartbeat_timeout'"), std::string::npos) << e;

  e = error_of("[runs]\n[[process]]\nname = \"a\"\nexec = \"x\"\n");
  EXPECT_NE(e.find("unknown key 'runs'"), std::string::npos) << e;
}

TEST(LaunchParse, MissingRequiredKeys) {
  std::string e = error_of("[[process]]\nexec = \"x\"\n");
  EXPECT_NE(e.find("[[process]] #1"), std::string::npos) << e;
  EXPECT_NE(e.find("missing required key 'name'"), std::string::npos) << e;

  e = error_of("[[process]]\nname = \"a\"\nexec = \"x\"\n[[process]]\nname = \"ctl\"\n");
  EXPECT_NE(e.find("#2 'ctl'"), std::string::npos) << e;
  EXPECT_NE(e.find("missing required key 'exec'"), std::string::npos) << e;

  e = error_of("[run]\ndescription = \"nothing\"\n");
  EXPECT_NE(e.find("no [[process]]"), std::string::npos) << e;

  e = error_of("[[process]]\nname = \"\"\nexec = \"x\"\n");
  EXPECT_NE(e.find("must not be empty"), std::string::npos) << e;
}

TEST(LaunchParse, DuplicateNames) {
  std::string e = error_of("[[process]]\nname = \"hal\"\nexec = \"x\"\n[[process]]\nname = \"hal\"\nexec = \"y\"\n");
  EXPECT_NE(e.find("duplicate process name 'hal'"), std::string::npos) << e;
  EXPECT_NE(e.find("#2"), std::string::npos) << e;
}

TEST(LaunchParse, BadTypes) {
  struct Case {
    const char* text;
    const char* expect;
  } cases[] = {
      {"[[process]]\nname = 3\nexec = \"x\"\n", "key 'name' must be a string"},
      {"[[process]]\nname = \"a\"\nexec = [\"x\"]\n", "key 'exec' must be a string"},
      {"[[process]]\nname = \"a\"\nexec = \"x\"\nargs = \"--flag\"\n", "key 'args' must be an array"},
      {"[[process]]\nname = \"a\"\nexec = \"x\"\nargs = [\"a\", 2]\n", "element 1 must be a string"},
      {"[[process]]\nname = \"a\"\nexec = \"x\"\nheartbeat = \"yes\"\n", "key 'heartbeat' must be true or false"},
      {"[[process]]\nname = \"a\"\nexec = \"x\"\non_exit = \"restart\"\n",
       "key 'on_exit' must be \"fail\" or \"finish\""},
      {"[run]\nheartbeat_timeout_ms = \"1000\"\n[[process]]\nname = \"a\"\nexec = \"x\"\n",
       "key 'heartbeat_timeout_ms' must be an integer"},
      {"[run]\nstartup_timeout_ms = -5\n[[process]]\nname = \"a\"\nexec = \"x\"\n",
       "key 'startup_timeout_ms' must be a positive"},
      {"[run]\nlcm_url = 7667\n[[process]]\nname = \"a\"\nexec = \"x\"\n", "key 'lcm_url' must be a string"},
      {"run = 1\n[[process]]\nname = \"a\"\nexec = \"x\"\n", "'run' must be a table"},
      {"[process]\nname = \"a\"\nexec = \"x\"\n", "'process' must be an array of tables"},
      {"[[process]]\nname = \"a b\"\nexec = \"x\"\n", "may only contain"},
  };
  for (const auto& c : cases) {
    std::string e = error_of(c.text);
    EXPECT_NE(e.find(c.expect), std::string::npos) << "error: " << e << "\nexpected: " << c.expect;
    EXPECT_EQ(e.rfind("test.toml", 0), 0u) << e;
  }
}

TEST(LaunchParse, SyntaxErrorHasPosition) {
  std::string e = error_of("[[process]]\nname = \"a\nexec = \"x\"\n");
  EXPECT_NE(e.find("test.toml:2:"), std::string::npos) << e;
  EXPECT_NE(e.find("TOML syntax error"), std::string::npos) << e;
}

TEST(LaunchParse, UnknownVariableIsAnError) {
  std::string e = error_of("[[process]]\nname = \"a\"\nexec = \"x\"\nargs = [\"${HOME}/x\"]\n");
  EXPECT_NE(e.find("unknown variable '${HOME}'"), std::string::npos) << e;
  EXPECT_NE(e.find("'a'"), std::string::npos) << e;
}

TEST(Substitute, Basics) {
  EXPECT_EQ(substitute("${QM_SOURCE_DIR}/a", kVars), "/src/a");
  EXPECT_EQ(substitute("${QM_BUILD_DIR}:${QM_SOURCE_DIR}", kVars), "/bld:/src");
  EXPECT_EQ(substitute("no vars", kVars), "no vars");
  EXPECT_EQ(substitute("$HOME and $ alone", kVars), "$HOME and $ alone");
  EXPECT_EQ(substitute("", kVars), "");
  EXPECT_THROW(substitute("${QM_SOURCE_DIR", kVars), std::invalid_argument);
  EXPECT_THROW(substitute("${NOPE}", kVars), std::invalid_argument);
}

TEST(Substitute, DefaultVarsFromEnvAndLaunchDir) {
  std::string dir = temp_dir();
  std::string file = dir + "/run.toml";
  std::ofstream(file) << "[[process]]\nname = \"a\"\nexec = \"${LAUNCH_DIR}/prog\"\nargs = [\"${QM_SOURCE_DIR}\"]\n";
  const char* old = std::getenv("QM_SOURCE_DIR");
  std::string saved = old ? old : "";
  setenv("QM_SOURCE_DIR", "/from/env", 1);
  Vars v = default_vars(file);
  LaunchConfig c = load_launch_file(file);
  if (old)
    setenv("QM_SOURCE_DIR", saved.c_str(), 1);
  else
    unsetenv("QM_SOURCE_DIR");
  EXPECT_EQ(v["QM_SOURCE_DIR"], "/from/env");
  EXPECT_EQ(v["LAUNCH_DIR"], dir);
  EXPECT_FALSE(v["QM_BUILD_DIR"].empty());  // compiled-in default
  EXPECT_EQ(c.processes.at(0).exec, dir + "/prog");
  EXPECT_EQ(c.processes.at(0).args.at(0), "/from/env");
  // Compiled-in default without the env var.
  unsetenv("QM_SOURCE_DIR");
  EXPECT_EQ(default_vars(file)["QM_SOURCE_DIR"], std::string(QM_SOURCE_DIR));
  if (old) setenv("QM_SOURCE_DIR", saved.c_str(), 1);
}

TEST(LaunchFile, MissingFile) {
  try {
    load_launch_file("/nonexistent/launch.toml");
    FAIL() << "no error";
  } catch (const LaunchError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/launch.toml"), std::string::npos);
  }
}

TEST(ResolveExecutable, SearchDirsThenPath) {
  std::string dir = temp_dir();
  std::string prog = dir + "/sh";  // shadows /bin/sh when dir is searched first
  std::ofstream(prog) << "#!/bin/sh\nexit 0\n";
  chmod(prog.c_str(), 0755);
  EXPECT_EQ(resolve_executable("sh", {dir}), prog);
  std::string from_path = resolve_executable("sh", {"/nonexistent"});
  EXPECT_FALSE(from_path.empty());
  EXPECT_NE(from_path, prog);
  EXPECT_EQ(resolve_executable("qm_no_such_program_xyz", {dir}), "");
  EXPECT_EQ(resolve_executable(prog, {}), prog);
  EXPECT_EQ(resolve_executable(dir + "/missing", {}), "");
  std::string noexec = dir + "/data";
  std::ofstream(noexec) << "x";
  EXPECT_EQ(resolve_executable("data", {dir}), "");
}
