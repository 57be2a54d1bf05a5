#include "inbetween/server/tick_stats.h"

#include <gtest/gtest.h>

namespace inbetween::server {
namespace {

TEST(Percentile, NearestRankOnAHandCountedSet) {
  // 1..10 shuffled: the p-th percentile by nearest rank is the ceil(p/10)-th value.
  std::vector<double> v = {7, 3, 10, 1, 5, 9, 2, 8, 6, 4};
  EXPECT_EQ(percentile(v, 50.0), 5.0);
  EXPECT_EQ(percentile(v, 90.0), 9.0);
  EXPECT_EQ(percentile(v, 91.0), 10.0);
  EXPECT_EQ(percentile(v, 99.0), 10.0);
  EXPECT_EQ(percentile(v, 100.0), 10.0);
  EXPECT_EQ(percentile(v, 0.0), 1.0);
  std::vector<double> none;
  EXPECT_EQ(percentile(none, 50.0), 0.0);
}

TEST(TickWindow, SummarisesAndEmpties) {
  TickWindow window;
  for (int i = 1; i <= 100; ++i) window.add(double(i), double(100 - i));
  const TickWindow::Summary s = window.close();
  EXPECT_EQ(s.ticks, 100u);
  EXPECT_EQ(s.tick_p50_us, 50.0);
  EXPECT_EQ(s.tick_p99_us, 99.0);
  EXPECT_EQ(s.tick_max_us, 100.0);
  EXPECT_EQ(s.lateness_p99_us, 98.0);
  EXPECT_EQ(window.size(), 0u);
  EXPECT_EQ(window.close().ticks, 0u);
}

}  // namespace
}  // namespace inbetween::server
