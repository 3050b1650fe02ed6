#include "qm_supervisor/supervisor.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <map>
#include <memory>
#include <mutex>
#include <optional>

#include "qm_supervisor/log_writer.hpp"

namespace qm::supervisor {

using Clock = std::chrono::steady_clock;

namespace {

// ---- output: whole lines only, one write() each, from one thread at a time -----------------
std::mutex g_out_mutex;
void write_all(int fd, const std::string& s) {
  std::lock_guard<std::mutex> lock(g_out_mutex);
  const char* p = s.data();
  size_t left = s.size();
  while (left > 0) {
    ssize_t n = ::write(fd, p, left);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return;  // stdout gone: nothing useful to do
    p += n;
    left -= static_cast<size_t>(n);
  }
}
void say(const std::string& line) { write_all(2, "qm run: " + line + "\n"); }

// ---- signals: the handler only writes the number into a self-pipe -------------------------
int g_sig_pipe[2] = {-1, -1};
void on_signal(int sig) {
  int saved = errno;
  unsigned char b = static_cast<unsigned char>(sig);
  ssize_t r = ::write(g_sig_pipe[1], &b, 1);
  (void)r;
  errno = saved;
}

struct SignalGuard {
  struct sigaction old_int {}, old_term {}, old_hup {}, old_pipe {};
  SignalGuard() {
    if (g_sig_pipe[0] < 0) {
      if (pipe(g_sig_pipe) == 0) {
        for (int fd : g_sig_pipe) {
          fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK);
          fcntl(fd, F_SETFD, FD_CLOEXEC);
        }
      }
    }
    struct sigaction sa {};
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESTART;
    sigaction(SIGINT, &sa, &old_int);
    sigaction(SIGTERM, &sa, &old_term);
    sigaction(SIGHUP, &sa, &old_hup);
    struct sigaction ign {};
    ign.sa_handler = SIG_IGN;
    sigaction(SIGPIPE, &ign, &old_pipe);
  }
  ~SignalGuard() {
    sigaction(SIGINT, &old_int, nullptr);
    sigaction(SIGTERM, &old_term, nullptr);
    sigaction(SIGHUP, &old_hup, nullptr);
    sigaction(SIGPIPE, &old_pipe, nullptr);
  }
};

bool mkdirs(const std::string& dir) {
  if (dir.empty()) return true;
  std::string cur;
  size_t pos = 0;
  while (pos != std::string::npos) {
    pos = dir.find('/', pos + 1);
    cur = dir.substr(0, pos);
    if (cur.empty()) continue;
    if (mkdir(cur.c_str(), 0777) != 0 && errno != EEXIST) return false;
  }
  return true;
}

bool file_exists(const std::string& p) {
  struct stat st {};
  return stat(p.c_str(), &st) == 0;
}

// ---- heartbeats, written by the logger thread, read by the main loop -----------------------
struct HeartbeatInfo {
  bool seen = false;
  Clock::time_point first, last;
  int8_t state = 0;
  std::string status;
  bool fault = false;
  std::string fault_status;
  uint64_t count = 0;
};

class HeartbeatTable {
 public:
  explicit HeartbeatTable(const LaunchConfig& cfg) {
    for (const auto& p : cfg.processes) table_[p.name];
  }
  void update(const qm::heartbeat_t& hb) {
    std::lock_guard<std::mutex> lock(m_);
    auto it = table_.find(hb.process);
    if (it == table_.end()) return;  // not one of ours
    HeartbeatInfo& h = it->second;
    auto now = Clock::now();
    if (!h.seen) h.first = now;
    h.seen = true;
    h.last = now;
    h.state = hb.state;
    h.status = hb.status;
    ++h.count;
    if (hb.state == qm::heartbeat_t::STATE_FAULT && !h.fault) {
      h.fault = true;
      h.fault_status = hb.status;
    }
  }
  HeartbeatInfo get(const std::string& name) {
    std::lock_guard<std::mutex> lock(m_);
    return table_[name];
  }

 private:
  std::mutex m_;
  std::map<std::string, HeartbeatInfo> table_;
};

std::string fmt_seconds(double s) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f s", s);
  return b;
}

struct Proc {
  const ProcessSpec* spec;
  std::string path;
  std::unique_ptr<Child> child;
  bool announced_up = false;
};

}  // namespace

std::string default_log_path(const std::string& launch_path) {
  std::string stem = launch_path;
  auto slash = stem.find_last_of('/');
  if (slash != std::string::npos) stem = stem.substr(slash + 1);
  auto dot = stem.find_last_of('.');
  if (dot != std::string::npos && dot > 0) stem = stem.substr(0, dot);
  if (stem.empty()) stem = "run";
  std::time_t t = std::time(nullptr);
  std::tm tm {};
  localtime_r(&t, &tm);
  char ts[32];
  std::strftime(ts, sizeof ts, "%Y%m%d-%H%M%S", &tm);
  return "logs/" + stem + "-" + ts + ".lcmlog";
}

int run(const LaunchConfig& cfg, const RunOptions& opts) {
  // ---- everything that can be checked is checked before anything starts -------------------
  std::vector<Proc> procs;
  for (const auto& spec : cfg.processes) {
    std::string path = resolve_executable(spec.exec, opts.exec_search_dirs);
    if (path.empty()) {
      std::string dirs;
      for (const auto& d : opts.exec_search_dirs)
        if (!d.empty()) dirs += d + ", ";
      say("error: " + cfg.path + ": process '" + spec.name + "': executable '" + spec.exec +
          "' not found (looked in " + dirs + "$PATH)");
      return kExitConfig;
    }
    procs.push_back(Proc{&spec, path, nullptr});
  }
  std::string url = opts.lcm_url;
  if (url.empty() && cfg.lcm_url) url = *cfg.lcm_url;
  if (url.empty()) {
    const char* env = std::getenv("LCM_DEFAULT_URL");
    url = env && *env ? env : kDefaultLcmUrl;
  }
  const int hb_timeout_ms = opts.heartbeat_timeout_ms > 0 ? opts.heartbeat_timeout_ms : cfg.heartbeat_timeout_ms;
  std::string log_path = opts.log_path.empty() ? default_log_path(cfg.path) : opts.log_path;
  if (opts.log_path.empty()) {
    // Never overwrite an earlier run's log started within the same second.
    std::string base = log_path.substr(0, log_path.size() - 7);
    for (int i = 1; file_exists(log_path); ++i) log_path = base + "-" + std::to_string(i) + ".lcmlog";
  }
  {
    auto slash = log_path.find_last_of('/');
    if (slash != std::string::npos && !mkdirs(log_path.substr(0, slash))) {
      say("error: cannot create the log directory for '" + log_path + "': " + std::strerror(errno));
      return kExitConfig;
    }
  }

  SignalGuard signals;
  {  // forget signals from an earlier run in this process (tests)
    unsigned char b;
    while (::read(g_sig_pipe[0], &b, 1) == 1) {
    }
  }

  // ---- 1. logger -------------------------------------------------------------------------------
  HeartbeatTable heartbeats(cfg);
  std::unique_ptr<LcmLogger> logger;
  try {
    logger = std::make_unique<LcmLogger>(url, log_path, opts.recv_buf_bytes,
                                         [&](const qm::heartbeat_t& hb, int64_t) { heartbeats.update(hb); });
  } catch (const std::exception& e) {
    say(std::string("error: ") + e.what());
    return kExitConfig;
  }
  logger->start();
  const auto t_start = Clock::now();
  if (!opts.quiet) {
    say("launch " + cfg.path + (cfg.description.empty() ? "" : " (" + cfg.description + ")"));
    say("lcm url " + url + ", logging to " + log_path);
  }

  // ---- 2. processes, in file order -----------------------------------------------------------
  auto forward = [&](const std::string& name) {
    return [&opts, name](bool is_err, const std::string& line) {
      if (!is_err && opts.quiet) return;
      write_all(is_err ? 2 : 1, "[" + name + "] " + line + "\n");
    };
  };
  std::optional<std::string> failure;   // set: the run failed, with this reason
  std::optional<std::string> clean_end;  // set: the run ends cleanly, with this reason
  std::vector<std::pair<std::string, std::string>> env = {{"LCM_DEFAULT_URL", url}};
  // With ordered_start, a process starts once the one before it sent its first heartbeat (a
  // process subscribes before it heartbeats, so e.g. the HAL listed last cannot step before its
  // consumers listen). Otherwise all start at once.
  std::size_t next_to_start = 0;
  auto start_due = [&] {
    while (!failure && next_to_start < procs.size()) {
      if (cfg.ordered_start && next_to_start > 0) {
        const auto& prev = procs[next_to_start - 1];
        if (prev.spec->heartbeat && !heartbeats.get(prev.spec->name).seen) return;
      }
      auto& p = procs[next_to_start++];
      SpawnOptions so;
      so.name = p.spec->name;
      so.path = p.path;
      so.args = p.spec->args;
      so.env = env;
      try {
        p.child = Child::spawn(so);
      } catch (const std::exception& e) {
        failure = "process '" + p.spec->name + "' could not be started: " + e.what();
        return;
      }
      if (!opts.quiet) {
        std::string cmd = p.path;
        for (const auto& a : p.spec->args) cmd += " " + a;
        say("started '" + p.spec->name + "' (pid " + std::to_string(p.child->pid()) + "): " + cmd);
      }
    }
  };

  // ---- 3. watch ------------------------------------------------------------------------------
  std::vector<pollfd> fds;
  std::vector<std::pair<Child*, int>> fd_owner;
  std::map<std::string, std::function<void(bool, const std::string&)>> forwarders;
  for (auto& p : procs) forwarders[p.spec->name] = forward(p.spec->name);

  // Waits up to max_ms for output or a signal; forwards output; returns a received signal or 0.
  auto pump = [&](int max_ms) -> int {
    fds.clear();
    fd_owner.clear();
    fds.push_back({g_sig_pipe[0], POLLIN, 0});
    fd_owner.push_back({nullptr, -1});
    for (auto& p : procs) {
      if (!p.child) continue;
      for (int fd : {p.child->out_fd(), p.child->err_fd()}) {
        if (fd < 0) continue;
        fds.push_back({fd, POLLIN, 0});
        fd_owner.push_back({p.child.get(), fd});
      }
    }
    int sig = 0;
    int r = ::poll(fds.data(), fds.size(), max_ms);
    if (r <= 0) return 0;
    for (size_t i = 0; i < fds.size(); ++i) {
      if (!(fds[i].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      if (i == 0) {
        unsigned char b;
        while (::read(g_sig_pipe[0], &b, 1) == 1) sig = b;
      } else {
        Child* c = fd_owner[i].first;
        c->read_output(fd_owner[i].second, forwarders[c->name()]);
      }
    }
    return sig;
  };

  const auto duration = std::chrono::duration<double>(opts.duration_s);
  start_due();
  while (!failure && !clean_end) {
    int sig = pump(20);
    if (sig) {
      clean_end = "received " + signal_name(sig);
      break;
    }
    auto now = Clock::now();
    for (auto& p : procs) {
      if (!p.child) continue;
      Child& c = *p.child;
      const ProcessSpec& s = *p.spec;
      if (c.reaped() || !c.poll_exit()) continue;
      const ExitStatus& st = c.status();
      if (st.exited && st.code == 0 && s.on_exit == OnExit::Finish) {
        clean_end = "process '" + s.name + "' finished (exit code 0)";
      } else {
        failure = "process '" + s.name + "' " + st.describe();
      }
      break;
    }
    if (failure || clean_end) break;
    for (auto& p : procs) {
      const ProcessSpec& s = *p.spec;
      if (!p.child || !s.heartbeat || p.child->reaped()) continue;
      HeartbeatInfo h = heartbeats.get(s.name);
      if (h.fault) {
        failure = "process '" + s.name + "' reported FAULT: " + h.fault_status;
        break;
      }
      if (!h.seen) {
        if (now - p.child->start_time() > std::chrono::milliseconds(cfg.startup_timeout_ms)) {
          failure = "process '" + s.name + "' sent no heartbeat within " +
                    std::to_string(cfg.startup_timeout_ms) + " ms of its start";
          break;
        }
        continue;
      }
      if (!p.announced_up) {
        p.announced_up = true;
        if (!opts.quiet) say("'" + s.name + "' is up (first heartbeat)");
      }
      if (now - h.last > std::chrono::milliseconds(hb_timeout_ms)) {
        failure = "process '" + s.name + "' missed heartbeat for " + std::to_string(hb_timeout_ms) + " ms";
        break;
      }
    }
    if (failure) break;
    start_due();
    if (opts.duration_s > 0 && now - t_start >= duration) {
      clean_end = "duration of " + fmt_seconds(opts.duration_s) + " elapsed";
    }
  }

  // ---- 4. stop everything, then the logger ----------------------------------------------------
  if (!opts.quiet) say(std::string("stopping: ") + (failure ? *failure : *clean_end));
  std::vector<Child*> children;
  for (auto& p : procs)
    if (p.child) children.push_back(p.child.get());
  bool second_signal = false;
  StopTimeouts timeouts = opts.stop;
  stop_all(children, timeouts, [&](int max_ms) {
    int sig = pump(max_ms);
    if (sig && !second_signal) {
      second_signal = true;
      // A second Ctrl-C: do not wait politely any longer.
      say("received " + signal_name(sig) + " again: killing all");
      for (Child* c : children)
        if (c->alive()) c->signal_group(SIGKILL);
    }
  });
  // Forward what is left in the pipes (bounded: a grandchild could keep a pipe open).
  auto drain_deadline = Clock::now() + std::chrono::milliseconds(200);
  auto pipes_open = [&] {
    for (Child* c : children)
      if (c->out_fd() >= 0 || c->err_fd() >= 0) return true;
    return false;
  };
  while (pipes_open() && Clock::now() < drain_deadline) pump(10);
  for (Child* c : children) c->close_output(forwarders[c->name()]);
  const auto t_end = Clock::now();

  logger->stop();
  LoggerStats ls = logger->stats();

  // ---- 5. summary ---------------------------------------------------------------------------
  std::string sum;
  sum += "qm run: summary\n";
  sum += "  ended:    " + (failure ? "FAILED: " + *failure : *clean_end) + "\n";
  sum += "  duration: " + fmt_seconds(std::chrono::duration<double>(t_end - t_start).count()) + "\n";
  size_t w = 0;
  for (auto& p : procs) w = std::max(w, p.spec->name.size());
  for (auto& p : procs) {
    std::string line = "  process  " + p.spec->name + std::string(w - p.spec->name.size() + 2, ' ');
    if (!p.child) {
      line += "not started";
    } else {
      const Child& c = *p.child;
      line += c.reaped() ? c.status().describe() : "could not be stopped (pid " + std::to_string(c.pid()) + ")";
      if (c.last_stop_signal()) line += " after " + signal_name(c.last_stop_signal());
      auto hb = heartbeats.get(p.spec->name);
      if (p.spec->heartbeat) line += ", " + std::to_string(hb.count) + " heartbeats";
    }
    sum += line + "\n";
  }
  sum += "  logged:   " + std::to_string(ls.total) + " messages on " + std::to_string(ls.counts.size()) + " channels";
  sum += ", kernel UDP drops: " + (ls.kernel_drops >= 0 ? std::to_string(ls.kernel_drops) : std::string("unknown"));
  if (ls.recv_buf_actual > 0) sum += ", receive buffer " + std::to_string(ls.recv_buf_actual) + " B";
  sum += "\n";
  size_t cw = 0;
  for (const auto& [ch, n] : ls.counts) cw = std::max(cw, ch.size());
  const double secs = std::max(1e-3, std::chrono::duration<double>(t_end - t_start).count());
  for (const auto& [ch, n] : ls.counts) {
    char b[64];
    std::snprintf(b, sizeof b, "%10llu  (%.1f/s)", static_cast<unsigned long long>(n), n / secs);
    sum += "    " + ch + std::string(cw - ch.size(), ' ') + b + "\n";
  }
  if (ls.write_failed) sum += "  WARNING: writing the log failed (disk full?); it is incomplete\n";
  if (ls.kernel_drops > 0) sum += "  WARNING: the kernel dropped " + std::to_string(ls.kernel_drops) + " UDP packets for the logger; the log has gaps\n";
  sum += "  log:      " + log_path + "\n";
  write_all(2, sum);

  for (auto& p : procs)
    if (p.child && !p.child->reaped()) failure = failure ? failure : "process '" + p.spec->name + "' could not be stopped";
  if (failure) {
    say("FAILED: " + *failure);
    return kExitFailed;
  }
  return kExitOk;
}

}  // namespace qm::supervisor
