#pragma once
// Reading an LCM event log (what the supervisor's logger and lcm-logger write) in C++, for the
// tools that read logs (qm_fit, qm_redrive, qm_bench_wbc). LCM's own reader (lcm::LogFile,
// eventlog.c) dies with SIGSEGV on some corrupt logs: a negative data length is given to calloc
// and fread unchecked (found by tests/fuzz/log_reader; tests/fuzz/corpus/log_reader/
// crash-lcm-eventlog-segv.lcmlog). This one checks every header, skips garbage to the next sync
// word (counted in skipped_bytes()) and stops at a truncated event (truncated()), as the Python
// tools' reader does (python/qmtools/lcmlog.py).
//
// Each event on disk, big-endian: uint32 sync 0xEDA1DA01, int64 event number, int64 timestamp
// [us], int32 channel length, int32 data length, the channel, the data.
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace qm {

struct LogEventView {
  int64_t eventnum = 0;
  int64_t timestamp = 0;  // [us]
  std::string channel;
  const void* data = nullptr;  // valid until the next call to next()
  int32_t datalen = 0;
};

class LogReader {
 public:
  static constexpr int32_t kMaxChannel = 4096;  // LCM's channels are at most 63 bytes
  static constexpr int32_t kMaxData = 1 << 28;  // 256 MiB, LCM's message limit
  explicit LogReader(const std::string& path);
  ~LogReader();
  LogReader(const LogReader&) = delete;
  LogReader& operator=(const LogReader&) = delete;

  bool good() const { return f_ != nullptr; }
  // The next event, or nullptr at the end of the file (or of its last complete event).
  const LogEventView* next();
  int64_t skipped_bytes() const { return skipped_; }
  bool truncated() const { return truncated_; }
  // "" or what was wrong with the file: "N corrupt bytes skipped", "truncated at byte B".
  std::string warning() const;

 private:
  bool read_exact(void* out, std::size_t n);
  std::FILE* f_ = nullptr;
  int64_t offset_ = 0;  // of the next unread byte
  int64_t size_ = -1;   // of the file, -1: unknown
  int64_t skipped_ = 0, truncated_at_ = -1;
  bool truncated_ = false;
  std::vector<uint8_t> data_;
  LogEventView ev_;
};

}  // namespace qm
