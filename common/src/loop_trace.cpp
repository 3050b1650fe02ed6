#include "qm/common/loop_trace.hpp"

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "qm/common/clock.hpp"

namespace qm::trace {
namespace {

struct Record {
  int64_t t_ns;
  int64_t seq;
  Event event;
};

struct Trace {
  std::string path;
  std::vector<Record> records;
  std::atomic<std::size_t> size{0};
  bool full_reported = false;
};

Trace* g_trace = nullptr;

void flush_at_exit() {
  flush();
}

}  // namespace

const char* event_name(Event e) {
  static const char* const names[] = {"hal_tick_start", "hal_physics_done", "hal_state_published",
                                      "estimator_in",   "estimator_out",    "admittance_in",
                                      "admittance_out", "wbc_in",           "wbc_out",
                                      "hal_command_in", "stand_in",         "stand_out"};
  static_assert(sizeof(names) / sizeof(names[0]) == std::size_t(Event::kCount));
  return names[std::size_t(e)];
}

void enable_from_environment(const std::string& process, std::size_t capacity) {
  if (g_trace) return;
  const char* dir = std::getenv("QM_TRACE_DIR");
  if (!dir || !*dir) return;
  g_trace = new Trace;  // lives until exit: records are written by the exit handler
  g_trace->path = std::string(dir) + "/" + process + ".trace.csv";
  g_trace->records.resize(capacity);
  std::atexit(flush_at_exit);
}

bool enabled() {
  return g_trace != nullptr;
}

void record(Event e, int64_t seq) {
  if (!g_trace) return;
  const std::size_t i = g_trace->size.load(std::memory_order_relaxed);
  if (i >= g_trace->records.size()) return;  // full: the file says how many were kept
  g_trace->records[i] = Record{monotonic_ns(), seq, e};
  g_trace->size.store(i + 1, std::memory_order_relaxed);
}

bool flush() {
  if (!g_trace) return true;
  FILE* f = std::fopen(g_trace->path.c_str(), "w");
  if (!f) {
    std::fprintf(stderr, "loop trace: cannot write %s\n", g_trace->path.c_str());
    return false;
  }
  const std::size_t n = g_trace->size.load(std::memory_order_relaxed);
  std::fprintf(f, "event,seq,t_ns\n");
  for (std::size_t i = 0; i < n; ++i) {
    const Record& r = g_trace->records[i];
    std::fprintf(f, "%s,%lld,%lld\n", event_name(r.event), (long long)r.seq, (long long)r.t_ns);
  }
  const bool ok = std::fclose(f) == 0;
  if (n == g_trace->records.size() && !g_trace->full_reported) {
    g_trace->full_reported = true;
    std::fprintf(stderr, "loop trace: buffer full, kept the first %zu records\n", n);
  }
  return ok;
}

}  // namespace qm::trace
