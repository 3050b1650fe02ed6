#include "qm/common/window_stats.hpp"

#include <gtest/gtest.h>

namespace qm {
namespace {

TEST(WindowStats, NearestRankPercentilesOfTheWindow) {
  WindowStats w(1000);
  for (int i = 1; i <= 1000; ++i) w.add(double(i));
  Percentiles p = w.summarize();
  EXPECT_EQ(p.count, 1000u);
  EXPECT_DOUBLE_EQ(p.p50, 501.0);  // rank round(0.5 * 999) = 500 -> value 501
  EXPECT_DOUBLE_EQ(p.p99, 990.0);  // rank round(0.99 * 999) = 989 -> value 990
  EXPECT_DOUBLE_EQ(p.max, 1000.0);
}

TEST(WindowStats, KeepsOnlyTheLatestSamples) {
  WindowStats w(4);
  for (double x : {100.0, 100.0, 1.0, 2.0, 3.0, 4.0}) w.add(x);
  Percentiles p = w.summarize();
  EXPECT_EQ(p.count, 4u);
  EXPECT_DOUBLE_EQ(p.max, 4.0);
  w.clear();
  EXPECT_EQ(w.summarize().count, 0u);
}

}  // namespace
}  // namespace qm
