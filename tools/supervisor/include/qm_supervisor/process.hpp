// Child processes of the supervisor: spawning (own process group, stdin from /dev/null, stdout and
// stderr through pipes), line-whole output forwarding, reaping, and the stop escalation
// SIGINT -> SIGTERM -> SIGKILL with bounded waits.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace qm::supervisor {

struct ExitStatus {
  bool exited = false;  // normal exit: code is valid
  int code = 0;
  bool signaled = false;  // killed by a signal: signal is valid
  int signal = 0;
  static ExitStatus from_wait_status(int status);
  // "exited with code 3", "was killed by signal 9 (SIGKILL)"
  std::string describe() const;
};

std::string signal_name(int sig);  // "SIGKILL"

// Splits a byte stream into whole lines. Lines longer than max_line are cut into pieces.
class LineBuffer {
 public:
  explicit LineBuffer(size_t max_line = 64 * 1024) : max_line_(max_line) {}
  template <class F>
  void feed(const char* data, size_t n, F&& on_line) {
    for (size_t i = 0; i < n; ++i) {
      char ch = data[i];
      if (ch == '\n') {
        on_line(buf_);
        buf_.clear();
      } else {
        buf_.push_back(ch);
        if (buf_.size() >= max_line_) {
          on_line(buf_);
          buf_.clear();
        }
      }
    }
  }
  template <class F>
  void finish(F&& on_line) {
    if (!buf_.empty()) on_line(buf_);
    buf_.clear();
  }

 private:
  size_t max_line_;
  std::string buf_;
};

struct SpawnOptions {
  std::string name;                                      // for messages and output prefixes
  std::string path;                                      // resolved executable
  std::vector<std::string> args;                         // argv[1..]
  std::vector<std::pair<std::string, std::string>> env;  // set in the child, on top of ours
};

class Child {
 public:
  // fork/exec. The child gets its own process group (pgid == pid), stdin /dev/null, stdout and
  // stderr to pipes, and SIGKILL if the supervisor dies without stopping it. Throws
  // std::system_error when fork or pipe creation fails; an exec failure shows up as exit code 127.
  static std::unique_ptr<Child> spawn(const SpawnOptions& opts);
  ~Child();
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;

  const std::string& name() const { return name_; }
  pid_t pid() const { return pid_; }
  std::chrono::steady_clock::time_point start_time() const { return start_; }

  // waitpid(WNOHANG). Returns true if the child has been reaped (now or before).
  bool poll_exit();
  bool reaped() const { return reaped_; }
  const ExitStatus& status() const { return status_; }
  std::chrono::steady_clock::time_point end_time() const { return end_; }

  // True while the leader is unreaped or any process of its group still exists.
  bool alive();
  void signal_group(int sig);
  int last_stop_signal() const { return last_stop_signal_; }  // 0 if never signalled

  // Output pipes (-1 once closed). read_output() reads what is available from fd (non-blocking)
  // and calls on_line(is_stderr, line) for each whole line; at EOF it closes the fd and flushes a
  // partial last line.
  int out_fd() const { return out_fd_; }
  int err_fd() const { return err_fd_; }
  void read_output(int fd, const std::function<void(bool, const std::string&)>& on_line);
  void close_output(const std::function<void(bool, const std::string&)>& on_line);

 private:
  Child() = default;
  std::string name_;
  pid_t pid_ = -1;
  int out_fd_ = -1, err_fd_ = -1;
  LineBuffer out_buf_, err_buf_;
  bool reaped_ = false;
  ExitStatus status_;
  int last_stop_signal_ = 0;
  std::chrono::steady_clock::time_point start_, end_;
};

struct StopTimeouts {
  int sigint_wait_ms = 2000;
  int sigterm_wait_ms = 2000;
  int sigkill_wait_ms = 2000;
};

// Stops every child that is still alive: SIGINT to each process group, wait up to
// sigint_wait_ms for all to be gone, SIGTERM to the stragglers, wait, SIGKILL, wait; reaps all.
// pump(max_ms) is called while waiting (e.g. to drain output pipes so children never block on a
// full pipe); it must return within about max_ms. Without a pump the waits just sleep.
// Returns true when every child is gone.
bool stop_all(const std::vector<Child*>& children, const StopTimeouts& timeouts,
              const std::function<void(int max_ms)>& pump = {});

}  // namespace qm::supervisor
