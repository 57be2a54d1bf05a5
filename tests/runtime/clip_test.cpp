// Clip validation, the clip time line, and time mapping for clamp, loop and ping-pong against
// brute-force references that walk the time line period by period.
#include "inbetween/clip.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "test_util.h"

namespace inbetween {
namespace {

using test::fails_with;
using test::Random;

Track track_of(ValueType type, std::vector<float> times, int components = 0) {
  const int c = components ? components : components_of(type);
  std::vector<float> values(times.size() * std::size_t(c), 0.0f);
  if (type == ValueType::kQuat) {
    for (std::size_t k = 0; k < times.size(); ++k) values[k * 4 + 3] = 1.0f;
  }
  Result<Track> track = Track::make(type, Interpolation::kLinear, times, values, components);
  EXPECT_TRUE(track.ok()) << track.error().message;
  return std::move(track).value();
}

Channel channel(std::int32_t joint, TargetPath path, Track track, std::string property = {}) {
  return Channel{{joint, path, std::move(property)}, std::move(track)};
}

std::vector<Channel> one(Channel c) {
  std::vector<Channel> v;
  v.push_back(std::move(c));
  return v;
}

TEST(ClipValidation, JointOutOfRange) {
  for (std::int32_t joint : {-1, 3, 100}) {
    const Result<Clip> clip = Clip::make(
        "Walk", one(channel(joint, TargetPath::kTranslation, track_of(ValueType::kVec3, {0, 1}))),
        3);
    EXPECT_TRUE(fails_with(clip, "clip 'Walk': channel 0: joint " + std::to_string(joint) +
                                     " is out of range for 3 joints"));
  }
}

TEST(ClipValidation, ValueTypeMustFitThePath) {
  struct Case {
    TargetPath path;
    ValueType type;
    int components;
    const char* message;
  } cases[] = {
      {TargetPath::kTranslation, ValueType::kQuat, 0,
       "a quat track with 4 components cannot drive translation"},
      {TargetPath::kScale, ValueType::kVec4, 0,
       "a vec4 track with 4 components cannot drive scale"},
      {TargetPath::kRotation, ValueType::kVec3, 0,
       "a vec3 track with 3 components cannot drive rotation"},
      {TargetPath::kRotation, ValueType::kVec4, 0, "cannot drive rotation"},
      {TargetPath::kWeights, ValueType::kVec3, 0,
       "a vec3 track with 3 components cannot drive weights"},
      {TargetPath::kProperty, ValueType::kFloat, 2,
       "a float track with 2 components cannot drive property"},
      {TargetPath::kProperty, ValueType::kVec2, 0, "cannot drive property"},
  };
  for (const Case& c : cases) {
    const Result<Clip> clip =
        Clip::make("c", one(channel(0, c.path, track_of(c.type, {0, 1}, c.components), "p")), 1);
    EXPECT_TRUE(fails_with(clip, c.message)) << to_string(c.path);
  }
  // The fitting types are accepted, and weights take any count.
  std::vector<Channel> ok;
  ok.push_back(channel(0, TargetPath::kTranslation, track_of(ValueType::kVec3, {0, 1})));
  ok.push_back(channel(0, TargetPath::kRotation, track_of(ValueType::kQuat, {0, 1})));
  ok.push_back(channel(0, TargetPath::kScale, track_of(ValueType::kVec3, {0, 1})));
  ok.push_back(channel(0, TargetPath::kWeights, track_of(ValueType::kFloat, {0, 1}, 7)));
  ok.push_back(channel(0, TargetPath::kProperty, track_of(ValueType::kFloat, {0, 1}), "a"));
  const Result<Clip> clip = Clip::make("ok", std::move(ok), 1);
  ASSERT_TRUE(clip.ok()) << clip.error().message;
  EXPECT_EQ(clip->float_count(), 8u);
}

TEST(ClipValidation, EmptyTrackIsRefused) {
  const Result<Clip> clip = Clip::make("c", one(channel(0, TargetPath::kTranslation, Track{})), 1);
  EXPECT_TRUE(fails_with(clip, "channel 0: the track has no keys"));
}

TEST(ClipValidation, DuplicateTargetIsRefused) {
  std::vector<Channel> channels;
  channels.push_back(channel(1, TargetPath::kRotation, track_of(ValueType::kQuat, {0, 1})));
  channels.push_back(channel(0, TargetPath::kRotation, track_of(ValueType::kQuat, {0, 1})));
  channels.push_back(channel(1, TargetPath::kRotation, track_of(ValueType::kQuat, {0, 2})));
  EXPECT_TRUE(fails_with(Clip::make("Run", std::move(channels), 2),
                         "clip 'Run': channels 0 and 2 both drive joint 1 rotation"));
}

TEST(ClipValidation, DuplicateFoundAmongManyChannels) {
  // 20,000 distinct targets (a hostile file may hold that many), then one repeated at the end.
  const std::int32_t joints = 10000;
  std::vector<Channel> channels;
  const Track t = track_of(ValueType::kVec3, {0, 1});
  for (std::int32_t j = joints - 1; j >= 0; --j) {
    channels.push_back(channel(j, TargetPath::kTranslation, t));
    channels.push_back(channel(j, TargetPath::kScale, t));
  }
  std::vector<Channel> distinct = channels;
  EXPECT_TRUE(Clip::make("Many", std::move(distinct), joints).ok());
  channels.push_back(channel(123, TargetPath::kScale, t));
  EXPECT_TRUE(fails_with(Clip::make("Many", std::move(channels), joints),
                         "channels " + std::to_string(2 * (joints - 1 - 123) + 1) + " and " +
                             std::to_string(2 * joints) + " both drive joint 123 scale"));
}

TEST(ClipValidation, StrayPropertyNameDoesNotHideADuplicate) {
  // The name means nothing on a translation channel, so these two drive the same target.
  std::vector<Channel> channels;
  channels.push_back(channel(0, TargetPath::kTranslation, track_of(ValueType::kVec3, {0, 1}), "x"));
  channels.push_back(channel(0, TargetPath::kTranslation, track_of(ValueType::kVec3, {0, 1}), "y"));
  EXPECT_TRUE(fails_with(Clip::make("c", std::move(channels), 1), "both drive joint 0"));
}

TEST(ClipValidation, PropertiesAreTargetsByName) {
  std::vector<Channel> distinct;
  distinct.push_back(channel(0, TargetPath::kProperty, track_of(ValueType::kFloat, {0, 1}), "a"));
  distinct.push_back(channel(0, TargetPath::kProperty, track_of(ValueType::kFloat, {0, 1}), "b"));
  EXPECT_TRUE(Clip::make("c", std::move(distinct), 1).ok());
  std::vector<Channel> same;
  same.push_back(channel(0, TargetPath::kProperty, track_of(ValueType::kFloat, {0, 1}), "a"));
  same.push_back(channel(0, TargetPath::kProperty, track_of(ValueType::kFloat, {0, 1}), "a"));
  EXPECT_TRUE(fails_with(Clip::make("c", std::move(same), 1), "both drive joint 0 property"));
}

TEST(ClipValidation, PropertyWithoutNameIsRefused) {
  const Result<Clip> clip = Clip::make(
      "c", one(channel(0, TargetPath::kProperty, track_of(ValueType::kFloat, {0, 1}))), 1);
  EXPECT_TRUE(fails_with(clip, "a property channel needs a property name"));
}

TEST(ClipTimeLine, StartsAtZeroOrTheFirstKeyAndEndsAtTheLastKey) {
  std::vector<Channel> late;
  late.push_back(channel(0, TargetPath::kTranslation, track_of(ValueType::kVec3, {0.5f, 2.0f})));
  late.push_back(channel(1, TargetPath::kTranslation, track_of(ValueType::kVec3, {1.0f, 3.5f})));
  const Result<Clip> a = Clip::make("late", std::move(late), 2);
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(a->start_time(), 0.0f);  // played from 0, as glTF viewers do
  EXPECT_EQ(a->end_time(), 3.5f);
  EXPECT_EQ(a->duration(), 3.5f);
  EXPECT_EQ(a->name(), "late");

  std::vector<Channel> early;
  early.push_back(channel(0, TargetPath::kTranslation, track_of(ValueType::kVec3, {-1.5f, 1.0f})));
  early.push_back(channel(1, TargetPath::kTranslation, track_of(ValueType::kVec3, {-0.5f, 0.25f})));
  const Result<Clip> b = Clip::make("early", std::move(early), 2);
  ASSERT_TRUE(b.ok());
  EXPECT_EQ(b->start_time(), -1.5f);
  EXPECT_EQ(b->end_time(), 1.0f);
  EXPECT_EQ(b->duration(), 2.5f);

  // Entirely before 0: [first key, last key], not stretched to 0.
  const Result<Clip> c = Clip::make(
      "negative",
      one(channel(0, TargetPath::kTranslation, track_of(ValueType::kVec3, {-3.0f, -1.0f}))), 1);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->start_time(), -3.0f);
  EXPECT_EQ(c->end_time(), -1.0f);

  const Result<Clip> empty = Clip::make("empty", {}, 0);
  ASSERT_TRUE(empty.ok());
  EXPECT_EQ(empty->duration(), 0.0f);
  EXPECT_EQ(empty->float_count(), 0u);

  const Result<Clip> single = Clip::make(
      "pose", one(channel(0, TargetPath::kTranslation, track_of(ValueType::kVec3, {0.0f}))), 1);
  ASSERT_TRUE(single.ok());
  EXPECT_EQ(single->duration(), 0.0f);
}

TEST(ClipNames, LoopModesAndPaths) {
  EXPECT_STREQ(to_string(LoopMode::kClamp), "clamp");
  EXPECT_STREQ(to_string(LoopMode::kLoop), "loop");
  EXPECT_STREQ(to_string(LoopMode::kPingPong), "pingpong");
  for (LoopMode m : {LoopMode::kClamp, LoopMode::kLoop, LoopMode::kPingPong}) {
    const Result<LoopMode> parsed = parse_loop_mode(to_string(m));
    ASSERT_TRUE(parsed.ok());
    EXPECT_EQ(*parsed, m);
  }
  EXPECT_TRUE(fails_with(parse_loop_mode("bounce"), "unknown loop mode 'bounce'"));
  EXPECT_TRUE(fails_with(parse_loop_mode(""), "expected clamp, loop or pingpong"));
  EXPECT_STREQ(to_string(TargetPath::kTranslation), "translation");
  EXPECT_STREQ(to_string(TargetPath::kRotation), "rotation");
  EXPECT_STREQ(to_string(TargetPath::kScale), "scale");
  EXPECT_STREQ(to_string(TargetPath::kWeights), "weights");
  EXPECT_STREQ(to_string(TargetPath::kProperty), "property");
}

// Brute-force references: step whole periods towards the clip, one at a time.
double loop_reference(double t, double start, double d) {
  double x = t - start;
  while (x < 0) x += d;
  while (x >= d) x -= d;
  return start + x;
}
double pingpong_reference(double t, double start, double d) {
  // Forward on [0, d], backward on [d, 2d], repeating; before the start the motion mirrors (the
  // clip played backwards from its start is the clip played forwards).
  double x = t - start;
  bool forward = true;
  while (x < 0) {
    x += d;
    forward = !forward;
  }
  while (x > d) {
    x -= d;
    forward = !forward;
  }
  return start + (forward ? x : d - x);
}

TEST(MapTime, ClampHoldsTheEnds) {
  EXPECT_EQ(map_time(-5.0, 0.0, 2.0, LoopMode::kClamp), 0.0);
  EXPECT_EQ(map_time(0.75, 0.0, 2.0, LoopMode::kClamp), 0.75);
  EXPECT_EQ(map_time(2.0, 0.0, 2.0, LoopMode::kClamp), 2.0);
  EXPECT_EQ(map_time(9.0, 0.0, 2.0, LoopMode::kClamp), 2.0);
  EXPECT_EQ(map_time(-2.0, -1.5, 2.5, LoopMode::kClamp), -1.5);
  EXPECT_EQ(map_time(-1.0, -1.5, 2.5, LoopMode::kClamp), -1.0);
  EXPECT_EQ(map_time(1.5, -1.5, 2.5, LoopMode::kClamp), 1.0);
}

TEST(MapTime, LoopHandCases) {
  // Clip [0, 2]: end + x plays like start + x, before 0 too.
  EXPECT_EQ(map_time(0.5, 0.0, 2.0, LoopMode::kLoop), 0.5);
  EXPECT_EQ(map_time(2.5, 0.0, 2.0, LoopMode::kLoop), 0.5);
  EXPECT_EQ(map_time(-0.5, 0.0, 2.0, LoopMode::kLoop), 1.5);
  EXPECT_EQ(map_time(-4.25, 0.0, 2.0, LoopMode::kLoop), 1.75);
  // Exact multiples of the duration land on the start (the loop is periodic, [start, end)).
  for (int n : {-3, -1, 1, 2, 10}) {
    EXPECT_EQ(map_time(2.0 * n, 0.0, 2.0, LoopMode::kLoop), 0.0) << n;
  }
  // Clip [−1.5, 1]: times are relative to its start.
  EXPECT_EQ(map_time(1.25, -1.5, 2.5, LoopMode::kLoop), -1.25);
  EXPECT_EQ(map_time(-2.0, -1.5, 2.5, LoopMode::kLoop), 0.5);
  EXPECT_EQ(map_time(-1.5 + 5.0, -1.5, 2.5, LoopMode::kLoop), -1.5);
}

TEST(MapTime, PingPongHandCases) {
  // Clip [0, 2]: forward 0 → 2, back 2 → 4, forward again from 4.
  EXPECT_EQ(map_time(0.5, 0.0, 2.0, LoopMode::kPingPong), 0.5);
  EXPECT_EQ(map_time(2.5, 0.0, 2.0, LoopMode::kPingPong), 1.5);
  EXPECT_EQ(map_time(3.75, 0.0, 2.0, LoopMode::kPingPong), 0.25);
  EXPECT_EQ(map_time(4.5, 0.0, 2.0, LoopMode::kPingPong), 0.5);
  EXPECT_EQ(map_time(-0.5, 0.0, 2.0, LoopMode::kPingPong), 0.5);
  EXPECT_EQ(map_time(-2.5, 0.0, 2.0, LoopMode::kPingPong), 1.5);
  // Even multiples of the duration are the start, odd multiples the end.
  for (int n : {-4, -2, 0, 2, 6}) EXPECT_EQ(map_time(2.0 * n, 0.0, 2.0, LoopMode::kPingPong), 0.0);
  for (int n : {-3, -1, 1, 3, 7}) EXPECT_EQ(map_time(2.0 * n, 0.0, 2.0, LoopMode::kPingPong), 2.0);
  // Clip [1, 3] (started late, say): relative to its start.
  EXPECT_EQ(map_time(3.5, 1.0, 2.0, LoopMode::kPingPong), 2.5);
  EXPECT_EQ(map_time(0.0, 1.0, 2.0, LoopMode::kPingPong), 2.0);
}

TEST(MapTime, MatchesBruteForceOnExactlyRepresentableTimes) {
  // Times on a 1/64 s grid and durations of whole 1/8 s make every step of the brute force
  // exact, so the two must agree to the last bit.
  Random rng(300);
  for (int i = 0; i < 5000; ++i) {
    const double start = rng.integer(-64, 64) / 16.0;
    const double d = rng.integer(1, 40) / 8.0;
    const double t = rng.integer(-64 * 40, 64 * 40) / 64.0;
    EXPECT_EQ(map_time(t, start, d, LoopMode::kLoop), loop_reference(t, start, d))
        << "t " << t << " start " << start << " d " << d;
    EXPECT_EQ(map_time(t, start, d, LoopMode::kPingPong), pingpong_reference(t, start, d))
        << "t " << t << " start " << start << " d " << d;
    EXPECT_EQ(map_time(t, start, d, LoopMode::kClamp), std::min(std::max(t, start), start + d));
  }
}

TEST(MapTime, StaysOnTheTimeLineForArbitraryTimes) {
  Random rng(301);
  for (int i = 0; i < 5000; ++i) {
    const double start = rng.uniform(-5, 5);
    const double d = rng.uniform(0.01, 10);
    const double t = rng.uniform(-1e4, 1e4);
    for (LoopMode m : {LoopMode::kClamp, LoopMode::kLoop, LoopMode::kPingPong}) {
      const double u = map_time(t, start, d, m);
      EXPECT_GE(u, start) << to_string(m);
      EXPECT_LE(u, start + d) << to_string(m);
    }
    // Loop: shifting by whole periods changes nothing (to rounding of the shift itself).
    const double u = map_time(t, start, d, LoopMode::kLoop);
    const double shifted = map_time(t + 3 * d, start, d, LoopMode::kLoop);
    const double diff = std::remainder(shifted - u, d);  // 0 or a wrap across the seam
    EXPECT_NEAR(diff, 0.0, 1e-9);
    // Ping-pong is the same function mirrored about the start, and with period 2d.
    EXPECT_NEAR(map_time(start - (t - start), start, d, LoopMode::kPingPong),
                map_time(t, start, d, LoopMode::kPingPong), 1e-9);
    EXPECT_NEAR(map_time(t + 2 * d, start, d, LoopMode::kPingPong),
                map_time(t, start, d, LoopMode::kPingPong), 1e-9);
  }
}

TEST(MapTime, ZeroDurationMapsEverythingToStart) {
  for (LoopMode m : {LoopMode::kClamp, LoopMode::kLoop, LoopMode::kPingPong}) {
    for (double t : {-1e9, -1.0, 0.0, 0.5, 1.0, 1e9}) {
      EXPECT_EQ(map_time(t, 0.5, 0.0, m), 0.5) << to_string(m) << " " << t;
    }
  }
}

}  // namespace
}  // namespace inbetween
