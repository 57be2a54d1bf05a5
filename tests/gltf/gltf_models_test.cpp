// The glTF importer on the Khronos sample models in ../shared/data/gltf, checked against facts
// listed in its INDEX.md, against a minimal independent reader of the same files, and against
// samples of an independent glTF implementation (three.js r187, oracle-expected/).
#include <gtest/gtest.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "gltf/gltf_test_support.h"
#include "inbetween/gltf_import.h"
#include "inbetween/math.h"
#include "inbetween/reference_evaluator.h"
#include "support/shared_data.h"

namespace inbetween {
namespace {

using testing::Json;
using testing::read_float_accessor;
using testing::read_test_document;
using testing::TestDocument;

std::filesystem::path model_path(const std::string& file) {
  const std::string stem = std::filesystem::path(file).stem().string();
  return testing::shared_data_dir() / "gltf" / stem / file;
}

Asset load_model(const std::string& file) {
  Result<Asset> asset = gltf::load_file(model_path(file));
  EXPECT_TRUE(asset.ok()) << asset.error().message;
  return asset.ok() ? std::move(*asset) : Asset{};
}

std::vector<double> sample(const Track& track, double time_s) {
  std::vector<double> out(std::size_t(track.components()));
  reference::sample_track(track, time_s, out);
  return out;
}

// Everything the importer reads, compared with what the independent reader finds in the file:
// node names, parents and rest transforms, and per channel the target, key times and key values.
void expect_agrees_with_file(const std::string& file) {
  SCOPED_TRACE(file);
  const TestDocument doc = read_test_document(model_path(file));
  const Asset asset = load_model(file);
  const Json& nodes = doc.json["nodes"];
  ASSERT_EQ(asset.skeleton.joint_count(), nodes.size());
  std::vector<std::int32_t> parents(nodes.size(), kNoParent);
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    for (const Json& child : nodes[i].value("children", Json::array())) {
      parents[child.get<std::size_t>()] = std::int32_t(i);
    }
  }
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    SCOPED_TRACE("node " + std::to_string(i));
    const Json& node = nodes[i];
    EXPECT_EQ(asset.skeleton.joint_names()[i],
              node.value("name", std::string("node_") + std::to_string(i)));
    EXPECT_EQ(asset.skeleton.parents()[i], parents[i]);
    const Transform& rest = asset.skeleton.rest_pose()[i];
    if (node.contains("matrix")) {
      const glm::mat4 rebuilt = to_matrix(rest);
      for (int c = 0; c < 4; ++c) {
        for (int r = 0; r < 4; ++r) {
          EXPECT_NEAR(rebuilt[c][r], node["matrix"][c * 4 + r].get<double>(), 1e-5);
        }
      }
    } else {
      const std::vector<double> t = node.value("translation", std::vector<double>{0, 0, 0});
      const std::vector<double> r = node.value("rotation", std::vector<double>{0, 0, 0, 1});
      const std::vector<double> s = node.value("scale", std::vector<double>{1, 1, 1});
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(rest.translation[k], t[k], 1e-6);
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(rest.scale[k], s[k], 1e-6);
      EXPECT_TRUE(same_rotation(
          rest.rotation, glm::quat(float(r[3]), float(r[0]), float(r[1]), float(r[2])), 1e-3f));
    }
  }

  const Json& animations = doc.json["animations"];
  ASSERT_EQ(asset.clips.size(), animations.size());
  for (std::size_t a = 0; a < animations.size(); ++a) {
    SCOPED_TRACE("animation " + std::to_string(a));
    const Json& animation = animations[a];
    const Clip& clip = asset.clips[a];
    EXPECT_EQ(clip.name(), animation.value("name", std::to_string(a)));
    ASSERT_EQ(clip.channels().size(), animation["channels"].size());
    float first = 0.0f, last = 0.0f;
    for (std::size_t c = 0; c < clip.channels().size(); ++c) {
      SCOPED_TRACE("channel " + std::to_string(c));
      const Json& channel = animation["channels"][c];
      const Json& sampler = animation["samplers"][channel["sampler"].get<std::size_t>()];
      const Track& track = clip.channels()[c].track;
      EXPECT_EQ(clip.channels()[c].target.joint, channel["target"]["node"].get<int>());
      EXPECT_STREQ(to_string(clip.channels()[c].target.path),
                   channel["target"]["path"].get<std::string>().c_str());
      const std::vector<float> times = read_float_accessor(doc, sampler["input"]);
      ASSERT_EQ(std::vector<float>(track.times().begin(), track.times().end()), times);
      first = std::min(first, times.front());
      last = std::max(last, times.back());
      const std::string interpolation = sampler.value("interpolation", std::string("LINEAR"));
      if (interpolation == "CUBICSPLINE") continue;  // InterpolationTest: checked by the oracle
      const std::vector<float> values = read_float_accessor(doc, sampler["output"]);
      ASSERT_EQ(track.values().size(), values.size());
      const int n = track.components();
      for (std::size_t k = 0; k < track.key_count(); ++k) {
        double norm = 1.0;
        if (track.type() == ValueType::kQuat) {
          norm = 0.0;
          for (int i = 0; i < 4; ++i) norm += double(values[k * 4 + i]) * values[k * 4 + i];
          norm = std::sqrt(norm);
        }
        for (int i = 0; i < n; ++i) {
          EXPECT_NEAR(track.values()[k * n + i], values[k * n + i] / norm, 1e-6)
              << "key " << k << " component " << i;
        }
      }
    }
    EXPECT_FLOAT_EQ(clip.start_time(), first);
    EXPECT_FLOAT_EQ(clip.end_time(), last);
  }
}

TEST(GltfModels, EveryModelAgreesWithAnIndependentReader) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  for (const char* file :
       {"InterpolationTest.glb", "BoxAnimated.glb", "AnimatedCube.gltf", "AnimatedTriangle.gltf",
        "RiggedSimple.glb", "RiggedFigure.glb", "CesiumMan.glb", "Fox.glb", "SimpleSkin.gltf",
        "AnimatedMorphCube.glb"}) {
    expect_agrees_with_file(file);
  }
}

struct ClipFacts {
  std::string name;
  std::size_t channels;
  std::size_t keys;  // of every channel
  float start_s;
  float duration_s;
};

void expect_facts(const std::string& file, std::size_t nodes, const std::vector<ClipFacts>& clips) {
  SCOPED_TRACE(file);
  const Asset asset = load_model(file);
  EXPECT_EQ(asset.name, std::filesystem::path(file).stem().string());
  EXPECT_EQ(asset.skeleton.joint_count(), nodes);
  ASSERT_EQ(asset.clips.size(), clips.size());
  for (std::size_t i = 0; i < clips.size(); ++i) {
    const Clip& clip = asset.clips[i];
    EXPECT_EQ(clip.name(), clips[i].name);
    EXPECT_EQ(clip.channels().size(), clips[i].channels);
    EXPECT_NEAR(clip.start_time(), clips[i].start_s, 1e-6);
    EXPECT_NEAR(clip.duration(), clips[i].duration_s, 1e-6);
    for (const Channel& channel : clip.channels()) {
      EXPECT_EQ(channel.track.key_count(), clips[i].keys);
    }
  }
}

// Counts from gltf/INDEX.md; key counts and exact end times read from the files' accessors.
TEST(GltfModels, SkinnedCharacters) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  // CesiumMan's keys start at 0.0417 s; the clip's time line still starts at 0.
  expect_facts("CesiumMan.glb", 22, {{"0", 57, 48, 0.0f, 2.0f}});
  expect_facts("Fox.glb", 26,
               {{"Survey", 21, 83, 0.0f, 3.4166667f},
                {"Walk", 21, 18, 0.0f, 0.7083333f},
                {"Run", 21, 25, 0.0f, 1.1583333f}});
  expect_facts("RiggedFigure.glb", 22, {{"0", 57, 2, 0.0f, 1.25f}});
  expect_facts("RiggedSimple.glb", 5, {{"0", 3, 50, 0.0f, 2.083333f}});

  const Asset cesium = load_model("CesiumMan.glb");
  EXPECT_NEAR(cesium.clips[0].channels()[0].track.start_time(), 0.0416666f, 1e-6);
  EXPECT_EQ(cesium.skeleton.joint_names()[3], "Skeleton_torso_joint_1");
  // RiggedFigure lists a parent after its child: node 21 'Armature' is the parent of node 2.
  const Asset figure = load_model("RiggedFigure.glb");
  EXPECT_EQ(figure.skeleton.parents()[2], 21);
  EXPECT_EQ(figure.skeleton.joint_names()[21], "Armature");
  EXPECT_EQ(figure.skeleton.parents()[21], 0);
}

TEST(GltfModels, BoxAnimatedUnnamedNodesAndAPartialRotationChannel) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  const Asset box = load_model("BoxAnimated.glb");
  ASSERT_EQ(box.skeleton.joint_count(), 4u);
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(box.skeleton.joint_names()[i], "node_" + std::to_string(i));
  }
  ASSERT_EQ(box.clips.size(), 1u);
  const Clip& clip = box.clips[0];
  EXPECT_EQ(clip.name(), "0");
  EXPECT_NEAR(clip.duration(), 3.70833f, 1e-5);
  const Channel& rotation = clip.channels()[0];
  EXPECT_EQ(rotation.target.joint, 2);
  EXPECT_EQ(rotation.target.path, TargetPath::kRotation);
  EXPECT_NEAR(rotation.track.start_time(), 1.25f, 1e-6);
  EXPECT_NEAR(rotation.track.end_time(), 2.5f, 1e-6);
  // Outside its own range the channel holds its first/last key, as glTF viewers do.
  const std::span<const float> first = rotation.track.value(0);
  const std::span<const float> last = rotation.track.value(rotation.track.key_count() - 1);
  const std::vector<double> early = sample(rotation.track, 0.5);
  const std::vector<double> late = sample(rotation.track, 3.5);
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(early[i], first[i], 1e-7);
    EXPECT_NEAR(late[i], last[i], 1e-7);
  }
}

TEST(GltfModels, AnimatedMorphCubeWeightsMatchAHandLerpOfTheFileData) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  const TestDocument doc = read_test_document(model_path("AnimatedMorphCube.glb"));
  const Json& sampler = doc.json["animations"][0]["samplers"][0];
  const std::vector<float> times = read_float_accessor(doc, sampler["input"]);
  const std::vector<float> weights = read_float_accessor(doc, sampler["output"]);
  ASSERT_EQ(times.size(), 127u);
  ASSERT_EQ(weights.size(), 2 * times.size());

  const Asset cube = load_model("AnimatedMorphCube.glb");
  ASSERT_EQ(cube.clips.size(), 1u);
  EXPECT_EQ(cube.clips[0].name(), "Square");
  const Channel& channel = cube.clips[0].channels()[0];
  EXPECT_EQ(channel.target.path, TargetPath::kWeights);
  ASSERT_EQ(channel.track.components(), 2);

  std::vector<double> probes = {-1.0, times.back() + 1.0};
  for (std::size_t k = 0; k + 1 < times.size(); ++k) {
    probes.push_back(times[k]);
    probes.push_back(0.5 * (double(times[k]) + times[k + 1]));
  }
  std::mt19937 random(7);
  std::uniform_real_distribution<double> uniform(0.0, times.back());
  for (int i = 0; i < 50; ++i) probes.push_back(uniform(random));

  for (const double t : probes) {
    std::vector<double> expected(2);
    if (t <= times.front()) {
      expected = {weights[0], weights[1]};
    } else if (t >= times.back()) {
      expected = {weights[weights.size() - 2], weights[weights.size() - 1]};
    } else {
      std::size_t k = 0;
      while (!(times[k] <= t && t < times[k + 1])) ++k;
      const double s = (t - times[k]) / (double(times[k + 1]) - times[k]);
      for (int i = 0; i < 2; ++i) {
        expected[i] =
            weights[2 * k + i] + s * (double(weights[2 * (k + 1) + i]) - weights[2 * k + i]);
      }
    }
    const std::vector<double> actual = sample(channel.track, t);
    EXPECT_NEAR(actual[0], expected[0], 1e-6) << "t = " << t;
    EXPECT_NEAR(actual[1], expected[1], 1e-6) << "t = " << t;
  }
}

TEST(GltfModels, SimpleSkinSlightlyNonUnitKeysAreNormalised) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  const TestDocument doc = read_test_document(model_path("SimpleSkin.gltf"));
  const Json& sampler = doc.json["animations"][0]["samplers"][0];
  const std::vector<float> raw = read_float_accessor(doc, sampler["output"]);
  double worst = 0.0;
  for (std::size_t k = 0; k * 4 < raw.size(); ++k) {
    double norm = 0.0;
    for (int i = 0; i < 4; ++i) norm += double(raw[k * 4 + i]) * raw[k * 4 + i];
    worst = std::max(worst, std::abs(std::sqrt(norm) - 1.0));
  }
  EXPECT_GT(worst, 1e-5);                // the file really has non-unit keys …
  EXPECT_LT(worst, kQuatUnitTolerance);  // … within the tolerance, so no warning

  const Asset skin = load_model("SimpleSkin.gltf");
  EXPECT_TRUE(skin.warnings.empty());
  EXPECT_EQ(skin.skeleton.joint_names()[2], "node_2");
  const Track& track = skin.clips[0].channels()[0].track;
  for (std::size_t k = 0; k < track.key_count(); ++k) {
    const std::span<const float> q = track.value(k);
    EXPECT_NEAR(std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]), 1.0, 1e-6);
  }
}

TEST(GltfModels, GltfWithEmbeddedAndExternalBuffers) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  expect_facts("AnimatedTriangle.gltf", 1, {{"0", 1, 5, 0.0f, 1.0f}});
  expect_facts("AnimatedCube.gltf", 1, {{"animation_AnimatedCube", 1, 3, 0.0f, 2.0f}});
  EXPECT_EQ(load_model("AnimatedTriangle.gltf").skeleton.joint_names()[0], "node_0");
}

// Every clip of InterpolationTest at every time three.js sampled (keys, midpoints, uniform and
// random times, times outside the clip), through the same path `inbetween sample` uses.
TEST(GltfModels, InterpolationTestAgreesWithThreeJs) {
  INBETWEEN_REQUIRE_SHARED_DATA();
  const Json oracle = Json::parse(testing::read_bytes(
      testing::shared_data_dir() / "oracle-expected" / "InterpolationTest.all.json"));
  const Asset asset = load_model("InterpolationTest.glb");
  const Json& animations = oracle["animations"];
  ASSERT_EQ(animations.size(), 9u);
  ASSERT_EQ(asset.clips.size(), 9u);
  double worst = 0.0;
  std::size_t compared = 0;
  for (std::size_t a = 0; a < animations.size(); ++a) {
    const Json& expected = animations[a];
    const Clip& clip = asset.clips[a];
    SCOPED_TRACE(clip.name());
    EXPECT_EQ(clip.name(), expected["name"].get<std::string>());
    EXPECT_NEAR(clip.duration(), expected["duration"].get<double>(), 1e-6);
    ASSERT_EQ(clip.channels().size(), expected["channels"].size());
    const std::vector<double> times = expected["times"];
    for (std::size_t c = 0; c < clip.channels().size(); ++c) {
      const Json& channel = expected["channels"][c];
      const Channel& ours = clip.channels()[c];
      EXPECT_EQ(ours.target.joint, channel["node"].get<int>());
      EXPECT_STREQ(to_string(ours.target.path), channel["path"].get<std::string>().c_str());
      for (std::size_t k = 0; k < times.size(); ++k) {
        const double t = map_time(times[k], clip.start_time(), clip.duration(), LoopMode::kClamp);
        const std::vector<double> actual = sample(ours.track, t);
        const std::vector<double> want = channel["values"][k];
        ASSERT_EQ(actual.size(), want.size());
        double error = 0.0, flipped = 0.0;
        for (std::size_t i = 0; i < want.size(); ++i) {
          error = std::max(error, std::abs(actual[i] - want[i]));
          flipped = std::max(flipped, std::abs(actual[i] + want[i]));
        }
        if (ours.target.path == TargetPath::kRotation) error = std::min(error, flipped);
        EXPECT_LE(error, 1e-5) << "t = " << times[k];
        worst = std::max(worst, error);
        ++compared;
      }
    }
  }
  EXPECT_EQ(compared, 622u);
  char text[32];
  RecordProperty("worst_error", std::string(text, std::to_chars(text, text + 32, worst).ptr));
}

}  // namespace
}  // namespace inbetween
