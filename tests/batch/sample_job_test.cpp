// The batch sampler against the scalar reference evaluator, on every SIMD target: thousands of
// seeded random clips (every value type and interpolation, shared and per-track key times,
// uniform and not), times inside, on and around keys, outside the clip and many loops away,
// forward playback and random seeks with one context, and clips from 1 to 10,000 tracks.
#include "inbetween/batch/sample_job.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include "batch_test_support.h"
#include "random_clip.h"

namespace inbetween::batch {
namespace {

using testing::compare_pose;
using testing::kScale;
using testing::Rng;

class SampleJobTest : public testing::EveryTarget {};
INBETWEEN_EVERY_TARGET(SampleJobTest);

constexpr LoopMode kModes[] = {LoopMode::kClamp, LoopMode::kLoop, LoopMode::kPingPong};

// Samples asset at each time with one context (so cursors carry over from time to time) and
// compares every pose with the reference.
int check_sequence(const testing::RandomAsset& asset, const CompiledClip& compiled,
                   std::span<const double> times, LoopMode mode, const std::string& where) {
  SamplingContext context(compiled);
  std::vector<Transform> local(compiled.joint_count());
  std::vector<float> floats(compiled.float_count());
  Pose reference;
  int failures = 0;
  for (std::size_t i = 0; i < times.size() && failures == 0; ++i) {
    sample(compiled, context, times[i], mode, local, floats);
    reference::sample_clip(asset.clip, asset.skeleton, times[i], mode, reference);
    failures +=
        compare_pose(reference, local, floats,
                     where + " time " + std::to_string(times[i]) + " mode " + to_string(mode));
  }
  return failures;
}

// Times of a clip as playback and scrubbing reach them: forward, 60 frames a loop, over two
// loops, backward over one, random seeks around it, then forward again from 30 %.
std::vector<double> playback_and_seeks(Rng& rng, const Clip& clip) {
  const double start = clip.start_time();
  const double duration = std::max(1e-3, double(clip.duration()));
  std::vector<double> times;
  for (int f = 0; f < 120; ++f) times.push_back(start + f / 60.0 * duration);
  for (int f = 0; f < 30; ++f) times.push_back(start + duration * (1.0 - f / 29.0));
  for (int f = 0; f < 30; ++f)
    times.push_back(start + duration * testing::uniform(rng, -0.2f, 1.2f));
  for (int f = 0; f < 30; ++f) times.push_back(start + duration * (0.3 + f / 90.0));
  return times;
}

TEST_P(SampleJobTest, RandomClipsMatchTheReference) {
  Rng rng(20240601);
  const int clips = 2000 / kScale;
  int failures = 0;
  for (int c = 0; c < clips && failures == 0; ++c) {
    const testing::RandomAsset asset = testing::random_asset(rng);
    // Alternate the grid threshold so shared key times go through both the grid and the
    // per-track-cursor paths.
    CompileOptions options;
    options.min_grid_tracks = c % 3 == 0 ? 1 : c % 3 == 1 ? 4 : 16;
    auto compiled = CompiledClip::compile(asset.clip, asset.skeleton, options);
    ASSERT_TRUE(compiled.ok()) << compiled.error().message;
    const LoopMode mode = kModes[c % 3];
    const std::vector<double> times = testing::probe_times(rng, asset.clip, 12);
    failures += check_sequence(asset, **compiled, times, mode, "clip " + std::to_string(c));
  }
}

TEST_P(SampleJobTest, ForwardPlaybackBackwardPlaybackAndSeeksShareOneContext) {
  Rng rng(7);
  for (int c = 0; c < 200 / kScale; ++c) {
    testing::RandomClipOptions options;
    options.max_keys = 40;
    const testing::RandomAsset asset = testing::random_asset(rng, options);
    auto compiled = CompiledClip::compile(asset.clip, asset.skeleton);
    ASSERT_TRUE(compiled.ok());
    const std::vector<double> times = playback_and_seeks(rng, asset.clip);
    ASSERT_EQ(check_sequence(asset, **compiled, times, kModes[c % 3], "clip " + std::to_string(c)),
              0);
  }
}

TEST_P(SampleJobTest, ManyTracksInOneClip) {
  // From 1 to 10,000 tracks: single-track clips, then clips of about 300, 3,000 and 10,000.
  Rng rng(99);
  for (const int joints : {1, 100, 1000, 3334}) {
    testing::RandomClipOptions options;
    options.min_joints = options.max_joints = joints;
    options.max_keys = 20;
    options.channel_chance = joints == 1 ? 0.34 : 1.0;
    const testing::RandomAsset asset = testing::random_asset(rng, options);
    auto compiled = CompiledClip::compile(asset.clip, asset.skeleton);
    ASSERT_TRUE(compiled.ok());
    const std::vector<double> times =
        testing::probe_times(rng, asset.clip, joints > 1000 ? 4 / kScale + 1 : 8);
    ASSERT_EQ(check_sequence(asset, **compiled, times, LoopMode::kLoop,
                             std::to_string(asset.clip.channels().size()) + " tracks"),
              0);
  }
}

TEST_P(SampleJobTest, TracksWithKeyTimesOfTheirOwnStoredKeyAfterKeyMatchTheReference) {
  // 64 joints whose translation, rotation and scale each have their own 24 to 30 key times: full
  // per-track-cursor blocks of lanes with about as many keys, which are stored key after key
  // (the lanes side by side, the shorter lanes padded). Linear, cubic and step blocks; playback
  // and seeks.
  Rng rng(1024);
  const int joints = 64;
  const Skeleton skeleton = testing::tree_skeleton(joints);
  std::vector<Channel> channels;
  for (int j = 0; j < joints; ++j) {
    const Interpolation interpolation = j < 32   ? Interpolation::kLinear
                                        : j < 48 ? Interpolation::kCubic
                                                 : Interpolation::kStep;
    for (TargetPath path : {TargetPath::kTranslation, TargetPath::kRotation, TargetPath::kScale}) {
      const bool quat = path == TargetPath::kRotation;
      Channel c;
      c.target = {j, path, ""};
      c.track = testing::random_track(
          rng, quat ? ValueType::kQuat : ValueType::kVec3, quat ? 4 : 3, interpolation,
          testing::random_times(rng, testing::uniform_int(rng, 24, 30)));
      channels.push_back(std::move(c));
    }
  }
  const testing::RandomAsset asset{skeleton, *Clip::make("own times", std::move(channels), joints)};
  auto compiled = CompiledClip::compile(asset.clip, asset.skeleton);
  ASSERT_TRUE(compiled.ok());
  // The padding is at most a quarter of the records.
  const KeyStorage storage = (*compiled)->storage();
  EXPECT_LE(4 * storage.bytes, 5 * storage.raw_float_bytes);
  const std::vector<double> times = playback_and_seeks(rng, asset.clip);
  for (const LoopMode mode : kModes) {
    ASSERT_EQ(check_sequence(asset, **compiled, times, mode, "own times"), 0);
  }
}

// A rotation track between two keys at a given angle apart, and the SLERP of the pair.
struct KeyPair {
  Skeleton skeleton;
  Clip clip;
};

KeyPair rotation_pair(const glm::quat& a, const glm::quat& b, Interpolation interpolation) {
  const std::vector<float> times = {0.0f, 1.0f};
  const std::vector<float> values = {a.x, a.y, a.z, a.w, b.x, b.y, b.z, b.w};
  Channel c;
  c.target = {0, TargetPath::kRotation, ""};
  c.track = *Track::make(ValueType::kQuat, interpolation, times, values);
  std::vector<Channel> channels;
  channels.push_back(std::move(c));
  return {*Skeleton::make({"j"}, {kNoParent}, {Transform{}}),
          *Clip::make("pair", std::move(channels), 1)};
}

TEST_P(SampleJobTest, SlerpIsExactEvenForKeys180DegreesApart) {
  // Keys 180° apart (quaternion dot 0), just under and over (dot ±1e-4: the reference flips the
  // second key for the negative one), 179°, 90°, 1e-3 rad and the same rotation negated, at
  // 1001 parameters each; every component within 5e-5 of the double-precision reference.
  Rng rng(3);
  for (int trial = 0; trial < 50; ++trial) {
    const glm::quat a = testing::random_rotation(rng);
    const glm::vec3 axis =
        glm::normalize(glm::vec3(testing::uniform(rng, -1, 1), testing::uniform(rng, -1, 1), 1.0f));
    for (const double angle :
         {std::numbers::pi, std::numbers::pi - 2e-4, std::numbers::pi + 2e-4,
          std::numbers::pi * 179 / 180, std::numbers::pi / 2, 1e-3, 2 * std::numbers::pi}) {
      const glm::quat b = a * glm::angleAxis(float(angle), axis);
      for (Interpolation mode : {Interpolation::kLinear, Interpolation::kNlerp}) {
        const KeyPair pair = rotation_pair(a, b, mode);
        auto compiled = CompiledClip::compile(pair.clip, pair.skeleton);
        ASSERT_TRUE(compiled.ok());
        std::vector<double> times;
        for (int i = 0; i <= 1000; ++i) times.push_back(i / 1000.0);
        testing::RandomAsset asset{pair.skeleton, pair.clip};
        ASSERT_EQ(check_sequence(asset, **compiled, times, LoopMode::kClamp,
                                 "angle " + std::to_string(angle)),
                  0);
      }
    }
  }
}

// The rotation angle between two unit quaternions, in degrees: the 4D angle between them (or
// between one and the other negated, the same rotation), doubled. atan2 of the chord lengths stays
// accurate for tiny angles, where acos of the dot product would lose half the digits.
double angle_deg(const glm::quat& p, const glm::quat& q) {
  const glm::dvec4 a = glm::normalize(glm::dvec4(p.x, p.y, p.z, p.w));
  glm::dvec4 b = glm::normalize(glm::dvec4(q.x, q.y, q.z, q.w));
  if (glm::dot(a, b) < 0.0) b = -b;
  const double half = 2.0 * std::atan2(glm::length(a - b), glm::length(a + b));
  return 2.0 * half * 180.0 / std::numbers::pi;
}

TEST_P(SampleJobTest, NlerpBlendMatchesTheReferenceNlerpAndItsDocumentedError) {
  // RotationBlend::kNlerp samples kLinear rotation tracks as the reference samples kNlerp ones;
  // its worst error against SLERP over a segment is what sample_job.h documents.
  Rng rng(11);
  const struct {
    double apart_deg;
    double documented_max_deg;
  } kDocumented[] = {{10, 0.0012}, {45, 0.11}, {90, 0.92}, {120, 2.23}, {180, 8.15}};
  for (const auto& row : kDocumented) {
    const glm::quat a = testing::random_rotation(rng);
    const glm::quat b = a * glm::angleAxis(float(row.apart_deg * std::numbers::pi / 180),
                                           glm::normalize(glm::vec3(1, 2, 3)));
    const KeyPair slerp_pair = rotation_pair(a, b, Interpolation::kLinear);
    const KeyPair nlerp_pair = rotation_pair(a, b, Interpolation::kNlerp);
    auto compiled = CompiledClip::compile(slerp_pair.clip, slerp_pair.skeleton);
    ASSERT_TRUE(compiled.ok());
    SamplingContext context(**compiled);
    std::vector<Transform> fast(1), exact(1);
    Pose nlerp_reference;
    double worst = 0.0;
    for (int i = 0; i <= 2000; ++i) {
      const double t = i / 2000.0;
      sample(**compiled, context, t, LoopMode::kClamp, fast, {}, RotationBlend::kNlerp);
      sample(**compiled, context, t, LoopMode::kClamp, exact, {}, RotationBlend::kSlerp);
      reference::sample_clip(nlerp_pair.clip, nlerp_pair.skeleton, t, LoopMode::kClamp,
                             nlerp_reference);
      for (int c = 0; c < 4; ++c) {
        ASSERT_NEAR(fast[0].rotation[c], nlerp_reference.local[0].rotation[c],
                    testing::kRotationTolerance);
      }
      worst = std::max(worst, angle_deg(fast[0].rotation, exact[0].rotation));
    }
    // The documented figure is rounded; float rounding adds about 0.005° near 0°.
    EXPECT_NEAR(worst, row.documented_max_deg, 0.01 + 0.01 * row.documented_max_deg)
        << row.apart_deg << "° apart";
  }
}

TEST_P(SampleJobTest, StepKeysTakeTheKeyAtItsExactTime) {
  const std::vector<float> times = {0.0f, 0.25f, 0.5f, 1.0f};
  const std::vector<float> values = {0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3};
  for (int shared = 0; shared < 2; ++shared) {
    std::vector<Channel> channels;
    // Four joints share the key times (a grid) or one joint has them alone (per-track cursor).
    const int joints = shared ? 4 : 1;
    for (int j = 0; j < joints; ++j) {
      Channel c;
      c.target = {j, TargetPath::kTranslation, ""};
      c.track = *Track::make(ValueType::kVec3, Interpolation::kStep, times, values);
      channels.push_back(std::move(c));
    }
    const Skeleton skeleton = *Skeleton::make(std::vector<std::string>{"a", "b", "c", "d"},
                                              {kNoParent, 0, 1, 2}, std::vector<Transform>(4));
    const Clip clip = *Clip::make("steps", std::move(channels), 4);
    auto compiled = CompiledClip::compile(clip, skeleton);
    ASSERT_TRUE(compiled.ok());
    SamplingContext context(**compiled);
    std::vector<Transform> local(4);
    // Hand-computed: at a key's exact time the value is that key; just before it, the previous.
    const struct {
      double t;
      float expected;
    } kCases[] = {{-1.0, 0}, {0.0, 0}, {0.2499999, 0}, {0.25, 1}, {0.4999, 1}, {0.5, 2},
                  {0.99, 2}, {1.0, 3}, {7.0, 3},       {0.25, 1}, {0.0, 0}};
    for (const auto& c : kCases) {
      sample(**compiled, context, c.t, LoopMode::kClamp, local, {});
      for (int j = 0; j < joints; ++j) {
        EXPECT_EQ(local[std::size_t(j)].translation.y, c.expected) << "t " << c.t << " joint " << j;
      }
    }
  }
}

TEST_P(SampleJobTest, UnanimatedFieldsKeepTheRestPose) {
  // Joint 0 has a rotation channel only, joint 1 none: everything else is the rest pose, exactly.
  Transform r0, r1;
  r0.translation = {1, 2, 3};
  r0.scale = {4, 5, 6};
  r1.translation = {-1, -2, -3};
  r1.rotation = glm::normalize(glm::quat(0.5f, 0.5f, -0.5f, 0.1f));
  r1.scale = {7, 8, 9};
  const Skeleton skeleton = *Skeleton::make({"a", "b"}, {kNoParent, 0}, {r0, r1});
  Channel c;
  c.target = {0, TargetPath::kRotation, ""};
  c.track = *Track::make(ValueType::kQuat, Interpolation::kLinear, std::vector<float>{0, 1},
                         std::vector<float>{0, 0, 0, 1, 0, 1, 0, 0});
  std::vector<Channel> channels;
  channels.push_back(std::move(c));
  const Clip clip = *Clip::make("rot", std::move(channels), 2);
  auto compiled = CompiledClip::compile(clip, skeleton);
  ASSERT_TRUE(compiled.ok());
  SamplingContext context(**compiled);
  std::vector<Transform> local(2);
  sample(**compiled, context, 0.5, LoopMode::kClamp, local, {});
  EXPECT_EQ(local[0].translation, r0.translation);
  EXPECT_EQ(local[0].scale, r0.scale);
  EXPECT_EQ(local[1].translation, r1.translation);
  EXPECT_EQ(local[1].rotation, r1.rotation);
  EXPECT_EQ(local[1].scale, r1.scale);
  // Halfway between identity and 180° about Y: 90° about Y.
  EXPECT_NEAR(local[0].rotation.y, std::sqrt(0.5f), 1e-6f);
  EXPECT_NEAR(local[0].rotation.w, std::sqrt(0.5f), 1e-6f);
}

// Float `steps` representable floats away from v (negative: below).
float ulps_away(float v, int steps) {
  for (int i = 0; i < std::abs(steps); ++i) {
    v = std::nextafter(v, steps > 0 ? std::numeric_limits<float>::infinity()
                                    : -std::numeric_limits<float>::infinity());
  }
  return v;
}

TEST_P(SampleJobTest, TranslationsAndScalesWithOnlyRoundingNoiseAreHeldAtTheirMidpoint) {
  // Joint 0: a translation whose keys differ by a few float steps (as exporters bake channels
  // that do not move) and a scale whose spread is just inside the default tolerance (1e-6,
  // relative above 1). Joint 1: a translation whose spread is just outside it.
  const Skeleton skeleton = *Skeleton::make({"a", "b"}, {kNoParent, 0}, {Transform{}, Transform{}});
  const std::vector<float> times{0.0f, 0.25f, 0.5f, 1.0f};
  auto vec3_channel = [&](std::int32_t joint, TargetPath path, std::vector<float> values) {
    Channel c;
    c.target = {joint, path, ""};
    c.track = *Track::make(ValueType::kVec3, Interpolation::kLinear, times, std::move(values));
    return c;
  };
  std::vector<Channel> channels;
  channels.push_back(vec3_channel(0, TargetPath::kTranslation,
                                  {0.25f, -3.5f, 0.0f,                                 //
                                   ulps_away(0.25f, 3), ulps_away(-3.5f, -2), 1e-8f,   //
                                   ulps_away(0.25f, -1), ulps_away(-3.5f, 1), -2e-8f,  //
                                   0.25f, -3.5f, 0.0f}));
  // Scale about 2: midpoint 2 + 0.5e-6, reach 1.9e-6 ≤ 1e-6 · 2.0000005.
  channels.push_back(vec3_channel(0, TargetPath::kScale,
                                  {2.0f - 1.4e-6f, 2.0f, 2.0f,  //
                                   2.0f, 2.0f, 2.0f,            //
                                   2.0f + 2.4e-6f, 2.0f, 2.0f,  //
                                   2.0f, 2.0f, 2.0f}));
  // About 0.1: a reach of 1.5e-6 is over the tolerance, so this one is sampled.
  channels.push_back(vec3_channel(1, TargetPath::kTranslation,
                                  {0.1f, 0.0f, 0.0f,          //
                                   0.1f + 3e-6f, 0.0f, 0.0f,  //
                                   0.1f, 0.0f, 0.0f,          //
                                   0.1f, 0.0f, 0.0f}));
  const Clip clip = *Clip::make("noise", std::move(channels), 2);
  auto held = CompiledClip::compile(clip, skeleton);
  CompileOptions exact_options;
  exact_options.static_tolerance = 0.0f;
  auto exact = CompiledClip::compile(clip, skeleton, exact_options);
  ASSERT_TRUE(held.ok() && exact.ok());

  const glm::vec3 mid_t{(double(ulps_away(0.25f, 3)) + ulps_away(0.25f, -1)) / 2,
                        (double(ulps_away(-3.5f, 1)) + ulps_away(-3.5f, -2)) / 2,
                        (double(1e-8f) + double(-2e-8f)) / 2};
  const glm::vec3 mid_s{float((double(2.0f - 1.4e-6f) + double(2.0f + 2.4e-6f)) / 2), 2.0f, 2.0f};
  SamplingContext held_context(**held), exact_context(**exact);
  std::vector<Transform> local(2), exact_local(2);
  Pose reference;
  bool joint1_moved = false;
  for (const double t : {0.0, 0.1, 0.25, 0.3, 0.5, 0.75, 1.0}) {
    const std::string where = "t " + std::to_string(t);
    sample(**held, held_context, t, LoopMode::kClamp, local, {});
    sample(**exact, exact_context, t, LoopMode::kClamp, exact_local, {});
    reference::sample_clip(clip, skeleton, t, LoopMode::kClamp, reference);
    // Held: the midpoint at every time, so within the tolerance of the reference.
    EXPECT_EQ(local[0].translation, mid_t) << where;
    EXPECT_EQ(local[0].scale, mid_s) << where;
    for (int c = 0; c < 3; ++c) {
      const float r_t = reference.local[0].translation[c], r_s = reference.local[0].scale[c];
      EXPECT_LE(std::abs(local[0].translation[c] - r_t), 1e-6f * std::max(1.0f, std::abs(r_t)))
          << where;
      EXPECT_LE(std::abs(local[0].scale[c] - r_s), 1e-6f * std::max(1.0f, std::abs(r_s))) << where;
      // Tolerance 0: sampled, to float rounding of the reference.
      EXPECT_NEAR(exact_local[0].translation[c], r_t, 5e-7f * std::max(1.0f, std::abs(r_t)))
          << where;
      EXPECT_NEAR(exact_local[0].scale[c], r_s, 5e-7f) << where;
      EXPECT_NEAR(local[1].translation[c], reference.local[1].translation[c], 2e-8f) << where;
    }
    joint1_moved |= local[1].translation.x != 0.1f;
  }
  EXPECT_TRUE(joint1_moved) << "the translation outside the tolerance must be sampled";
  // The held tracks cost 3 floats each instead of their keys.
  EXPECT_LT((*held)->storage().bytes, (*exact)->storage().bytes);
}

TEST_P(SampleJobTest, OneJobSamplesInstancesOfDifferentClips) {
  Rng rng(5);
  std::vector<testing::RandomAsset> assets;
  std::vector<std::shared_ptr<const CompiledClip>> compiled;
  for (int i = 0; i < 20; ++i) {
    assets.push_back(testing::random_asset(rng));
    compiled.push_back(*CompiledClip::compile(assets.back().clip, assets.back().skeleton));
  }
  std::vector<SamplingContext> contexts;
  std::vector<std::vector<Transform>> locals;
  std::vector<std::vector<float>> floats;
  std::vector<SampleInstance> instances;
  for (int i = 0; i < 60; ++i) {
    const std::size_t c = std::size_t(i) % compiled.size();
    contexts.emplace_back(*compiled[c]);
    locals.emplace_back(compiled[c]->joint_count());
    floats.emplace_back(compiled[c]->float_count());
  }
  std::vector<double> times;
  for (int i = 0; i < 60; ++i) {
    const std::size_t c = std::size_t(i) % compiled.size();
    times.push_back(testing::uniform(rng, -1.0f, 3.0f));
    instances.push_back({compiled[c].get(), &contexts[std::size_t(i)], times.back(), kModes[i % 3],
                         locals[std::size_t(i)], floats[std::size_t(i)]});
  }
  const SampleJob job{instances};
  ASSERT_TRUE(job.validate().ok());
  job.run();
  for (int i = 0; i < 60; ++i) {
    const std::size_t c = std::size_t(i) % compiled.size();
    Pose pose;
    reference::sample_clip(assets[c].clip, assets[c].skeleton, times[std::size_t(i)], kModes[i % 3],
                           pose);
    EXPECT_EQ(compare_pose(pose, locals[std::size_t(i)], floats[std::size_t(i)],
                           "instance " + std::to_string(i)),
              0);
  }
}

TEST_P(SampleJobTest, AContextMovesBetweenClipsWithoutPrepare) {
  // One context, prepared for a big clip, then used for two smaller clips in turn: each run sees
  // the context belonged to another clip and drops its cursors and cached keys (per-track
  // cursors only: every track has its own key times here).
  Rng rng(41);
  testing::RandomClipOptions big_options;
  big_options.min_joints = big_options.max_joints = 30;
  big_options.channel_chance = 1.0;
  testing::RandomClipOptions small_options;
  small_options.min_joints = small_options.max_joints = 6;
  small_options.channel_chance = 1.0;
  CompileOptions per_track;
  per_track.min_grid_tracks = 16;
  const testing::RandomAsset big = testing::random_asset(rng, big_options);
  const testing::RandomAsset a = testing::random_asset(rng, small_options);
  const testing::RandomAsset b = testing::random_asset(rng, small_options);
  auto big_clip = *CompiledClip::compile(big.clip, big.skeleton, per_track);
  auto a_clip = *CompiledClip::compile(a.clip, a.skeleton, per_track);
  auto b_clip = *CompiledClip::compile(b.clip, b.skeleton, per_track);
  SamplingContext context(*big_clip);
  ASSERT_TRUE(context.fits(*a_clip) && context.fits(*b_clip));
  std::vector<Transform> local(6);
  std::vector<float> floats(std::max(a_clip->float_count(), b_clip->float_count()));
  Pose pose;
  for (int i = 0; i < 40; ++i) {
    const testing::RandomAsset& asset = i % 2 ? b : a;
    const CompiledClip& clip = i % 2 ? *b_clip : *a_clip;
    const double t = 0.05 * i;
    sample(clip, context, t, LoopMode::kLoop, local,
           std::span<float>(floats).first(clip.float_count()));
    reference::sample_clip(asset.clip, asset.skeleton, t, LoopMode::kLoop, pose);
    ASSERT_EQ(compare_pose(pose, local, floats, "run " + std::to_string(i)), 0);
  }
}

TEST_P(SampleJobTest, KeptOutputsGetTheRestPoseOnceAnOutput) {
  // Outputs::kKept: the fields no channel animates are written by the first run of a clip into
  // an output, and then left alone, until the output, the clip or the context's preparation
  // changes. A field poisoned between runs shows which runs wrote it.
  Rng rng(77);
  testing::RandomClipOptions options;
  options.min_joints = options.max_joints = 8;
  options.channel_chance = 0.5;
  testing::RandomAsset asset = testing::random_asset(rng, options);
  std::vector<bool> translated(8, false);
  for (const Channel& channel : asset.clip.channels()) {
    if (channel.target.path == TargetPath::kTranslation) {
      translated[std::size_t(channel.target.joint)] = true;
    }
  }
  const auto still = std::find(translated.begin(), translated.end(), false);
  ASSERT_NE(still, translated.end()) << "every joint translated: the seed needs changing";
  const std::size_t j = std::size_t(still - translated.begin());
  auto clip = *CompiledClip::compile(asset.clip, asset.skeleton);
  SamplingContext context(*clip);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const Transform poison{glm::vec3(nan), glm::quat(nan, nan, nan, nan), glm::vec3(nan)};
  std::vector<Transform> local(8, poison), other(8, poison);
  std::vector<float> floats(clip->float_count());
  Pose pose;
  auto run = [&](std::vector<Transform>& out, double t, Outputs outputs) {
    const SampleInstance instance{clip.get(), &context, t, LoopMode::kLoop, out, floats};
    SampleJob{std::span<const SampleInstance>(&instance, 1), RotationBlend::kSlerp, outputs}.run();
    reference::sample_clip(asset.clip, asset.skeleton, t, LoopMode::kLoop, pose);
  };
  const glm::vec3 moved(1e6f, -2e6f, 3e6f);
  // The first run into an output writes every field.
  run(local, 0.1, Outputs::kKept);
  ASSERT_EQ(compare_pose(pose, local, floats, "first run"), 0);
  // Later runs into it sample the animated fields and leave the others as they are.
  local[j].translation = moved;
  run(local, 0.7, Outputs::kKept);
  EXPECT_EQ(local[j].translation, moved);
  local[j].translation = pose.local[j].translation;
  EXPECT_EQ(compare_pose(pose, local, floats, "second run"), 0);
  // Another output gets every field; so does the first one again after it.
  run(other, 0.8, Outputs::kKept);
  EXPECT_EQ(compare_pose(pose, other, floats, "another output"), 0);
  local[j].translation = moved;
  run(local, 0.9, Outputs::kKept);
  EXPECT_EQ(compare_pose(pose, local, floats, "back to the first output"), 0);
  // prepare() forgets which output was written; Outputs::kRewritten writes every field always.
  local[j].translation = moved;
  context.prepare(*clip);
  run(local, 1.0, Outputs::kKept);
  EXPECT_EQ(compare_pose(pose, local, floats, "after prepare"), 0);
  local[j].translation = moved;
  run(local, 1.1, Outputs::kRewritten);
  EXPECT_EQ(compare_pose(pose, local, floats, "rewritten"), 0);
}

TEST(SampleJobValidate, NamesTheInstanceAndTheProblem) {
  Rng rng(1);
  testing::RandomClipOptions options;
  options.min_joints = 3;
  options.channel_chance = 1.0;
  const testing::RandomAsset asset = testing::random_asset(rng, options);
  auto compiled = *CompiledClip::compile(asset.clip, asset.skeleton);
  SamplingContext context(*compiled);
  SamplingContext empty;
  std::vector<Transform> local(compiled->joint_count());
  std::vector<Transform> short_local(compiled->joint_count() - 1);
  std::vector<float> floats(compiled->float_count());
  const SampleInstance good{compiled.get(), &context, 0.5, LoopMode::kLoop, local, floats};
  auto error_of = [&](SampleInstance bad) {
    const SampleInstance list[] = {good, bad};
    const Status s = SampleJob{list}.validate();
    return s.ok() ? std::string("ok") : s.error().message;
  };
  EXPECT_TRUE(SampleJob{std::span<const SampleInstance>(&good, 1)}.validate().ok());
  SampleInstance bad = good;
  bad.clip = nullptr;
  EXPECT_EQ(error_of(bad), "sample instance 1: no clip");
  bad = good;
  bad.context = nullptr;
  EXPECT_NE(error_of(bad).find("instance 1 (clip 'random'): no context"), std::string::npos);
  // Every channel needs a cursor of some kind, so a context never prepared has no room.
  ASSERT_FALSE(empty.fits(*compiled));
  bad = good;
  bad.context = &empty;
  EXPECT_NE(error_of(bad).find("not prepared"), std::string::npos);
  bad = good;
  bad.local = short_local;
  EXPECT_NE(error_of(bad).find("local has room for"), std::string::npos);
  bad = good;
  bad.time_s = std::nan("");
  EXPECT_NE(error_of(bad).find("not finite"), std::string::npos);
}

}  // namespace
}  // namespace inbetween::batch
