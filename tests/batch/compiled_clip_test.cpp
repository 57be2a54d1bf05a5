// CompiledClip: what compile() accepts and refuses, its metadata, and key storage against the
// raw float keys.
#include "inbetween/batch/compiled_clip.h"

#include <gtest/gtest.h>

#include <random>

#include "random_clip.h"

namespace inbetween::batch {
namespace {

using testing::Rng;

// n joints, each with translation, rotation and scale tracks: on one shared key grid of `keys`
// uniform times (shared_times), or each track on its own non-uniform times.
testing::RandomAsset trs_clip(Rng& rng, int joints, int keys, bool shared_times) {
  const Skeleton skeleton = testing::tree_skeleton(joints);
  std::vector<float> grid(static_cast<std::size_t>(keys));
  for (int k = 0; k < keys; ++k) grid[std::size_t(k)] = float(k) / float(keys - 1);
  std::vector<Channel> channels;
  for (int j = 0; j < joints; ++j) {
    for (TargetPath path : {TargetPath::kTranslation, TargetPath::kRotation, TargetPath::kScale}) {
      const bool quat = path == TargetPath::kRotation;
      Channel c;
      c.target = {j, path, ""};
      c.track = testing::random_track(rng, quat ? ValueType::kQuat : ValueType::kVec3, quat ? 4 : 3,
                                      Interpolation::kLinear,
                                      shared_times ? grid : testing::random_times(rng, keys));
      channels.push_back(std::move(c));
    }
  }
  return {skeleton, *Clip::make("trs", std::move(channels), std::size_t(joints))};
}

TEST(CompiledClip, ReportsTheClipItWasBuiltFrom) {
  Rng rng(1);
  const testing::RandomAsset asset = testing::random_asset(rng);
  auto compiled = CompiledClip::compile(asset.clip, asset.skeleton);
  ASSERT_TRUE(compiled.ok());
  const CompiledClip& c = **compiled;
  EXPECT_EQ(c.name(), "random");
  EXPECT_EQ(c.joint_count(), asset.skeleton.joint_count());
  EXPECT_EQ(c.float_count(), asset.clip.float_count());
  EXPECT_EQ(c.start_time(), asset.clip.start_time());
  EXPECT_EQ(c.duration(), asset.clip.duration());
  std::size_t keys = 0;
  for (const Channel& channel : asset.clip.channels()) keys += channel.track.key_count();
  EXPECT_EQ(c.storage().track_keys, keys);
  auto again = CompiledClip::compile(asset.clip, asset.skeleton);
  EXPECT_NE(again->get()->id(), c.id());
}

TEST(CompiledClip, RefusesAClipForAnotherSkeleton) {
  Rng rng(2);
  testing::RandomClipOptions options;
  options.min_joints = options.max_joints = 5;
  options.channel_chance = 1.0;
  const testing::RandomAsset asset = testing::random_asset(rng, options);
  const Skeleton small = *Skeleton::make({"only"}, {kNoParent}, {Transform{}});
  auto compiled = CompiledClip::compile(asset.clip, small);
  ASSERT_FALSE(compiled.ok());
  EXPECT_NE(compiled.error().message.find("is not in the skeleton of 1 joints"), std::string::npos)
      << compiled.error().message;
}

TEST(CompiledClip, AClipWithoutChannelsIsItsRestPose) {
  const Skeleton skeleton = *Skeleton::make({"a"}, {kNoParent}, {Transform{}});
  const Clip clip = *Clip::make("empty", {}, 1);
  auto compiled = CompiledClip::compile(clip, skeleton);
  ASSERT_TRUE(compiled.ok());
  EXPECT_EQ((*compiled)->storage().bytes, 0u);
}

TEST(CompiledClip, KeyStorageIsNoLargerThanRawFloatKeys) {
  // Raw float keys cost a time and the value floats per key: 4 · (1 + 3) bytes for translation
  // and scale, 4 · (1 + 4) for rotation, 52 bytes per joint and key time for T, R and S.
  Rng rng(3);
  for (const bool shared : {true, false}) {
    for (const int joints : {64, 1024}) {
      const testing::RandomAsset asset = trs_clip(rng, joints, 30, shared);
      auto compiled = CompiledClip::compile(asset.clip, asset.skeleton);
      ASSERT_TRUE(compiled.ok());
      const KeyStorage s = (*compiled)->storage();
      EXPECT_EQ(s.track_keys, std::size_t(joints) * 3 * 30);
      EXPECT_EQ(s.raw_float_bytes, std::size_t(joints) * 30 * 52);
      EXPECT_LE(s.bytes, s.raw_float_bytes) << (shared ? "shared" : "per-track") << " times";
      // The values alone (40 bytes per joint and key) are a floor no layout can go under.
      EXPECT_GE(s.bytes, std::size_t(joints) * 30 * 40);
    }
  }
}

}  // namespace
}  // namespace inbetween::batch
