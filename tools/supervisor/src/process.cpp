#include "qm_supervisor/process.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <system_error>
#include <thread>

namespace qm::supervisor {

ExitStatus ExitStatus::from_wait_status(int status) {
  ExitStatus s;
  if (WIFEXITED(status)) {
    s.exited = true;
    s.code = WEXITSTATUS(status);
  } else if (WIFSIGNALED(status)) {
    s.signaled = true;
    s.signal = WTERMSIG(status);
  }
  return s;
}

std::string signal_name(int sig) {
  switch (sig) {
    case SIGHUP: return "SIGHUP";
    case SIGINT: return "SIGINT";
    case SIGQUIT: return "SIGQUIT";
    case SIGILL: return "SIGILL";
    case SIGTRAP: return "SIGTRAP";
    case SIGABRT: return "SIGABRT";
    case SIGBUS: return "SIGBUS";
    case SIGFPE: return "SIGFPE";
    case SIGKILL: return "SIGKILL";
    case SIGUSR1: return "SIGUSR1";
    case SIGSEGV: return "SIGSEGV";
    case SIGUSR2: return "SIGUSR2";
    case SIGPIPE: return "SIGPIPE";
    case SIGALRM: return "SIGALRM";
    case SIGTERM: return "SIGTERM";
    default: return "signal " + std::to_string(sig);
  }
}

std::string ExitStatus::describe() const {
  if (exited) return "exited with code " + std::to_string(code);
  if (signaled) return "was killed by signal " + std::to_string(signal) + " (" + signal_name(signal) + ")";
  return "ended in an unknown way";
}

namespace {
void set_cloexec_nonblock(int fd) {
  fcntl(fd, F_SETFD, fcntl(fd, F_GETFD) | FD_CLOEXEC);
  fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK);
}
}  // namespace

std::unique_ptr<Child> Child::spawn(const SpawnOptions& opts) {
  int out[2], err[2];
  if (pipe(out) != 0) throw std::system_error(errno, std::generic_category(), "pipe");
  if (pipe(err) != 0) {
    int e = errno;
    close(out[0]);
    close(out[1]);
    throw std::system_error(e, std::generic_category(), "pipe");
  }
  // Everything the child needs is prepared before fork: after fork only async-signal-safe calls.
  std::vector<std::string> argv_s;
  argv_s.push_back(opts.path);
  argv_s.insert(argv_s.end(), opts.args.begin(), opts.args.end());
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);

  std::vector<std::string> env_s;
  for (char** e = environ; e && *e; ++e) {
    std::string kv(*e);
    bool overridden = false;
    for (const auto& [k, v] : opts.env)
      if (kv.compare(0, k.size() + 1, k + "=") == 0) overridden = true;
    if (!overridden) env_s.push_back(kv);
  }
  for (const auto& [k, v] : opts.env) env_s.push_back(k + "=" + v);
  std::vector<char*> envp;
  for (auto& e : env_s) envp.push_back(e.data());
  envp.push_back(nullptr);

  pid_t parent = getpid();
  pid_t pid = fork();
  if (pid < 0) {
    int e = errno;
    close(out[0]);
    close(out[1]);
    close(err[0]);
    close(err[1]);
    throw std::system_error(e, std::generic_category(), "fork");
  }
  if (pid == 0) {
    setpgid(0, 0);
    // If the supervisor dies without stopping us (e.g. SIGKILL), die too: no orphans.
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (getppid() != parent) _exit(127);
    // Default dispositions and an empty mask for the new program.
    struct sigaction sa {};
    sa.sa_handler = SIG_DFL;
    for (int s : {SIGINT, SIGTERM, SIGHUP, SIGPIPE, SIGCHLD, SIGQUIT}) sigaction(s, &sa, nullptr);
    sigset_t none;
    sigemptyset(&none);
    sigprocmask(SIG_SETMASK, &none, nullptr);
    int devnull = open("/dev/null", O_RDONLY);
    if (devnull >= 0) {
      dup2(devnull, 0);
      if (devnull > 2) close(devnull);
    }
    dup2(out[1], 1);
    dup2(err[1], 2);
    close(out[0]);
    close(out[1]);
    close(err[0]);
    close(err[1]);
    execve(argv[0], argv.data(), envp.data());
    const char* msg = "qm run: exec failed: ";
    ssize_t r = write(2, msg, strlen(msg));
    r = write(2, argv[0], strlen(argv[0]));
    r = write(2, ": ", 2);
    const char* es = strerror(errno);
    r = write(2, es, strlen(es));
    r = write(2, "\n", 1);
    (void)r;
    _exit(127);
  }
  // Also set the group from the parent side so signalling the group works immediately.
  setpgid(pid, pid);
  close(out[1]);
  close(err[1]);
  set_cloexec_nonblock(out[0]);
  set_cloexec_nonblock(err[0]);
  std::unique_ptr<Child> c(new Child());
  c->name_ = opts.name;
  c->pid_ = pid;
  c->out_fd_ = out[0];
  c->err_fd_ = err[0];
  c->start_ = std::chrono::steady_clock::now();
  return c;
}

Child::~Child() {
  if (!reaped_ && pid_ > 0) {
    // Last resort; the supervisor always stops children before destroying them.
    kill(-pid_, SIGKILL);
    int st;
    waitpid(pid_, &st, 0);
  }
  if (out_fd_ >= 0) close(out_fd_);
  if (err_fd_ >= 0) close(err_fd_);
}

bool Child::poll_exit() {
  if (reaped_) return true;
  int st = 0;
  pid_t r = waitpid(pid_, &st, WNOHANG);
  if (r == pid_) {
    reaped_ = true;
    status_ = ExitStatus::from_wait_status(st);
    end_ = std::chrono::steady_clock::now();
  } else if (r < 0 && errno == ECHILD) {
    reaped_ = true;  // someone else reaped it; status unknown
    end_ = std::chrono::steady_clock::now();
  }
  return reaped_;
}

bool Child::alive() {
  if (!poll_exit()) return true;
  // The leader is gone; members of its group (grandchildren) may remain.
  return kill(-pid_, 0) == 0;
}

void Child::signal_group(int sig) {
  if (pid_ <= 0) return;
  if (kill(-pid_, sig) != 0 && !reaped_) kill(pid_, sig);
  if (sig == SIGINT || sig == SIGTERM || sig == SIGKILL) last_stop_signal_ = sig;
}

void Child::read_output(int fd, const std::function<void(bool, const std::string&)>& on_line) {
  if (fd < 0 || (fd != out_fd_ && fd != err_fd_)) return;
  bool is_err = fd == err_fd_;
  LineBuffer& lb = is_err ? err_buf_ : out_buf_;
  auto emit = [&](const std::string& l) { on_line(is_err, l); };
  char buf[8192];
  for (int rounds = 0; rounds < 16; ++rounds) {  // bounded so one chatty child cannot starve the loop
    ssize_t n = read(fd, buf, sizeof buf);
    if (n > 0) {
      lb.feed(buf, static_cast<size_t>(n), emit);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return;
    // EOF or error: close this stream.
    lb.finish(emit);
    close(fd);
    (is_err ? err_fd_ : out_fd_) = -1;
    return;
  }
}

void Child::close_output(const std::function<void(bool, const std::string&)>& on_line) {
  for (int* fd : {&out_fd_, &err_fd_}) {
    if (*fd < 0) continue;
    bool is_err = fd == &err_fd_;
    (is_err ? err_buf_ : out_buf_).finish([&](const std::string& l) { on_line(is_err, l); });
    close(*fd);
    *fd = -1;
  }
}

bool stop_all(const std::vector<Child*>& children, const StopTimeouts& timeouts,
              const std::function<void(int max_ms)>& pump) {
  auto any_alive = [&] {
    bool any = false;
    for (Child* c : children)
      if (c->alive()) any = true;
    return any;
  };
  auto wait_gone = [&](int ms) {
    auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(ms);
    while (any_alive()) {
      auto now = std::chrono::steady_clock::now();
      if (now >= deadline) return false;
      int left = static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(deadline - now).count());
      int step = std::max(1, std::min(left, 10));
      if (pump)
        pump(step);
      else
        std::this_thread::sleep_for(std::chrono::milliseconds(step));
    }
    return true;
  };
  const std::pair<int, int> steps[] = {
      {SIGINT, timeouts.sigint_wait_ms}, {SIGTERM, timeouts.sigterm_wait_ms}, {SIGKILL, timeouts.sigkill_wait_ms}};
  for (const auto& [sig, wait_ms] : steps) {
    bool any = false;
    for (Child* c : children)
      if (c->alive()) {
        c->signal_group(sig);
        any = true;
      }
    if (!any) return true;
    if (wait_gone(wait_ms)) return true;
  }
  return !any_alive();
}

}  // namespace qm::supervisor
