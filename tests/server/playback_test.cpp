#include "inbetween/server/playback.h"

#include <gtest/gtest.h>

#include <vector>

namespace inbetween::server {
namespace {

TEST(Playback, TimeIsAFunctionOfTheTickNumber) {
  // time(N) = anchor + rate · (N − anchor_tick) / hz: hand-computed at 60 Hz, rate 0.5, from 2 s.
  const Playback p(120, 2.0, 0.5, false);
  EXPECT_DOUBLE_EQ(p.time_at(120, 60.0), 2.0);
  EXPECT_DOUBLE_EQ(p.time_at(180, 60.0), 2.5);
  EXPECT_DOUBLE_EQ(p.time_at(240, 60.0), 3.0);
  // The same tick always gives the same time, however it is reached: no accumulated drift.
  EXPECT_DOUBLE_EQ(p.time_at(120 + 60 * 1000, 60.0), 2.0 + 500.0);
}

TEST(Playback, NegativeRatesPlayBackwards) {
  const Playback p(0, 1.0, -2.0, false);
  EXPECT_DOUBLE_EQ(p.time_at(30, 60.0), 0.0);
  EXPECT_DOUBLE_EQ(p.time_at(60, 60.0), -1.0);
}

TEST(Playback, PauseHoldsTheTimeReachedAtThePauseTick) {
  Playback p(0, 0.0, 1.0, false);
  p.set_paused(30, 60.0, true);  // 0.5 s reached at tick 30
  EXPECT_DOUBLE_EQ(p.time_at(30, 60.0), 0.5);
  EXPECT_DOUBLE_EQ(p.time_at(1000, 60.0), 0.5);
  p.set_paused(90, 60.0, false);  // resumes from 0.5 s at tick 90
  EXPECT_DOUBLE_EQ(p.time_at(90, 60.0), 0.5);
  EXPECT_DOUBLE_EQ(p.time_at(150, 60.0), 1.5);
}

TEST(Playback, RateChangesKeepTheTimeContinuous) {
  Playback p(0, 0.0, 1.0, false);
  p.set_rate(60, 60.0, 3.0);  // 1 s at tick 60, then three times as fast
  EXPECT_DOUBLE_EQ(p.time_at(60, 60.0), 1.0);
  EXPECT_DOUBLE_EQ(p.time_at(80, 60.0), 2.0);
}

TEST(Playback, SeekJumpsAndPlaysOnFromThere) {
  Playback p(0, 0.0, 2.0, false);
  p.seek(45, 60.0, 10.0);
  EXPECT_DOUBLE_EQ(p.time_at(45, 60.0), 10.0);
  EXPECT_DOUBLE_EQ(p.time_at(75, 60.0), 11.0);
  // Seeking while paused moves the held time.
  p.set_paused(75, 60.0, true);
  p.seek(80, 60.0, 0.25);
  EXPECT_DOUBLE_EQ(p.time_at(500, 60.0), 0.25);
}

std::vector<std::uint64_t> sent_ticks(SendSchedule schedule, std::uint64_t from, std::uint64_t to) {
  std::vector<std::uint64_t> ticks;
  for (std::uint64_t t = from; t < to; ++t) {
    if (schedule.due(t)) ticks.push_back(t);
  }
  return ticks;
}

TEST(SendSchedule, EveryTickByDefaultAndAtTheTickRate) {
  EXPECT_EQ(sent_ticks(SendSchedule(10, 0.0, 60.0), 10, 14),
            (std::vector<std::uint64_t>{10, 11, 12, 13}));
  EXPECT_EQ(sent_ticks(SendSchedule(10, 60.0, 60.0), 10, 14),
            (std::vector<std::uint64_t>{10, 11, 12, 13}));
  EXPECT_DOUBLE_EQ(SendSchedule(0, 0.0, 60.0).send_hz(60.0), 60.0);
}

TEST(SendSchedule, ExactRatiosSendOnEvenlySpacedTicks) {
  EXPECT_EQ(sent_ticks(SendSchedule(5, 30.0, 60.0), 5, 13),
            (std::vector<std::uint64_t>{5, 7, 9, 11}));
  EXPECT_EQ(sent_ticks(SendSchedule(0, 20.0, 60.0), 0, 10),
            (std::vector<std::uint64_t>{0, 3, 6, 9}));
}

TEST(SendSchedule, InexactRatiosAverageTheRequestedRateWithoutDrift) {
  // 25 of 60 Hz: over 60 s (3600 ticks) exactly 1500 frames, gaps of 2 or 3 ticks only.
  const std::vector<std::uint64_t> ticks = sent_ticks(SendSchedule(0, 25.0, 60.0), 0, 3600);
  ASSERT_EQ(ticks.size(), 1500u);
  for (std::size_t i = 1; i < ticks.size(); ++i) {
    const std::uint64_t gap = ticks[i] - ticks[i - 1];
    EXPECT_TRUE(gap == 2 || gap == 3) << gap;
  }
}

TEST(SendSchedule, SkippedTicksSendOnceAtTheNextAskedTick) {
  SendSchedule schedule(0, 30.0, 60.0);
  EXPECT_TRUE(schedule.due(0));
  // A server that skipped ticks 1..9 asks at 10: one frame, not a burst.
  EXPECT_TRUE(schedule.due(10));
  EXPECT_FALSE(schedule.due(11));
  EXPECT_TRUE(schedule.due(12));
}

TEST(SendSchedule, NothingBeforeTheFirstTick) {
  SendSchedule schedule(100, 0.0, 60.0);
  EXPECT_FALSE(schedule.due(99));
  EXPECT_TRUE(schedule.due(100));
}

}  // namespace
}  // namespace inbetween::server
