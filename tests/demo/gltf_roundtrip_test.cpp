// Export → import round trip: an asset saved as .glb and .gltf and loaded back with the project's
// importer has the same skeleton and the same keys, and samples identically with the reference
// evaluator at many times (inside and outside each clip, in every loop mode).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "demo/test_assets.h"
#include "inbetween/demo_rig.h"
#include "inbetween/gltf_export.h"
#include "inbetween/gltf_import.h"
#include "inbetween/reference_evaluator.h"

namespace inbetween {
namespace {

using testing_assets::make_mode_asset;
using testing_assets::TempDir;

Asset save_and_load(const Asset& asset, const std::filesystem::path& path) {
  const Status saved = gltf::save_file(path, asset);
  EXPECT_TRUE(saved.ok()) << saved.error().message;
  Result<Asset> loaded = gltf::load_file(path);
  EXPECT_TRUE(loaded.ok()) << loaded.error().message;
  if (!loaded.ok()) return {};
  return std::move(*loaded);
}

// glTF has no nlerp: the exporter writes such tracks as LINEAR, which the importer reads as
// SLERP. This is the asset the round trip must reproduce exactly.
Asset as_gltf_expresses_it(const Asset& asset) {
  Asset expected = asset;
  for (Clip& clip : expected.clips) {
    std::vector<Channel> channels(clip.channels().begin(), clip.channels().end());
    for (Channel& channel : channels) {
      if (channel.track.interpolation() == Interpolation::kNlerp) {
        auto slerp = Track::make(channel.track.type(), Interpolation::kLinear,
                                 channel.track.times(), channel.track.values());
        EXPECT_TRUE(slerp.ok());
        channel.track = std::move(*slerp);
      }
    }
    auto rebuilt = Clip::make(clip.name(), std::move(channels), asset.skeleton.joint_count());
    EXPECT_TRUE(rebuilt.ok());
    clip = std::move(*rebuilt);
  }
  return expected;
}

void expect_near_floats(std::span<const float> a, std::span<const float> b, float tolerance,
                        const std::string& what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], b[i], tolerance) << what << " " << i;
}

void expect_same_asset(const Asset& loaded, const Asset& original) {
  const Skeleton& a = loaded.skeleton;
  const Skeleton& b = original.skeleton;
  ASSERT_EQ(a.joint_count(), b.joint_count());
  for (std::size_t j = 0; j < a.joint_count(); ++j) {
    EXPECT_EQ(a.joint_names()[j], b.joint_names()[j]);
    EXPECT_EQ(a.parents()[j], b.parents()[j]);
    const Transform& x = a.rest_pose()[j];
    const Transform& y = b.rest_pose()[j];
    EXPECT_EQ(x.translation, y.translation) << b.joint_names()[j];
    EXPECT_EQ(x.scale, y.scale) << b.joint_names()[j];
    // The importer may renormalise a unit quaternion, which can move its last bit.
    EXPECT_TRUE(same_rotation(x.rotation, y.rotation, 1e-7f)) << b.joint_names()[j];
  }

  ASSERT_EQ(loaded.clips.size(), original.clips.size());
  for (std::size_t c = 0; c < original.clips.size(); ++c) {
    const Clip& p = loaded.clips[c];
    const Clip& q = original.clips[c];
    SCOPED_TRACE(q.name());
    EXPECT_EQ(p.name(), q.name());
    EXPECT_EQ(p.start_time(), q.start_time());
    EXPECT_EQ(p.end_time(), q.end_time());
    ASSERT_EQ(p.channels().size(), q.channels().size());
    for (std::size_t i = 0; i < q.channels().size(); ++i) {
      const Channel& x = p.channels()[i];
      const Channel& y = q.channels()[i];
      SCOPED_TRACE("channel " + std::to_string(i));
      EXPECT_EQ(x.target.joint, y.target.joint);
      EXPECT_EQ(x.target.path, y.target.path);
      EXPECT_EQ(x.track.type(), y.track.type());
      EXPECT_EQ(x.track.components(), y.track.components());
      const bool single_key_cubic =
          y.track.interpolation() == Interpolation::kCubic && y.track.key_count() == 1;
      if (!single_key_cubic) {
        EXPECT_EQ(x.track.interpolation(), y.track.interpolation());
      }
      EXPECT_TRUE(std::ranges::equal(x.track.times(), y.track.times()));
      const float value_tolerance = y.track.type() == ValueType::kQuat ? 1e-7f : 0.0f;
      expect_near_floats(x.track.values(), y.track.values(), value_tolerance, "values");
      if (!single_key_cubic) {
        EXPECT_TRUE(std::ranges::equal(x.track.in_tangents(), y.track.in_tangents()));
        EXPECT_TRUE(std::ranges::equal(x.track.out_tangents(), y.track.out_tangents()));
      }
    }
  }
}

// Samples both assets with the reference evaluator at times across and beyond every clip, in
// every loop mode, and requires the same pose to 1e-6.
void expect_same_samples(const Asset& loaded, const Asset& original) {
  Pose a, b;
  ASSERT_EQ(loaded.clips.size(), original.clips.size());
  for (std::size_t c = 0; c < original.clips.size(); ++c) {
    const Clip& clip = original.clips[c];
    SCOPED_TRACE(clip.name());
    constexpr int kTimes = 211;  // prime, so samples fall between keys and on none in a pattern
    const double start = clip.start_time() - 0.3;
    const double span = clip.duration() + 0.6;
    for (LoopMode mode : {LoopMode::kClamp, LoopMode::kLoop, LoopMode::kPingPong}) {
      for (int i = 0; i <= kTimes; ++i) {
        const double t = start + span * i / kTimes;
        reference::sample_clip(loaded.clips[c], loaded.skeleton, t, mode, a);
        reference::sample_clip(clip, original.skeleton, t, mode, b);
        ASSERT_EQ(a.local.size(), b.local.size());
        for (std::size_t j = 0; j < b.local.size(); ++j) {
          for (int k = 0; k < 3; ++k) {
            EXPECT_NEAR(a.local[j].translation[k], b.local[j].translation[k], 1e-6f)
                << "t=" << t << " joint " << j;
            EXPECT_NEAR(a.local[j].scale[k], b.local[j].scale[k], 1e-6f)
                << "t=" << t << " joint " << j;
          }
          EXPECT_TRUE(same_rotation(a.local[j].rotation, b.local[j].rotation, 1e-6f))
              << "t=" << t << " joint " << j;
        }
        expect_near_floats(a.floats, b.floats, 1e-6f, "t=" + std::to_string(t) + " floats");
      }
    }
  }
}

class RoundTrip : public ::testing::TestWithParam<const char*> {};

TEST_P(RoundTrip, DemoAssetSamplesIdentically) {
  const TempDir dir;
  const Asset original = demo::make_demo_asset();
  const Asset loaded = save_and_load(original, dir.path() / (std::string("DemoRig.") + GetParam()));
  EXPECT_EQ(loaded.name, "DemoRig");
  EXPECT_TRUE(loaded.warnings.empty()) << loaded.warnings.front();
  expect_same_asset(loaded, original);
  expect_same_samples(loaded, original);
}

TEST_P(RoundTrip, EveryModeAndMorphWeightsSampleIdentically) {
  const TempDir dir;
  const Asset original = make_mode_asset();
  const Asset loaded = save_and_load(original, dir.path() / (std::string("Modes.") + GetParam()));
  EXPECT_EQ(loaded.name, "Modes");
  const Asset expected = as_gltf_expresses_it(original);
  expect_same_asset(loaded, expected);
  expect_same_samples(loaded, expected);
  // The nlerp channel (clip "modes" channel 3) came back as SLERP with the same keys.
  EXPECT_EQ(loaded.clips[0].channels()[3].track.interpolation(), Interpolation::kLinear);
  EXPECT_EQ(original.clips[0].channels()[3].track.interpolation(), Interpolation::kNlerp);
}

TEST_P(RoundTrip, ExportOfAnImportedFileIsTheSameFile) {
  // Saving what was loaded gives the same bytes: nothing drifts over repeated round trips.
  const TempDir dir;
  const auto format = *gltf::format_from_path(std::string("x.") + GetParam());
  const Asset loaded =
      save_and_load(make_mode_asset(), dir.path() / (std::string("Modes.") + GetParam()));
  const auto first = gltf::write_to_string(as_gltf_expresses_it(make_mode_asset()), format);
  const auto second = gltf::write_to_string(loaded, format);
  ASSERT_TRUE(first.ok() && second.ok());
  EXPECT_EQ(*first, *second);
}

INSTANTIATE_TEST_SUITE_P(Formats, RoundTrip, ::testing::Values("glb", "gltf"));

}  // namespace
}  // namespace inbetween
