// qm_bench_tick: the machine's floor for a 1 kHz loop right now: how late an absolute
// CLOCK_MONOTONIC sleep wakes, the way the HAL's realtime loop sleeps (at SCHED_FIFO where
// permitted, pinned with --cpu). ./qm bench prints it beside the loop's figures, because on a
// shared or virtual machine the floor itself moves from minute to minute.
#include <algorithm>
#include <cstdio>
#include <vector>

#include <CLI/CLI.hpp>

#include "qm/common/clock.hpp"
#include "qm/common/process.hpp"

int main(int argc, char** argv) {
  CLI::App app{"qm_bench_tick: wake-up lateness of a 1 kHz absolute sleep"};
  int ticks = 5000, priority = 80, cpu = -1;
  app.add_option("--ticks", ticks, "number of 1 ms ticks")->check(CLI::PositiveNumber);
  app.add_option("--rt-priority", priority, "SCHED_FIFO priority (0: normal scheduling)")->check(CLI::Range(0, 99));
  app.add_option("--cpu", cpu, "pin to this CPU (-1: not pinned)");
  CLI11_PARSE(app, argc, argv);
  if (priority > 0) {
    const std::string why = qm::set_realtime_priority(priority);
    if (!why.empty()) std::fprintf(stderr, "qm_bench_tick: warning: normal priority: %s\n", why.c_str());
  }
  if (cpu >= 0) {
    const std::string why = qm::set_cpu_affinity({cpu});
    if (!why.empty()) std::fprintf(stderr, "qm_bench_tick: warning: not pinned: %s\n", why.c_str());
  }
  std::vector<double> late_us(static_cast<std::size_t>(ticks));
  int64_t next = qm::monotonic_ns();
  for (int i = 0; i < ticks; ++i) {
    next += 1000000;
    qm::sleep_until_monotonic_ns(next);
    late_us[std::size_t(i)] = (qm::monotonic_ns() - next) * 1e-3;
  }
  const long over = std::count_if(late_us.begin(), late_us.end(), [](double v) { return v > 1000; });
  std::sort(late_us.begin(), late_us.end());
  auto at = [&](double q) { return late_us[std::min(late_us.size() - 1, std::size_t(q * double(late_us.size())))]; };
  std::printf(
      "{\"ticks\": %d, \"late_us\": {\"p50\": %.1f, \"p99\": %.1f, \"p999\": %.1f, \"max\": %.1f}, \"over_1ms\": "
      "%ld}\n",
      ticks, at(0.5), at(0.99), at(0.999), late_us.back(), over);
  return 0;
}
