// The BVH importer on the real motion-capture files in ../shared/data/bvh: 02_01 against an
// independent reader (three.js r187's BVHLoader, whose output was saved as
// mocap-gltf/cmu_02_01.glb, read here with the test's own minimal glTF reader), and the other
// files against facts from bvh/README.md and quaternions computed by hand from their frames.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "gltf/gltf_test_support.h"
#include "inbetween/bvh/bvh_import.h"
#include "inbetween/reference_evaluator.h"
#include "support/shared_data.h"

namespace inbetween {
namespace {

using testing::Json;

constexpr double kTolerance = 1e-5;

std::filesystem::path bvh_path(const std::string& file) {
  return testing::shared_data_dir() / "bvh" / file;
}

Asset load_bvh(const std::string& file, const bvh::ImportOptions& options = {}) {
  Result<Asset> asset = bvh::load_file(bvh_path(file), options);
  EXPECT_TRUE(asset.ok()) << asset.error().message;
  return asset.ok() ? std::move(*asset) : Asset{};
}

const Channel* find_channel(const Clip& clip, int joint, TargetPath path) {
  for (const Channel& channel : clip.channels()) {
    if (channel.target.joint == joint && channel.target.path == path) return &channel;
  }
  return nullptr;
}

std::vector<double> sample(const Track& track, double time_s) {
  std::vector<double> out(std::size_t(track.components()));
  reference::sample_track(track, time_s, out);
  return out;
}

// The value of a joint's channel at frame (0-based), against expected within kTolerance.
void expect_frame(const Asset& asset, const std::string& joint, TargetPath path, std::size_t frame,
                  std::vector<double> expected) {
  SCOPED_TRACE(joint + " " + to_string(path) + " frame index " + std::to_string(frame));
  const std::int32_t j = asset.skeleton.find_joint(joint);
  ASSERT_GE(j, 0);
  ASSERT_FALSE(asset.clips.empty());
  const Channel* channel = find_channel(asset.clips[0], j, path);
  ASSERT_NE(channel, nullptr);
  ASSERT_LT(frame, channel->track.key_count());
  const std::vector<double> value = sample(channel->track, channel->track.times()[frame]);
  ASSERT_EQ(value.size(), expected.size());
  for (std::size_t i = 0; i < value.size(); ++i) {
    EXPECT_NEAR(value[i], expected[i], kTolerance) << "component " << i;
  }
}

TEST(BvhFiles, Cmu0201EqualsThreeJsBvhLoaderNodeByNodeAndKeyByKey) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  const Asset asset = load_bvh("cmu/02_01.bvh");
  const testing::TestDocument glb =
      testing::read_test_document(testing::shared_data_dir() / "mocap-gltf" / "cmu_02_01.glb");
  const Json& nodes = glb.json["nodes"];

  // The skeleton: names, parents and rest translations (the OFFSETs), node by node.
  ASSERT_EQ(asset.skeleton.joint_count(), nodes.size());
  ASSERT_EQ(nodes.size(), 31u);
  std::vector<std::int32_t> parents(nodes.size(), kNoParent);
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    for (const Json& child : nodes[i].value("children", Json::array())) {
      parents[child.get<std::size_t>()] = std::int32_t(i);
    }
  }
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    SCOPED_TRACE("node " + std::to_string(i));
    EXPECT_EQ(asset.skeleton.joint_names()[i], nodes[i]["name"].get<std::string>());
    EXPECT_EQ(asset.skeleton.parents()[i], parents[i]);
    const std::vector<double> t = nodes[i].value("translation", std::vector<double>{0.0, 0.0, 0.0});
    const Transform& rest = asset.skeleton.rest_pose()[i];
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(rest.translation[a], t[std::size_t(a)], kTolerance);
    EXPECT_EQ(rest.rotation, glm::quat(1, 0, 0, 0));
    EXPECT_FALSE(nodes[i].contains("rotation"));
  }

  // The clip: the same channels, and at every key time of the glb the same value.
  ASSERT_EQ(asset.clips.size(), 1u);
  const Clip& clip = asset.clips[0];
  EXPECT_EQ(clip.name(), "02_01");
  const Json& animation = glb.json["animations"][0];
  ASSERT_EQ(clip.channels().size(), animation["channels"].size());
  std::size_t keys_checked = 0;
  for (const Json& glb_channel : animation["channels"]) {
    const int node = glb_channel["target"]["node"];
    const std::string path = glb_channel["target"]["path"];
    SCOPED_TRACE("node " + std::to_string(node) + " " + path);
    const Channel* channel = find_channel(
        clip, node, path == "rotation" ? TargetPath::kRotation : TargetPath::kTranslation);
    ASSERT_NE(channel, nullptr);
    const Json& sampler = animation["samplers"][glb_channel["sampler"].get<std::size_t>()];
    EXPECT_EQ(sampler.value("interpolation", "LINEAR"), "LINEAR");
    const std::vector<float> times = testing::read_float_accessor(glb, sampler["input"]);
    const std::vector<float> values = testing::read_float_accessor(glb, sampler["output"]);
    ASSERT_EQ(times.size(), 344u);
    ASSERT_EQ(channel->track.key_count(), times.size());
    const std::size_t n = std::size_t(channel->track.components());
    ASSERT_EQ(values.size(), times.size() * n);
    for (std::size_t k = 0; k < times.size(); ++k) {
      EXPECT_NEAR(channel->track.times()[k], times[k], kTolerance) << "key " << k;
      const std::vector<double> ours = sample(channel->track, times[k]);
      for (std::size_t c = 0; c < n; ++c) {
        EXPECT_NEAR(ours[c], values[k * n + c], kTolerance) << "key " << k << " component " << c;
      }
      ++keys_checked;
    }
  }
  EXPECT_EQ(keys_checked, 32u * 344u);
}

TEST(BvhFiles, EveryFileHasTheJointsFramesAndDurationItsReadmeLists) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  struct Expected {
    const char* file;
    std::size_t joints;
    std::size_t channels;  // tracks: joints with rotations + joints with positions
    std::size_t frames;
    double frame_time_s;
  };
  for (const Expected& e :
       {Expected{"cmu/02_01.bvh", 31, 32, 344, 0.0083333},
        Expected{"cmu/01_14.bvh", 31, 32, 2339, 0.0083333},
        Expected{"cmu/131_01.bvh", 31, 32, 994, 0.0083333},
        Expected{"bandai-namco/dataset-2_walk_normal_001.bvh", 22, 44, 273, 0.0333333}}) {
    SCOPED_TRACE(e.file);
    const Asset asset = load_bvh(e.file);
    EXPECT_EQ(asset.skeleton.joint_count(), e.joints);
    EXPECT_TRUE(asset.warnings.empty());
    ASSERT_EQ(asset.clips.size(), 1u);
    const Clip& clip = asset.clips[0];
    EXPECT_EQ(clip.name(), std::filesystem::path(e.file).stem().string());
    EXPECT_EQ(clip.channels().size(), e.channels);
    for (const Channel& channel : clip.channels()) {
      EXPECT_EQ(channel.track.key_count(), e.frames);
      EXPECT_EQ(channel.track.interpolation(), Interpolation::kLinear);
    }
    EXPECT_NEAR(clip.duration(), double(e.frames - 1) * e.frame_time_s, 1e-5);
  }
}

// Hand-checked quaternions: for the angles of one frame (degrees, from the file), with
// c_a = cos(a/2), s_a = sin(a/2), the Hamilton product of the axis rotations in channel order.
// For "Zrotation Xrotation Yrotation" (q = qz · qx · qy) that works out to
//   x = cy·cz·sx − cx·sz·sy    y = cz·cx·sy + cy·sz·sx
//   z = cy·cx·sz + cz·sx·sy    w = cz·cx·cy − sz·sx·sy
// and for "Zrotation Yrotation Xrotation" (q = qz · qy · qx) to
//   x = cz·cy·sx − cx·sz·sy    y = cx·cz·sy + cy·sz·sx
//   z = cx·cy·sz − cz·sy·sx    w = cx·cy·cz + sx·sy·sz
// (qz · qx = (cz·sx, sz·sx, cx·sz, cz·cx) in x, y, z, w; then the product with qy.)

TEST(BvhFiles, Cmu13101MixesZyxAndZxyJointsAndCrlfLines) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  // Its header has 160 CRLF lines among LF ones and unindented lines; MOTION is LF.
  const Asset asset = load_bvh("cmu/131_01.bvh");
  // Frame 1 (file line 188), Hips: positions 5.2300 16.9002 -33.8986 (OFFSET 0 0 0).
  expect_frame(asset, "Hips", TargetPath::kTranslation, 0, {5.23, 16.9002, -33.8986});
  // Frame 1, LeftShoulder "Zrotation Xrotation Yrotation" = 12.313 8.9283 -72.4255:
  // cz = 0.994232673 sz = 0.107244547, cx = 0.996966230 sx = 0.077835309,
  // cy = 0.806828865 sy = -0.590785225 →
  // x = 0.806828865·0.994232673·0.077835309 − 0.996966230·0.107244547·(−0.590785225) = 0.1256039
  // y = 0.994232673·0.996966230·(−0.590785225) + 0.806828865·0.107244547·0.077835309 = −0.5788611
  // z = 0.806828865·0.996966230·0.107244547 + 0.994232673·0.077835309·(−0.590785225) = 0.0405467
  // w = 0.994232673·0.996966230·0.806828865 − 0.107244547·0.077835309·(−0.590785225) = 0.8046735
  expect_frame(asset, "LeftShoulder", TargetPath::kRotation, 0,
               {0.1256039, -0.5788611, 0.0405467, 0.8046735});
  // Frame 1, LeftElbow ZXY = 101.5481 -59.49 69.9838: cz = 0.632380220 sz = 0.774658155,
  // cx = 0.868242114 sx = -0.496140737, cy = 0.819233124 sy = 0.573460626 →
  // x = 0.819233124·0.632380220·(−0.496140737) − 0.868242114·0.774658155·0.573460626 = −0.6427384
  // y = 0.632380220·0.868242114·0.573460626 + 0.819233124·0.774658155·(−0.496140737) = 0.0000002
  // z = 0.819233124·0.868242114·0.774658155 + 0.632380220·(−0.496140737)·0.573460626 = 0.3710857
  // w = 0.632380220·0.868242114·0.819233124 − 0.774658155·(−0.496140737)·0.573460626 = 0.6702110
  expect_frame(asset, "LeftElbow", TargetPath::kRotation, 0,
               {-0.6427384, 0.0000002, 0.3710857, 0.6702110});
  // Frame 1, LeftHip "Zrotation Yrotation Xrotation" = -5.9433 -1.1854 -30.3108:
  // cz = 0.998655308 sz = -0.051841827, cy = 0.999946495 sy = -0.010344382,
  // cx = 0.965220295 sx = -0.261437914 →
  // x = 0.998655308·0.999946495·(−0.261437914) − 0.965220295·(−0.051841827)·(−0.010344382)
  //   = −0.2615900
  // y = 0.965220295·0.998655308·(−0.010344382) + 0.999946495·(−0.051841827)·(−0.261437914)
  //   = 0.0035815
  // z = 0.965220295·0.999946495·(−0.051841827) − 0.998655308·(−0.010344382)·(−0.261437914)
  //   = −0.0527369
  // w = 0.965220295·0.999946495·0.998655308 + (−0.261437914)·(−0.010344382)·(−0.051841827)
  //   = 0.9637306
  expect_frame(asset, "LeftHip", TargetPath::kRotation, 0,
               {-0.2615900, 0.0035815, -0.0527369, 0.9637306});
}

TEST(BvhFiles, Cmu0114AnglesBeyond180Degrees) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  const Asset asset = load_bvh("cmu/01_14.bvh");
  // Frame 1001 (index 1000, t = 1000 × 0.0083333 = 8.3333 s), Hips: positions
  // 13.0920 17.3280 24.6070, ZYX = -178.7620 -33.3668 184.0080:
  // cz = 0.010803378 sz = -0.999941642, cy = 0.957905710 sy = -0.287083003,
  // cx = -0.034969267 sx = 0.999388388 →
  // x = 0.010803378·0.957905710·0.999388388 − (−0.034969267)·(−0.999941642)·(−0.287083003)
  //   = 0.0203808
  // y = (−0.034969267)·0.010803378·(−0.287083003) + 0.957905710·(−0.999941642)·0.999388388
  //   = −0.9571555
  // z = (−0.034969267)·0.957905710·(−0.999941642) − 0.010803378·(−0.287083003)·0.999388388
  //   = 0.0365949
  // w = (−0.034969267)·0.957905710·0.010803378 + 0.999388388·(−0.287083003)·(−0.999941642)
  //   = 0.2865288
  const std::int32_t hips = asset.skeleton.find_joint("Hips");
  ASSERT_EQ(hips, 0);
  EXPECT_NEAR(find_channel(asset.clips[0], hips, TargetPath::kRotation)->track.times()[1000],
              8.3333, 1e-5);
  expect_frame(asset, "Hips", TargetPath::kTranslation, 1000, {13.092, 17.328, 24.607});
  expect_frame(asset, "Hips", TargetPath::kRotation, 1000,
               {0.0203808, -0.9571555, 0.0365949, 0.2865288});
}

TEST(BvhFiles, Cmu0201StartsWithTheConvertersTPose) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  const Asset asset = load_bvh("cmu/02_01.bvh");
  // Frame 1 sets LeftUpLeg's Zrotation to -21 and everything else of it to 0: a single turn
  // about Z, (0, 0, sin(−10.5°), cos(−10.5°)) = (0, 0, −0.1822355, 0.9832549).
  expect_frame(asset, "LeftUpLeg", TargetPath::kRotation, 0, {0, 0, -0.1822355, 0.9832549});
  expect_frame(asset, "LHipJoint", TargetPath::kRotation, 0, {0, 0, 0, 1});
}

TEST(BvhFiles, BandaiNamcoAnimatesEveryJointsPositionInCentimetres) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  const Asset asset = load_bvh("bandai-namco/dataset-2_walk_normal_001.bvh");
  // Every joint has 6 channels, so every joint has a translation track. Frame 1 repeats Spine's
  // OFFSET (15.7357 0.0 0.0) in its position channels, 15.735700 0.000005 -0.000001: the
  // channels replace the OFFSET (adding them would make the spine twice as long).
  expect_frame(asset, "Spine", TargetPath::kTranslation, 0, {15.7357, 0.000005, -0.000001});
  // Frame 1, Spine "Zrotation Xrotation Yrotation" = 105.318 85.3464 -105.641:
  // cz = 0.606557474 sz = 0.795039641, cx = 0.735231723 sx = 0.677815841,
  // cy = 0.604314084 sy = -0.796746188 →
  // x = 0.604314084·0.606557474·0.677815841 − 0.735231723·0.795039641·(−0.796746188) = 0.7141829
  // y = 0.606557474·0.735231723·(−0.796746188) + 0.604314084·0.795039641·0.677815841
  //   = −0.0296581
  // z = 0.604314084·0.735231723·0.795039641 + 0.606557474·0.677815841·(−0.796746188) = 0.0256751
  // w = 0.606557474·0.735231723·0.604314084 − 0.795039641·0.677815841·(−0.796746188) = 0.6988590
  expect_frame(asset, "Spine", TargetPath::kRotation, 0,
               {0.7141829, -0.0296581, 0.0256751, 0.6988590});
  // Metres with --bvh-scale 0.01: Hips at frame 1 is 1.120560 93.148800 -543.347000 cm, its
  // OFFSET -0.726466 93.3139 -2.00062 cm; angles are unchanged.
  bvh::ImportOptions metres;
  metres.scale = 0.01f;
  const Asset scaled = load_bvh("bandai-namco/dataset-2_walk_normal_001.bvh", metres);
  expect_frame(scaled, "Hips", TargetPath::kTranslation, 0, {0.0112056, 0.931488, -5.43347});
  const std::int32_t hips = scaled.skeleton.find_joint("Hips");
  ASSERT_GE(hips, 0);
  EXPECT_NEAR(scaled.skeleton.rest_pose()[std::size_t(hips)].translation.y, 0.933139, 1e-6);
  expect_frame(scaled, "Spine", TargetPath::kRotation, 0,
               {0.7141829, -0.0296581, 0.0256751, 0.6988590});
}

}  // namespace
}  // namespace inbetween
