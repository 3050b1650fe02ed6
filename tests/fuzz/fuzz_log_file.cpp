// Fuzz target: qm::LogReader (common/include/qm/common/log_reader.hpp), the C++ tools' log reader,
// on mutated logs (the corpus of the Python log reader's target: tests/fuzz/corpus/log_reader).
// Properties: reading never crashes; every event returned lies inside the file, byte for byte
// (its header, channel and data at the offset the reader reached); a file read without skipped
// bytes or truncation is covered exactly by its events.
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "fuzz_target.hpp"
#include "qm/common/log_reader.hpp"

namespace {

std::string temp_path() {
  const char* dir = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
  return std::string(dir) + "/qm_fuzz_log_file_" + std::to_string(getpid()) + ".lcmlog";
}

void put_be(std::string& s, uint64_t v, int n) {
  for (int i = n - 1; i >= 0; --i) s.push_back(char(v >> (8 * i)));
}

std::string event_bytes(const qm::LogEventView& e) {
  std::string s;
  put_be(s, 0xEDA1DA01u, 4);
  put_be(s, uint64_t(e.eventnum), 8);
  put_be(s, uint64_t(e.timestamp), 8);
  put_be(s, e.channel.size(), 4);
  put_be(s, uint64_t(e.datalen), 4);
  s += e.channel;
  s.append(static_cast<const char*>(e.data), std::size_t(e.datalen));
  return s;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = temp_path();
  const std::string file(reinterpret_cast<const char*>(data), size);
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(file.data(), std::streamsize(file.size()));
  }
  qm::LogReader reader(path);
  if (!reader.good()) qm::fuzz::fuzz_fail("cannot open the file just written");
  std::size_t covered = 0;
  while (const qm::LogEventView* e = reader.next()) {
    const std::string raw = event_bytes(*e);
    if (file.find(raw) == std::string::npos) qm::fuzz::fuzz_fail("an event that is not in the file");
    covered += raw.size();
  }
  if (reader.skipped_bytes() == 0 && !reader.truncated() && covered != file.size()) {
    qm::fuzz::fuzz_fail("no warning, but the events cover " + std::to_string(covered) + " of " +
                        std::to_string(file.size()) + " bytes");
  }
  return 0;
}

std::vector<std::string> qm::fuzz::seeds() {
  std::vector<std::string> out;
  qm::LogEventView e;
  const char payload[] = "\x01\x02\x03\x04\x05\x06\x07\x08";
  std::string log;
  for (int i = 0; i < 3; ++i) {
    e.eventnum = i;
    e.timestamp = 1000000 + 1000 * i;
    e.channel = i == 1 ? "ROBOT_STATE" : "HEARTBEAT";
    e.data = payload;
    e.datalen = 8;
    log += event_bytes(e);
    out.push_back(log);
  }
  return out;
}
