#include "qm/common/log_reader.hpp"

#include <cstring>

namespace qm {

namespace {
constexpr uint32_t kSync = 0xEDA1DA01u;

uint64_t be(const uint8_t* p, int n) {
  uint64_t v = 0;
  for (int i = 0; i < n; ++i) v = (v << 8) | p[i];
  return v;
}
}  // namespace

LogReader::LogReader(const std::string& path) : f_(std::fopen(path.c_str(), "rb")) {
  if (f_ && std::fseek(f_, 0, SEEK_END) == 0) {
    size_ = std::ftell(f_);
    std::fseek(f_, 0, SEEK_SET);
  }
}

LogReader::~LogReader() {
  if (f_) std::fclose(f_);
}

bool LogReader::read_exact(void* out, std::size_t n) {
  const std::size_t got = std::fread(out, 1, n, f_);
  offset_ += int64_t(got);
  return got == n;
}

const LogEventView* LogReader::next() {
  if (!f_ || truncated_) return nullptr;
  uint8_t h[28];
  std::size_t have = std::fread(h, 1, sizeof h, f_);
  offset_ += int64_t(have);
  while (true) {
    if (have < sizeof h) {
      if (have > 0) {
        truncated_ = true;
        truncated_at_ = offset_ - int64_t(have);
      }
      return nullptr;
    }
    const uint32_t sync = uint32_t(be(h, 4));
    const int32_t clen = int32_t(uint32_t(be(h + 20, 4)));
    const int32_t dlen = int32_t(uint32_t(be(h + 24, 4)));
    if (sync == kSync && clen > 0 && clen <= kMaxChannel && dlen >= 0 && dlen <= kMaxData) {
      if (size_ >= 0 && offset_ + clen + dlen > size_) {
        // Claimed lengths beyond the end of the file: truncated, without allocating them first.
        truncated_ = true;
        truncated_at_ = offset_ - int64_t(have);
        return nullptr;
      }
      const int64_t header_at = offset_ - int64_t(sizeof h);
      ev_.eventnum = int64_t(be(h + 4, 8));
      ev_.timestamp = int64_t(be(h + 12, 8));
      ev_.channel.resize(std::size_t(clen));
      data_.resize(std::size_t(dlen));
      if (!read_exact(ev_.channel.data(), std::size_t(clen)) || !read_exact(data_.data(), std::size_t(dlen))) {
        truncated_ = true;
        truncated_at_ = header_at;
        return nullptr;
      }
      ev_.data = data_.data();
      ev_.datalen = dlen;
      return &ev_;
    }
    // Not an event here: one byte on, looking for the next sync word.
    ++skipped_;
    std::memmove(h, h + 1, sizeof h - 1);
    have = sizeof h - 1;
    const int c = std::fgetc(f_);
    if (c == EOF) {
      skipped_ += int64_t(have);  // what is left cannot hold an event
      return nullptr;
    }
    h[sizeof h - 1] = uint8_t(c);
    have = sizeof h;
    ++offset_;
  }
}

std::string LogReader::warning() const {
  std::string w;
  if (skipped_ > 0) w = std::to_string(skipped_) + " corrupt bytes skipped";
  if (truncated_)
    w += (w.empty() ? "" : "; ") + std::string("truncated: an incomplete event at byte ") +
         std::to_string(truncated_at_);
  return w;
}

}  // namespace qm
