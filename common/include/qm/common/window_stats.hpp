#pragma once
// Percentiles over a bounded window of samples, without allocating after construction: the
// 1 kHz loops record every tick and summarize once per heartbeat.
#include <algorithm>
#include <cstddef>
#include <vector>

namespace qm {

struct Percentiles {
  double p50 = 0.0;
  double p99 = 0.0;
  double max = 0.0;
  std::size_t count = 0;
};

class WindowStats {
 public:
  explicit WindowStats(std::size_t capacity = 4096) : samples_(capacity), scratch_(capacity) {}

  void add(double x) {
    samples_[next_] = x;
    next_ = (next_ + 1) % samples_.size();
    if (size_ < samples_.size()) ++size_;
  }
  std::size_t size() const { return size_; }
  void clear() { size_ = next_ = 0; }

  // Nearest-rank percentiles of the samples currently in the window.
  Percentiles summarize() {
    Percentiles out;
    out.count = size_;
    if (size_ == 0) return out;
    std::copy_n(samples_.begin(), size_, scratch_.begin());
    auto rank = [&](double q) {
      std::size_t r = static_cast<std::size_t>(q * double(size_ - 1) + 0.5);
      std::nth_element(scratch_.begin(), scratch_.begin() + r, scratch_.begin() + size_);
      return scratch_[r];
    };
    out.p50 = rank(0.50);
    out.p99 = rank(0.99);
    out.max = *std::max_element(scratch_.begin(), scratch_.begin() + size_);
    return out;
  }

 private:
  std::vector<double> samples_;
  std::vector<double> scratch_;
  std::size_t next_ = 0;
  std::size_t size_ = 0;
};

}  // namespace qm
