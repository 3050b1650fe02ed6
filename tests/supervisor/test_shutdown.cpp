// Child processes and the stop escalation SIGINT -> SIGTERM -> SIGKILL.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <fstream>
#include <thread>
#include <unistd.h>
#include <string>
#include <vector>

#include "qm_supervisor/process.hpp"

using namespace qm::supervisor;
using Clock = std::chrono::steady_clock;

namespace {

struct Output {
  std::vector<std::string> out, err;
  std::function<void(bool, const std::string&)> sink() {
    return [this](bool is_err, const std::string& l) { (is_err ? err : out).push_back(l); };
  }
};

std::unique_ptr<Child> spawn_sh(const std::string& script, std::vector<std::pair<std::string, std::string>> env = {}) {
  SpawnOptions o;
  o.name = "t";
  o.path = "/bin/sh";
  o.args = {"-c", script};
  o.env = std::move(env);
  return Child::spawn(o);
}

// Reads the child's output until a stdout line equals `line` (bounded wait).
bool wait_for_line(Child& c, Output& o, const std::string& line, int timeout_ms = 20000) {
  auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  auto sink = o.sink();
  while (Clock::now() < deadline) {
    for (const auto& l : o.out)
      if (l == line) return true;
    if (c.out_fd() < 0) return false;
    c.read_output(c.out_fd(), sink);
    c.read_output(c.err_fd(), sink);
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

bool wait_reaped(Child& c, int timeout_ms = 20000) {
  auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  while (Clock::now() < deadline) {
    if (c.poll_exit()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

const StopTimeouts kShort{300, 300, 2000};
// Generous allowance for a loaded machine on top of the configured waits: this checks that the
// waits are bounded, not how fast anything is.
constexpr double kSlackS = 10.0;

double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

}  // namespace

TEST(LineBuffer, KeepsLinesWhole) {
  LineBuffer lb(8);
  std::vector<std::string> lines;
  auto sink = [&](const std::string& l) { lines.push_back(l); };
  lb.feed("ab", 2, sink);
  EXPECT_TRUE(lines.empty());
  lb.feed("c\nde", 4, sink);
  lb.feed("f\n\n", 3, sink);
  lb.feed("0123456789", 10, sink);  // longer than the maximum: cut
  lb.finish(sink);
  ASSERT_EQ(lines.size(), 5u);
  EXPECT_EQ(lines[0], "abc");
  EXPECT_EQ(lines[1], "def");
  EXPECT_EQ(lines[2], "");
  EXPECT_EQ(lines[3], "01234567");
  EXPECT_EQ(lines[4], "89");
}

TEST(ExitStatusText, Describe) {
  ExitStatus e;
  e.exited = true;
  e.code = 3;
  EXPECT_EQ(e.describe(), "exited with code 3");
  ExitStatus s;
  s.signaled = true;
  s.signal = 9;
  EXPECT_EQ(s.describe(), "was killed by signal 9 (SIGKILL)");
}

TEST(Child, ExitCodeEnvAndStdin) {
  Output o;
  // stdin is /dev/null: cat ends at once.
  auto c = spawn_sh("echo \"v=$QM_TEST_VAR\"; cat; echo err >&2; exit 3", {{"QM_TEST_VAR", "42"}});
  ASSERT_TRUE(wait_for_line(*c, o, "v=42"));
  ASSERT_TRUE(wait_reaped(*c));
  c->close_output(o.sink());
  EXPECT_TRUE(c->status().exited);
  EXPECT_EQ(c->status().code, 3);
}

TEST(Child, OwnProcessGroup) {
  Output o;
  auto c = spawn_sh("echo ready; exec sleep 30");
  ASSERT_TRUE(wait_for_line(*c, o, "ready"));
  EXPECT_EQ(getpgid(c->pid()), c->pid());
  EXPECT_NE(getpgid(c->pid()), getpgrp());
  ASSERT_TRUE(stop_all({c.get()}, kShort));
}

TEST(Child, ExecFailureIsExit127) {
  SpawnOptions o;
  o.name = "missing";
  o.path = "/nonexistent/program";
  auto c = Child::spawn(o);
  ASSERT_TRUE(wait_reaped(*c));
  EXPECT_TRUE(c->status().exited);
  EXPECT_EQ(c->status().code, 127);
}

TEST(StopAll, SigintIsEnough) {
  Output o;
  auto c = spawn_sh("echo ready; exec sleep 30");
  ASSERT_TRUE(wait_for_line(*c, o, "ready"));
  ASSERT_TRUE(stop_all({c.get()}, kShort));
  EXPECT_TRUE(c->reaped());
  EXPECT_EQ(c->last_stop_signal(), SIGINT);
  EXPECT_TRUE(c->status().signaled);
  EXPECT_EQ(c->status().signal, SIGINT);
}

TEST(StopAll, IgnoresSigintGetsSigterm) {
  Output o;
  auto c = spawn_sh("trap '' INT; echo ready; exec sleep 30");
  ASSERT_TRUE(wait_for_line(*c, o, "ready"));
  auto t0 = Clock::now();
  ASSERT_TRUE(stop_all({c.get()}, kShort));
  double s = seconds_since(t0);
  EXPECT_EQ(c->last_stop_signal(), SIGTERM);
  EXPECT_TRUE(c->status().signaled);
  EXPECT_EQ(c->status().signal, SIGTERM);
  EXPECT_GE(s, kShort.sigint_wait_ms / 1000.0 * 0.9);  // it did wait for SIGINT to work first
  EXPECT_LT(s, (kShort.sigint_wait_ms + kShort.sigterm_wait_ms) / 1000.0 + kSlackS);
}

TEST(StopAll, IgnoresBothGetsSigkill) {
  Output o;
  auto c = spawn_sh("trap '' INT TERM; echo ready; exec sleep 30");
  ASSERT_TRUE(wait_for_line(*c, o, "ready"));
  auto t0 = Clock::now();
  ASSERT_TRUE(stop_all({c.get()}, kShort));
  double s = seconds_since(t0);
  EXPECT_EQ(c->last_stop_signal(), SIGKILL);
  EXPECT_TRUE(c->status().signaled);
  EXPECT_EQ(c->status().signal, SIGKILL);
  EXPECT_LT(s, (kShort.sigint_wait_ms + kShort.sigterm_wait_ms + kShort.sigkill_wait_ms) / 1000.0 + kSlackS);
}

TEST(StopAll, MixedChildrenEachGetWhatTheyNeed) {
  Output o1, o2, o3;
  auto a = spawn_sh("echo ready; exec sleep 30");
  auto b = spawn_sh("trap '' INT; echo ready; exec sleep 30");
  auto c = spawn_sh("trap '' INT TERM; echo ready; exec sleep 30");
  ASSERT_TRUE(wait_for_line(*a, o1, "ready"));
  ASSERT_TRUE(wait_for_line(*b, o2, "ready"));
  ASSERT_TRUE(wait_for_line(*c, o3, "ready"));
  int pumps = 0;
  ASSERT_TRUE(stop_all({a.get(), b.get(), c.get()}, kShort, [&](int ms) {
    ++pumps;
    std::this_thread::sleep_for(std::chrono::milliseconds(ms));
  }));
  EXPECT_GT(pumps, 0);
  EXPECT_EQ(a->last_stop_signal(), SIGINT);
  EXPECT_EQ(b->last_stop_signal(), SIGTERM);
  EXPECT_EQ(c->last_stop_signal(), SIGKILL);
  for (Child* ch : {a.get(), b.get(), c.get()}) EXPECT_FALSE(ch->alive());
}

TEST(StopAll, GrandchildrenInTheGroupAreStoppedToo) {
  Output o;
  // The shell ignores SIGINT and SIGTERM; its background child is a separate process in the
  // same group that must be gone too.
  auto c = spawn_sh("trap '' INT TERM; sleep 30 & echo \"child=$!\"; echo ready; wait");
  ASSERT_TRUE(wait_for_line(*c, o, "ready"));
  pid_t grandchild = 0;
  for (const auto& l : o.out)
    if (l.rfind("child=", 0) == 0) grandchild = std::stoi(l.substr(6));
  ASSERT_GT(grandchild, 0);
  ASSERT_EQ(getpgid(grandchild), c->pid());
  ASSERT_TRUE(stop_all({c.get()}, kShort));
  EXPECT_FALSE(c->alive());
  // Reparented and reaped by init, or at worst a zombie: never still running.
  auto deadline = Clock::now() + std::chrono::seconds(10);
  bool gone = false;
  while (Clock::now() < deadline && !gone) {
    gone = kill(grandchild, 0) != 0 || getpgid(grandchild) != c->pid();
    std::ifstream stat("/proc/" + std::to_string(grandchild) + "/stat");
    std::string pid, comm, state;
    if (stat >> pid >> comm >> state && state == "Z") gone = true;
    if (!gone) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_TRUE(gone);
}

TEST(StopAll, AlreadyExitedChildIsJustReaped) {
  auto c = spawn_sh("exit 0");
  ASSERT_TRUE(wait_reaped(*c));
  auto t0 = Clock::now();
  EXPECT_TRUE(stop_all({c.get()}, kShort));
  EXPECT_EQ(c->last_stop_signal(), 0);
  EXPECT_LT(seconds_since(t0), kSlackS);
}
