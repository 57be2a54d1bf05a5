// Event crossings: hand-computed cases for each loop mode and direction, and the property that
// makes "exactly once" hold: an interval's crossings are the concatenation of the crossings of
// any split of it into chained intervals.
#include "inbetween/clip_events.h"

#include <gtest/gtest.h>

#include <random>

namespace inbetween {
namespace {

Clip one_second_clip() {
  const std::vector<float> times = {0.0f, 1.0f}, values = {0, 0, 0, 1, 0, 0};
  Track track = Track::make(ValueType::kVec3, Interpolation::kLinear, times, values).value();
  std::vector<Channel> channels(1);
  channels[0].target = {0, TargetPath::kTranslation, ""};
  channels[0].track = std::move(track);
  return Clip::make("c", std::move(channels), 1).value();
}

// Events at 0 (start), 0.25, 0.25 ("b" after "a"), 1 (end).
std::vector<ClipEvent> events() {
  return make_clip_events({{0.25, "a"}, {1.0, "end"}, {0.0, "start"}, {0.25, "b"}},
                          one_second_clip())
      .value();
}

struct Crossed {
  std::string name;
  double at;
  bool operator==(const Crossed&) const = default;
};

std::vector<Crossed> crossed(LoopMode mode, double from, double to) {
  const std::vector<ClipEvent> e = events();
  std::vector<EventCrossing> out;
  EXPECT_TRUE(events_crossed(e, 0.0, 1.0, mode, from, to, out));
  std::vector<Crossed> named;
  for (const EventCrossing& c : out) named.push_back({e[c.event].name, c.playback_time_s});
  return named;
}

TEST(ClipEvents, AreCheckedAndSortedStably) {
  const std::vector<ClipEvent> e = events();
  ASSERT_EQ(e.size(), 4u);
  EXPECT_EQ(e[0].name, "start");
  EXPECT_EQ(e[1].name, "a");
  EXPECT_EQ(e[2].name, "b");
  EXPECT_EQ(e[3].name, "end");
  const Clip clip = one_second_clip();
  EXPECT_FALSE(make_clip_events({{1.5, "late"}}, clip).ok());
  EXPECT_FALSE(make_clip_events({{-0.5, "early"}}, clip).ok());
  EXPECT_FALSE(make_clip_events({{NAN, "never"}}, clip).ok());
  EXPECT_FALSE(make_clip_events({{0.5, ""}}, clip).ok());
  EXPECT_FALSE(make_clip_events({{0.5, std::string(257, 'x')}}, clip).ok());
}

TEST(ClipEvents, ForwardIntervalsAreHalfOpenAtTheirStart) {
  using V = std::vector<Crossed>;
  // (0, 0.25]: the start event was the previous frame's; both 0.25 events, in event order.
  EXPECT_EQ(crossed(LoopMode::kClamp, 0.0, 0.25), (V{{"a", 0.25}, {"b", 0.25}}));
  EXPECT_EQ(crossed(LoopMode::kClamp, -0.1, 0.1), (V{{"start", 0.0}}));
  EXPECT_EQ(crossed(LoopMode::kClamp, 0.25, 0.9), V{});
  // Clamp: beyond the end nothing more happens.
  EXPECT_EQ(crossed(LoopMode::kClamp, 0.9, 5.0), (V{{"end", 1.0}}));
}

TEST(ClipEvents, LoopsRepeatEveryDuration) {
  using V = std::vector<Crossed>;
  // 0.9 → 1.3 wraps: the end (1.0) and the next cycle's start (also 1.0), then a and b at 1.25.
  EXPECT_EQ(crossed(LoopMode::kLoop, 0.9, 1.3),
            (V{{"start", 1.0}, {"end", 1.0}, {"a", 1.25}, {"b", 1.25}}));
  // Two and a half cycles from 0.5: each event twice or three times, in time order.
  const V many = crossed(LoopMode::kLoop, 0.5, 3.0);
  EXPECT_EQ(many.size(), 10u);  // start and end at 1, 2 and 3; a and b at 1.25 and 2.25
  EXPECT_EQ(many.front(), (Crossed{"start", 1.0}));
  EXPECT_EQ(many.back(), (Crossed{"end", 3.0}));
  // Negative playback times loop too.
  EXPECT_EQ(crossed(LoopMode::kLoop, -0.8, -0.7), (V{{"a", -0.75}, {"b", -0.75}}));
}

TEST(ClipEvents, BackwardIntervalsAreHalfOpenAtTheirStartAndReportInTheOrderCrossed) {
  using V = std::vector<Crossed>;
  // Going back from 1.3 to 0.9: a and b at 1.25 first, then the wrap at 1.0.
  EXPECT_EQ(crossed(LoopMode::kLoop, 1.3, 0.9),
            (V{{"a", 1.25}, {"b", 1.25}, {"start", 1.0}, {"end", 1.0}}));
  // [0.25, 0.5): from 0.5 back to 0.25 reaches a and b; from 0.25 on they are not crossed again.
  EXPECT_EQ(crossed(LoopMode::kClamp, 0.5, 0.25), (V{{"a", 0.25}, {"b", 0.25}}));
  EXPECT_EQ(crossed(LoopMode::kClamp, 0.25, 0.1), V{});
}

TEST(ClipEvents, PingPongCrossesEachEventGoingAndComingButTurnsOnlyOnce) {
  using V = std::vector<Crossed>;
  // Forward to the end at 1.0, back down over 0.25 at 1.75, to the start at 2.0.
  EXPECT_EQ(crossed(LoopMode::kPingPong, 0.5, 2.0),
            (V{{"end", 1.0}, {"a", 1.75}, {"b", 1.75}, {"start", 2.0}}));
}

TEST(ClipEvents, ChainedIntervalsReportEveryCrossingExactlyOnce) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> step(0.0, 0.7), start(-3.0, 3.0);
  for (const LoopMode mode : {LoopMode::kClamp, LoopMode::kLoop, LoopMode::kPingPong}) {
    for (int trial = 0; trial < 200; ++trial) {
      const bool forward = trial % 2 == 0;
      const double from = start(rng);
      std::vector<double> times = {from};
      for (int k = 0; k < 12; ++k) times.push_back(times.back() + (forward ? 1 : -1) * step(rng));
      std::vector<Crossed> chained;
      for (std::size_t k = 1; k < times.size(); ++k) {
        const std::vector<Crossed> part = crossed(mode, times[k - 1], times[k]);
        chained.insert(chained.end(), part.begin(), part.end());
      }
      EXPECT_EQ(chained, crossed(mode, times.front(), times.back()))
          << to_string(mode) << " trial " << trial;
    }
  }
}

TEST(ClipEvents, ACapOnCrossingsIsReported) {
  const std::vector<ClipEvent> e = events();
  std::vector<EventCrossing> out;
  EXPECT_FALSE(events_crossed(e, 0.0, 1.0, LoopMode::kLoop, 0.0, 1000.0, out, 10));
  EXPECT_EQ(out.size(), 10u);
  EXPECT_TRUE(events_crossed(e, 0.0, 1.0, LoopMode::kLoop, 0.0, 1000.0, out, 4000));
  EXPECT_EQ(out.size(), 4000u);  // 1,000 cycles × 4 events
}

}  // namespace
}  // namespace inbetween
