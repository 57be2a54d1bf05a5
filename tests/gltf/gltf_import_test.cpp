// The glTF importer on files made here by hand: every feature against hand-computed values, and
// broken files made on purpose, each of which must give an error naming the problem (and none may
// crash; CI also runs these under AddressSanitizer).
#include "inbetween/gltf_import.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "gltf/gltf_test_support.h"
#include "inbetween/math.h"
#include "inbetween/reference_evaluator.h"

namespace inbetween {
namespace {

using testing::Bytes;
using testing::bytes_of;
using testing::expect_error;
using testing::GltfBuilder;
using testing::Json;
using testing::TempDir;

const float kHalfSqrt2 = std::sqrt(0.5f);

struct BasicOptions {
  std::vector<float> translation_times = {0, 1, 2};
  std::vector<float> translations = {0, 0, 0, 1, 0, 0, 1, 2, 0};
};

// Three nodes: 0 "root" (children 1 and 2, scale 2), 1 unnamed (translation 1, 2, 3), 2 "morph"
// (mesh 0 with two morph targets). Animation "Move" has one channel per path and interpolation:
//   channel 0: node 1 translation, LINEAR, keys at 0, 1, 2 s
//   channel 1: node 1 rotation, STEP, identity at 0 s, 90° about Z at 1 s
//   channel 2: node 0 scale, CUBICSPLINE, keys at 0 and 2 s with distinct tangents
//   channel 3: node 2 weights, LINEAR, 2 weights per key at 0, 1, 2 s
GltfBuilder basic(const BasicOptions& options = {}) {
  GltfBuilder b;
  const int t_times = b.add_floats(options.translation_times, "SCALAR");
  const int t_values = b.add_floats(options.translations, "VEC3");
  const int r_times = b.add_floats({0, 1}, "SCALAR");
  const int r_values = b.add_floats({0, 0, 0, 1, 0, 0, kHalfSqrt2, kHalfSqrt2}, "VEC4");
  const int s_times = b.add_floats({0, 2}, "SCALAR");
  // [in-tangent, value, out-tangent] per key.
  const int s_values = b.add_floats({9, 9, 9, 1, 1, 1, 0.5f, 0, 0,  //
                                     0, 0.25f, 0, 2, 2, 2, 7, 7, 7},
                                    "VEC3");
  const int w_times = b.add_floats({0, 1, 2}, "SCALAR");
  const int w_values = b.add_floats({0, 1, 0.5f, 0.5f, 1, 0}, "SCALAR");
  b.document["nodes"] = Json::array({
      {{"name", "root"}, {"children", {1, 2}}, {"scale", {2, 2, 2}}},
      {{"translation", {1, 2, 3}}},
      {{"name", "morph"}, {"mesh", 0}},
  });
  b.document["meshes"] = Json::array(
      {{{"primitives", Json::array({{{"attributes", {{"POSITION", 0}}},
                                     {"targets", Json::array({Json::object(), Json::object()})}}})},
        {"weights", {0, 0}}}});
  b.document["animations"] = Json::array({{
      {"name", "Move"},
      {"samplers", Json::array({
                       {{"input", t_times}, {"output", t_values}, {"interpolation", "LINEAR"}},
                       {{"input", r_times}, {"output", r_values}, {"interpolation", "STEP"}},
                       {{"input", s_times}, {"output", s_values}, {"interpolation", "CUBICSPLINE"}},
                       {{"input", w_times}, {"output", w_values}},
                   })},
      {"channels", Json::array({
                       {{"sampler", 0}, {"target", {{"node", 1}, {"path", "translation"}}}},
                       {{"sampler", 1}, {"target", {{"node", 1}, {"path", "rotation"}}}},
                       {{"sampler", 2}, {"target", {{"node", 0}, {"path", "scale"}}}},
                       {{"sampler", 3}, {"target", {{"node", 2}, {"path", "weights"}}}},
                   })},
  }});
  return b;
}

Result<Asset> load_text(const std::string& text, const gltf::ImportOptions& options = {}) {
  const Bytes bytes = bytes_of(text);
  return gltf::load_memory(bytes, "test.gltf", false, {}, options);
}
Result<Asset> load_json(const Json& document, const gltf::ImportOptions& options = {}) {
  return load_text(document.dump(), options);
}
Result<Asset> load_glb(const Bytes& bytes) { return gltf::load_memory(bytes, "test.glb", true); }

std::vector<double> sample(const Track& track, double time_s) {
  std::vector<double> out(std::size_t(track.components()));
  reference::sample_track(track, time_s, out);
  return out;
}

void expect_values(std::span<const float> actual, const std::vector<float>& expected) {
  ASSERT_EQ(actual.size(), expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i) {
    EXPECT_FLOAT_EQ(actual[i], expected[i]) << "at " << i;
  }
}

void expect_near(const std::vector<double>& actual, const std::vector<double>& expected,
                 double tolerance = 1e-6) {
  ASSERT_EQ(actual.size(), expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i) {
    EXPECT_NEAR(actual[i], expected[i], tolerance) << "at " << i;
  }
}

void check_basic_asset(const Asset& asset) {
  const Skeleton& skeleton = asset.skeleton;
  ASSERT_EQ(skeleton.joint_count(), 3u);
  EXPECT_EQ(skeleton.joint_names()[0], "root");
  EXPECT_EQ(skeleton.joint_names()[1], "node_1");
  EXPECT_EQ(skeleton.joint_names()[2], "morph");
  EXPECT_EQ(std::vector<std::int32_t>(skeleton.parents().begin(), skeleton.parents().end()),
            (std::vector<std::int32_t>{kNoParent, 0, 0}));
  EXPECT_EQ(skeleton.rest_pose()[0].scale, glm::vec3(2, 2, 2));
  EXPECT_EQ(skeleton.rest_pose()[1].translation, glm::vec3(1, 2, 3));
  EXPECT_EQ(skeleton.rest_pose()[2].translation, glm::vec3(0, 0, 0));

  ASSERT_EQ(asset.clips.size(), 1u);
  const Clip& clip = asset.clips[0];
  EXPECT_EQ(clip.name(), "Move");
  EXPECT_FLOAT_EQ(clip.start_time(), 0.0f);
  EXPECT_FLOAT_EQ(clip.duration(), 2.0f);
  ASSERT_EQ(clip.channels().size(), 4u);

  const Channel& translation = clip.channels()[0];
  EXPECT_EQ(translation.target.joint, 1);
  EXPECT_EQ(translation.target.path, TargetPath::kTranslation);
  EXPECT_EQ(translation.track.interpolation(), Interpolation::kLinear);
  expect_values(translation.track.times(), {0, 1, 2});
  expect_values(translation.track.values(), {0, 0, 0, 1, 0, 0, 1, 2, 0});
  // Halfway between (1, 0, 0) and (1, 2, 0).
  expect_near(sample(translation.track, 1.5), {1, 1, 0});

  const Channel& rotation = clip.channels()[1];
  EXPECT_EQ(rotation.target.joint, 1);
  EXPECT_EQ(rotation.target.path, TargetPath::kRotation);
  EXPECT_EQ(rotation.track.type(), ValueType::kQuat);
  EXPECT_EQ(rotation.track.interpolation(), Interpolation::kStep);
  expect_near(sample(rotation.track, 0.99), {0, 0, 0, 1});
  expect_near(sample(rotation.track, 1.0), {0, 0, kHalfSqrt2, kHalfSqrt2});

  const Channel& scale = clip.channels()[2];
  EXPECT_EQ(scale.target.joint, 0);
  EXPECT_EQ(scale.target.path, TargetPath::kScale);
  EXPECT_EQ(scale.track.interpolation(), Interpolation::kCubic);
  expect_values(scale.track.values(), {1, 1, 1, 2, 2, 2});
  expect_values(scale.track.in_tangents(), {9, 9, 9, 0, 0.25f, 0});
  expect_values(scale.track.out_tangents(), {0.5f, 0, 0, 7, 7, 7});
  // glTF's cubic spline at t = 1 (s = 1/2 of a 2 s interval): p = h00 p0 + h10 Δt b0 + h01 p1 +
  // h11 Δt a1 with h00 = h01 = 1/2, h10 = 1/8, h11 = −1/8, Δt = 2:
  //   x = 0.5 + 0.125·2·0.5 + 1 − 0.125·2·0 = 1.625, y = 0.5 + 1 − 0.125·2·0.25 = 1.4375, z = 1.5.
  expect_near(sample(scale.track, 1.0), {1.625, 1.4375, 1.5});

  const Channel& weights = clip.channels()[3];
  EXPECT_EQ(weights.target.joint, 2);
  EXPECT_EQ(weights.target.path, TargetPath::kWeights);
  EXPECT_EQ(weights.track.components(), 2);
  expect_near(sample(weights.track, 0.5), {0.25, 0.75});
  expect_near(sample(weights.track, 1.5), {0.75, 0.25});
}

TEST(GltfImport, ReadsEveryPathAndInterpolationFromGltfText) {
  Result<Asset> asset = load_text(basic().gltf_text());
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  EXPECT_EQ(asset->name, "test.gltf");
  check_basic_asset(*asset);
  EXPECT_TRUE(asset->warnings.empty());
}

TEST(GltfImport, ReadsTheSameFromGlb) {
  Result<Asset> asset = load_glb(basic().glb());
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  check_basic_asset(*asset);
}

TEST(GltfImport, LoadFileNamesTheAssetByStemAndDetectsGlb) {
  TempDir dir("gltf_import");
  const auto glb = dir.write("Walker.glb", basic().glb());
  Result<Asset> asset = gltf::load_file(glb);
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  EXPECT_EQ(asset->name, "Walker");
  check_basic_asset(*asset);
  // A GLB is recognised by its magic even under another extension.
  const auto renamed = dir.write("Walker.bin.gltf", basic().glb());
  Result<Asset> again = gltf::load_file(renamed);
  ASSERT_TRUE(again.ok()) << again.error().message;
  EXPECT_EQ(again->name, "Walker.bin");
}

TEST(GltfImport, ExternalBufferFileNextToTheGltf) {
  TempDir dir("gltf_import");
  GltfBuilder b = basic();
  Json document = b.document;
  document["buffers"] = Json::array({{{"byteLength", b.bin.size()}, {"uri", "my%20data.bin"}}});
  dir.write("my data.bin", b.bin);
  const auto file = dir.write("scene.gltf", document.dump());
  Result<Asset> asset = gltf::load_file(file);
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  check_basic_asset(*asset);

  // In a URI '+' is a plus sign (tinygltf alone would read it as a space) and %25 is '%'.
  document["buffers"][0]["uri"] = "a+b%25.bin";
  dir.write("a+b%.bin", b.bin);
  asset = gltf::load_file(dir.write("plus.gltf", document.dump()));
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  check_basic_asset(*asset);
}

TEST(GltfImport, UnnamedAnimationsAreNamedByIndex) {
  Json document = basic().gltf();
  document["animations"][0].erase("name");
  document["animations"].push_back(document["animations"][0]);
  Result<Asset> asset = load_json(document);
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  ASSERT_EQ(asset->clips.size(), 2u);
  EXPECT_EQ(asset->clips[0].name(), "0");
  EXPECT_EQ(asset->clips[1].name(), "1");
}

TEST(GltfImport, ClipTimeLineStartsAtZeroOrAtAnEarlierFirstKey) {
  BasicOptions late;
  late.translation_times = {0.5f, 1, 3};
  // The other channels start at 0, so only the end moves.
  Result<Asset> asset = load_text(basic(late).gltf_text());
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  EXPECT_FLOAT_EQ(asset->clips[0].start_time(), 0.0f);
  EXPECT_FLOAT_EQ(asset->clips[0].duration(), 3.0f);

  BasicOptions early;
  early.translation_times = {-1, 1, 2};
  asset = load_text(basic(early).gltf_text());
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  EXPECT_FLOAT_EQ(asset->clips[0].start_time(), -1.0f);
  EXPECT_FLOAT_EQ(asset->clips[0].duration(), 3.0f);
}

// A document with one node and one channel whose output accessor the test supplies.
GltfBuilder one_channel(const std::string& path, const std::function<int(GltfBuilder&)>& output,
                        std::vector<float> times = {0, 1},
                        const std::string& interpolation = "LINEAR") {
  GltfBuilder b;
  const int input = b.add_floats(times, "SCALAR");
  const int out = output(b);
  b.document["nodes"] = Json::array({{{"name", "n"}}});
  b.document["animations"] = Json::array(
      {{{"samplers",
         Json::array({{{"input", input}, {"output", out}, {"interpolation", interpolation}}})},
        {"channels", Json::array({{{"sampler", 0}, {"target", {{"node", 0}, {"path", path}}}}})}}});
  return b;
}

template <class T>
std::vector<float> weights_from_integers(const std::vector<T>& raw, int component_type) {
  GltfBuilder b = one_channel("weights", [&](GltfBuilder& g) {
    return g.add_integers(raw, component_type, "SCALAR", true);
  });
  Result<Asset> asset = load_text(b.gltf_text());
  EXPECT_TRUE(asset.ok()) << asset.error().message;
  if (!asset.ok()) return {};
  const Track& track = asset->clips[0].channels()[0].track;
  EXPECT_EQ(track.components(), 3);  // 6 values over 2 keys
  return {track.values().begin(), track.values().end()};
}

// The glTF 2.0 normalisation formulas: signed c ↦ max(c / (2^(n−1) − 1), −1), unsigned
// c ↦ c / (2^n − 1).
TEST(GltfImport, NormalizedIntegerWeights) {
  expect_values(weights_from_integers<std::int8_t>({-128, -127, 0, 64, 127, 1}, testing::kByte),
                {-1, -1, 0, float(64 / 127.0), 1, float(1 / 127.0)});
  expect_values(weights_from_integers<std::uint8_t>({0, 51, 255, 1, 2, 3}, testing::kUnsignedByte),
                {0, 0.2f, 1, float(1 / 255.0), float(2 / 255.0), float(3 / 255.0)});
  expect_values(
      weights_from_integers<std::int16_t>({-32768, -32767, 16384, 32767, 0, 1}, testing::kShort),
      {-1, -1, float(16384 / 32767.0), 1, 0, float(1 / 32767.0)});
  expect_values(
      weights_from_integers<std::uint16_t>({0, 65535, 13107, 1, 2, 3}, testing::kUnsignedShort),
      {0, 1, 0.2f, float(1 / 65535.0), float(2 / 65535.0), float(3 / 65535.0)});
}

TEST(GltfImport, NormalizedIntegerRotations) {
  GltfBuilder b = one_channel("rotation", [](GltfBuilder& g) {
    return g.add_integers<std::int8_t>({0, 0, 0, 127, 0, 0, -128, 0}, testing::kByte, "VEC4", true);
  });
  Result<Asset> asset = load_text(b.gltf_text());
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  expect_values(asset->clips[0].channels()[0].track.values(), {0, 0, 0, 1, 0, 0, -1, 0});

  b = one_channel("rotation", [](GltfBuilder& g) {
    return g.add_integers<std::uint16_t>({0, 0, 0, 65535, 65535, 0, 0, 0}, testing::kUnsignedShort,
                                         "VEC4", true);
  });
  asset = load_text(b.gltf_text());
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  expect_values(asset->clips[0].channels()[0].track.values(), {0, 0, 0, 1, 1, 0, 0, 0});
}

TEST(GltfImport, IntegerOutputsMustBeNormalizedAndOnlyForRotationAndWeights) {
  GltfBuilder b = one_channel("weights", [](GltfBuilder& g) {
    return g.add_integers<std::uint8_t>({0, 255}, testing::kUnsignedByte, "SCALAR", false);
  });
  expect_error(load_text(b.gltf_text()),
               {"test.gltf: ", "output accessor 1", "not marked normalized"});

  b = one_channel("translation", [](GltfBuilder& g) {
    return g.add_integers<std::int8_t>({0, 0, 0, 0, 1, 2, 3, 0}, testing::kByte, "VEC3", true);
  });
  // 8 bytes hold two VEC3 of BYTE (with padding the accessor ignores).
  b.document["accessors"][1]["count"] = 2;
  expect_error(load_text(b.gltf_text()), {"output accessor 1", "BYTE", "FLOAT is needed here"});

  GltfBuilder times = one_channel("weights", [](GltfBuilder& g) {
    return g.add_floats({0, 1}, "SCALAR");
  });
  const int ushort_times =
      times.add_integers<std::uint16_t>({0, 1}, testing::kUnsignedShort, "SCALAR", true);
  times.document["animations"][0]["samplers"][0]["input"] = ushort_times;
  expect_error(load_text(times.gltf_text()),
               {"input accessor 2", "UNSIGNED_SHORT", "FLOAT is needed here"});
}

TEST(GltfImport, InterleavedBufferViewWithByteStride) {
  GltfBuilder b = one_channel("translation", [](GltfBuilder& g) {
    const int view = g.add_view(bytes_of(std::vector<float>{1, 2, 3, -9, 4, 5, 6, -9}), 16);
    return g.add_accessor(
        {{"bufferView", view}, {"componentType", testing::kFloat}, {"count", 2}, {"type", "VEC3"}});
  });
  Result<Asset> asset = load_text(b.gltf_text());
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  expect_values(asset->clips[0].channels()[0].track.values(), {1, 2, 3, 4, 5, 6});
}

// A channel whose output is a sparse SCALAR float accessor of four elements: the given indices
// (of Index's component type) and values, over zeros or over a dense base.
template <class Index>
GltfBuilder sparse_weights(std::vector<Index> indices, std::vector<float> values,
                           std::vector<float> base = {}) {
  constexpr int index_type = sizeof(Index) == 1 ? testing::kUnsignedByte : testing::kUnsignedShort;
  return one_channel("weights", [=](GltfBuilder& g) {
    Json accessor = {{"componentType", testing::kFloat}, {"count", 4}, {"type", "SCALAR"}};
    if (!base.empty()) accessor["bufferView"] = g.add_view(bytes_of(base));
    const int index_view = g.add_view(bytes_of(indices));
    const int value_view = g.add_view(bytes_of(values));
    accessor["sparse"] = {{"count", indices.size()},
                          {"indices", {{"bufferView", index_view}, {"componentType", index_type}}},
                          {"values", {{"bufferView", value_view}}}};
    return g.add_accessor(accessor);
  });
}

TEST(GltfImport, SparseAccessors) {
  // Zeros (no bufferView) with elements 1 and 2 replaced.
  Result<Asset> asset = load_text(sparse_weights<std::uint8_t>({1, 2}, {0.5f, 0.75f}).gltf_text());
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  expect_values(asset->clips[0].channels()[0].track.values(), {0, 0.5f, 0.75f, 0});

  // Dense data with elements 0 and 3 replaced.
  asset = load_text(sparse_weights<std::uint16_t>({0, 3}, {9, 8}, {1, 2, 3, 4}).gltf_text());
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  expect_values(asset->clips[0].channels()[0].track.values(), {9, 2, 3, 8});

  // Broken sparse data.
  expect_error(load_text(sparse_weights<std::uint8_t>({1, 4}, {0.5f, 0.75f}).gltf_text()),
               {"sparse index 1 is 4, out of range"});
  const GltfBuilder unsorted = sparse_weights<std::uint8_t>({2, 1}, {0.5f, 0.75f});
  expect_error(load_text(unsorted.gltf_text()), {"sparse indices must be strictly increasing"});
  Json short_values = unsorted.gltf();
  short_values["accessors"][1]["sparse"]["count"] = 3;
  expect_error(load_json(short_values), {"sparse indices", "do not fit in bufferView"});
}

TEST(GltfImport, AnimationPointerChannelsAreSkippedWithAWarning) {
  Json document = basic().gltf();
  Json& channels = document["animations"][0]["channels"];
  const Json pointer = {
      {"sampler", 3},
      {"target",
       {{"path", "pointer"},
        {"extensions", {{"KHR_animation_pointer", {{"pointer", "/materials/0/alphaCutoff"}}}}}}}};
  channels.insert(channels.begin() + 1, pointer);
  Result<Asset> asset = load_json(document);
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  ASSERT_EQ(asset->warnings.size(), 1u);
  EXPECT_NE(asset->warnings[0].find("animation 0 'Move' channel 1"), std::string::npos)
      << asset->warnings[0];
  EXPECT_NE(asset->warnings[0].find("'pointer'"), std::string::npos) << asset->warnings[0];
  check_basic_asset(*asset);  // the other four channels, in file order
}

TEST(GltfImport, NonUnitRotationKeysAreNormalisedWithAWarningOrRefused) {
  GltfBuilder b = one_channel("rotation", [](GltfBuilder& g) {
    return g.add_floats({0, 0, 0, 2, 0, 0.6f, 0, 0.8f}, "VEC4");
  });
  Result<Asset> asset = load_text(b.gltf_text());
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  expect_values(asset->clips[0].channels()[0].track.values(), {0, 0, 0, 1, 0, 0.6f, 0, 0.8f});
  ASSERT_EQ(asset->warnings.size(), 1u);
  EXPECT_NE(asset->warnings[0].find("test.gltf: animation 0 channel 0"), std::string::npos)
      << asset->warnings[0];

  gltf::ImportOptions refuse;
  refuse.non_unit_quat = NonUnitQuatPolicy::kRefuse;
  expect_error(load_text(b.gltf_text(), refuse),
               {"animation 0 channel 0", "not a unit quaternion"});
}

TEST(GltfImport, NodeMatrixIsDecomposedIntoTrs) {
  // T = (1, 2, 3), R = 90° about Z, S = (2, 3, 4): the columns of T·R·S are R's columns scaled,
  // R e_x = e_y and R e_y = −e_x, written column-major.
  Json document = basic().gltf();
  document["nodes"][1].erase("translation");
  document["nodes"][1]["matrix"] = {0, 2, 0, 0, -3, 0, 0, 0, 0, 0, 4, 0, 1, 2, 3, 1};
  Result<Asset> asset = load_json(document);
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  const Transform& rest = asset->skeleton.rest_pose()[1];
  EXPECT_NEAR(glm::length(rest.translation - glm::vec3(1, 2, 3)), 0.0f, 1e-6f);
  EXPECT_NEAR(glm::length(rest.scale - glm::vec3(2, 3, 4)), 0.0f, 1e-6f);
  EXPECT_TRUE(same_rotation(rest.rotation, glm::quat(kHalfSqrt2, 0, 0, kHalfSqrt2), 1e-6f));

  // A mirroring (negative determinant) goes into a negative scale; T·R·S rebuilds the matrix.
  document["nodes"][1]["matrix"] = {0, -2, 0, 0, -3, 0, 0, 0, 0, 0, 4, 0, 1, 2, 3, 1};
  asset = load_json(document);
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  EXPECT_NEAR(glm::length(asset->skeleton.rest_pose()[1].scale - glm::vec3(-2, 3, 4)), 0.0f, 1e-6f);
  const glm::mat4 rebuilt = to_matrix(asset->skeleton.rest_pose()[1]);
  for (int c = 0; c < 4; ++c) {
    for (int r = 0; r < 4; ++r) {
      EXPECT_NEAR(rebuilt[c][r], document["nodes"][1]["matrix"][c * 4 + r].get<float>(), 1e-6f)
          << "column " << c << " row " << r;
    }
  }

  // A zero scale leaves one axis free; any completion rebuilds the same matrix.
  document["nodes"][1]["matrix"] = {0, 2, 0, 0, -3, 0, 0, 0, 0, 0, 0, 0, 1, 2, 3, 1};
  asset = load_json(document);
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  EXPECT_NEAR(glm::length(asset->skeleton.rest_pose()[1].scale - glm::vec3(2, 3, 0)), 0.0f, 1e-6f);
  EXPECT_TRUE(same_rotation(asset->skeleton.rest_pose()[1].rotation,
                            glm::quat(kHalfSqrt2, 0, 0, kHalfSqrt2), 1e-6f));
}

TEST(GltfImport, NodeMatrixWithShearOrProjectionIsRefused) {
  Json document = basic().gltf();
  document["nodes"][1].erase("translation");
  document["nodes"][1]["matrix"] = {1, 0, 0, 0, 0.5, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  expect_error(load_json(document), {"test.gltf: node 1: ", "shear", "columns 0 and 1"});
  document["nodes"][1]["matrix"] = {1, 0, 0, 0.5, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  expect_error(load_json(document), {"node 1: ", "not affine"});
  document["nodes"][1]["matrix"] = {1, 0, 0, 0, 0, 1, 0, 0};
  expect_error(load_json(document), {"node 1: ", "'matrix' must be an array of 16 numbers"});
  document["nodes"][1]["matrix"] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  document["nodes"][1]["translation"] = {1, 2, 3};
  expect_error(load_json(document), {"node 1: ", "both a matrix and"});
}

TEST(GltfImport, NodeRestRotationIsNormalisedOrRefused) {
  Json document = basic().gltf();
  document["nodes"][0]["rotation"] = {0, 0, 0, 2};
  Result<Asset> asset = load_json(document);
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  EXPECT_EQ(asset->skeleton.rest_pose()[0].rotation, glm::quat(1, 0, 0, 0));
  ASSERT_EQ(asset->warnings.size(), 1u);
  EXPECT_NE(asset->warnings[0].find("node 0 'root'"), std::string::npos);
  document["nodes"][0]["rotation"] = {0, 0, 0, 0};
  expect_error(load_json(document), {"node 0 'root'", "zero quaternion"});
}

// --- Broken files ----------------------------------------------------------------------------

TEST(GltfBroken, TruncatedGlbAtEveryLength) {
  const Bytes glb = basic().glb();
  for (std::size_t length = 0; length < glb.size(); ++length) {
    const Bytes cut(glb.begin(), glb.begin() + std::ptrdiff_t(length));
    Result<Asset> asset = load_glb(cut);
    ASSERT_FALSE(asset.ok()) << "length " << length;
    EXPECT_NE(asset.error().message.find("test.glb: truncated GLB"), std::string::npos)
        << "length " << length << ": " << asset.error().message;
  }
}

TEST(GltfBroken, GlbCutInsideAChunkWithAConsistentHeader) {
  // The header's length is patched to the cut, so the chunk checks must catch it.
  const Bytes glb = basic().glb();
  const std::uint32_t json_length = testing::u32_at(glb, 12);
  for (std::size_t length = 20; length < glb.size(); ++length) {
    Bytes cut(glb.begin(), glb.begin() + std::ptrdiff_t(length));
    for (int i = 0; i < 4; ++i) cut[8 + i] = std::uint8_t(length >> (8 * i));
    Result<Asset> asset = load_glb(cut);
    ASSERT_FALSE(asset.ok()) << "length " << length;
    const std::string& message = asset.error().message;
    if (length < 20 + json_length) {
      EXPECT_NE(message.find("the JSON chunk claims"), std::string::npos) << message;
    } else if (length == 20 + json_length) {
      EXPECT_NE(message.find("buffer 0: it has no uri and the GLB has no BIN chunk"),
                std::string::npos)
          << message;
    } else if (length < 20 + json_length + 8) {
      EXPECT_NE(message.find("too few for a chunk header"), std::string::npos) << message;
    } else {
      EXPECT_NE(message.find("chunk 1 claims"), std::string::npos) << message;
    }
  }
}

TEST(GltfBroken, GlbHeaderProblems) {
  Bytes glb = basic().glb();
  Bytes bad_magic = glb;
  bad_magic[0] = 'x';
  expect_error(load_glb(bad_magic), {"test.glb: ", "does not start with the GLB magic"});
  Bytes version = glb;
  version[4] = 1;
  expect_error(load_glb(version), {"GLB container version 1 is not supported"});
  Bytes not_json = glb;
  not_json[16] = 'X';
  expect_error(load_glb(not_json), {"the first GLB chunk is not the JSON chunk"});
  // Trailing bytes after the declared length are ignored with a warning.
  Bytes trailing = glb;
  trailing.insert(trailing.end(), {1, 2, 3});
  Result<Asset> asset = load_glb(trailing);
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  ASSERT_EQ(asset->warnings.size(), 1u);
  EXPECT_NE(asset->warnings[0].find("3 bytes after the end of the GLB"), std::string::npos);
}

TEST(GltfBroken, CorruptedJson) {
  const std::string text = basic().gltf_text();
  expect_error(load_text(text.substr(0, text.size() / 2)),
               {"test.gltf: bad JSON: ", "parse error"});
  std::string garbled = text;
  garbled[0] = 'x';
  expect_error(load_text(garbled), {"bad JSON", "line 1, column 1"});
  expect_error(load_text(""), {"bad JSON", "empty"});
  expect_error(load_text("[1, 2]"), {"bad JSON: the top level is not an object"});
  // Corruption inside a GLB's JSON chunk.
  Bytes glb = basic().glb();
  glb[20] = '#';
  expect_error(load_glb(glb), {"test.glb: bad JSON"});
  // Nesting that would overflow a recursive parser's stack.
  Json document = basic().gltf();
  std::string deep = std::string(100000, '[') + std::string(100000, ']');
  std::string nested = document.dump();
  nested.insert(1, "\"extras\":" + deep + ",");
  expect_error(load_text(nested), {"bad JSON: nested deeper than"});
}

TEST(GltfBroken, AssetVersionAndRequiredExtensions) {
  Json document = basic().gltf();
  document.erase("asset");
  expect_error(load_json(document), {"'asset' is missing"});
  document = basic().gltf();
  document["asset"]["version"] = "1.0";
  expect_error(load_json(document), {"glTF 1.0 is not supported"});
  document = basic().gltf();
  document["extensionsRequired"] = {"EXT_meshopt_compression"};
  expect_error(load_json(document), {"required extension EXT_meshopt_compression"});
}

TEST(GltfBroken, AccessorIndexOutOfRange) {
  Json document = basic().gltf();
  document["animations"][0]["samplers"][2]["input"] = 99;
  expect_error(load_json(document),
               {"test.gltf: animation 0 'Move' sampler 2: input 99 is out of range (the file has 8 "
                "accessors)"});
  // An index that tinygltf would narrow to int (2^32 → 0) is out of range, not node 0.
  document = basic().gltf();
  document["animations"][0]["channels"][0]["target"]["node"] = 4294967296ull;
  expect_error(load_json(document), {"channel 0 target: node 4294967296 is out of range"});
  document = basic().gltf();
  document["animations"][0]["samplers"][0]["output"] = -1;
  expect_error(load_json(document), {"sampler 0: 'output' must be an index", "-1"});
  document = basic().gltf();
  document["animations"][0]["samplers"][0]["output"] = 1.0;
  expect_error(load_json(document), {"sampler 0: 'output' must be an index"});
  document = basic().gltf();
  document["animations"][0]["channels"][1]["sampler"] = 4;
  expect_error(load_json(document), {"channel 1: sampler 4 is out of range"});
}

TEST(GltfBroken, BufferViewAndBufferIndexOutOfRange) {
  Json document = basic().gltf();
  document["accessors"][3]["bufferView"] = 99;
  expect_error(load_json(document), {"accessor 3: bufferView 99 is out of range (the file has 8"});
  document = basic().gltf();
  document["accessors"][3]["sparse"] = {
      {"count", 1},
      {"indices", {{"bufferView", 0}, {"componentType", testing::kUnsignedByte}}},
      {"values", {{"bufferView", 12}}}};
  expect_error(load_json(document), {"accessor 3 sparse values: bufferView 12 is out of range"});
  document = basic().gltf();
  document["bufferViews"][2]["buffer"] = 3;
  expect_error(load_json(document), {"bufferView 2: buffer 3 is out of range (the file has 1"});
}

TEST(GltfBroken, BufferTooShort) {
  // A bufferView past the end of its buffer.
  Json document = basic().gltf();
  document["bufferViews"][7]["byteLength"] =
      document["bufferViews"][7]["byteLength"].get<int>() + 4;
  expect_error(load_json(document), {"bufferView 7: bytes", "run past the end of buffer 0"});
  // An accessor past the end of its bufferView.
  document = basic().gltf();
  document["accessors"][0]["count"] = 4;
  expect_error(load_json(document), {"channel 0: sampler 0 input accessor 0: 4 elements of 4 "
                                     "bytes",
                                     "do not fit in bufferView 0 (12 bytes)"});
  // A data URI shorter than byteLength.
  document = basic().gltf();
  document["buffers"][0]["byteLength"] = document["buffers"][0]["byteLength"].get<int>() + 8;
  expect_error(load_json(document), {"buffer 0: its data URI holds", "but byteLength is"});
  // A GLB buffer longer than the BIN chunk.
  GltfBuilder b = basic();
  Json glb_document = b.document;
  glb_document["buffers"] = Json::array({{{"byteLength", b.bin.size() + 64}}});
  expect_error(load_glb(testing::make_glb(glb_document, b.bin)),
               {"test.glb: buffer 0: byteLength", "is larger than the GLB BIN chunk"});
  // A zero-length GLB buffer (tinygltf 2.7.0 throws std::out_of_range on it, PR #548).
  glb_document["buffers"] = Json::array({{{"byteLength", 0}}});
  expect_error(load_glb(testing::make_glb(glb_document, b.bin)),
               {"buffer 0: byteLength must be at least 1"});
  // Only buffer 0 of a GLB may use the BIN chunk.
  glb_document["buffers"] = Json::array({{{"byteLength", b.bin.size()}}, {{"byteLength", 4}}});
  expect_error(load_glb(testing::make_glb(glb_document, b.bin)),
               {"buffer 1: it has no uri (only buffer 0 of a GLB may use the BIN chunk)"});
}

TEST(GltfBroken, BadDataUris) {
  Json document = basic().gltf();
  std::string uri = document["buffers"][0]["uri"];
  uri[uri.find(',') + 3] = '*';
  document["buffers"][0]["uri"] = uri;
  expect_error(load_json(document), {"buffer 0: the data URI has a character that is not base64"});
  document = basic().gltf();
  document["buffers"][0]["uri"] = "data:text/html;base64,AAAA";
  expect_error(load_json(document), {"buffer 0: unsupported data URI 'data:text/html;base64'"});
  document = basic().gltf();
  document["buffers"][0].erase("uri");
  expect_error(load_json(document), {"buffer 0: it has no uri"});
  document = basic().gltf();
  document["buffers"][0]["uri"] = "https://example.com/x.bin";
  expect_error(load_json(document), {"buffer 0: uri", "is not a relative file reference"});
  document["buffers"][0]["uri"] = "/etc/hostname";
  expect_error(load_json(document), {"buffer 0: uri", "is not a relative file reference"});
}

TEST(GltfBroken, MissingOrWrongSizedBinFile) {
  TempDir dir("gltf_broken");
  GltfBuilder b = basic();
  Json document = b.document;
  document["buffers"] = Json::array({{{"byteLength", b.bin.size()}, {"uri", "scene.bin"}}});
  const auto file = dir.write("scene.gltf", document.dump());
  expect_error(gltf::load_file(file),
               {"scene.gltf: buffer 0: external file 'scene.bin' not found"});
  Bytes shorter(b.bin.begin(), b.bin.end() - 4);
  dir.write("scene.bin", shorter);
  expect_error(gltf::load_file(file),
               {"buffer 0: external file 'scene.bin' has", "bytes but byteLength is"});
  expect_error(gltf::load_file(dir.path() / "absent.glb"), {"absent.glb: no such file"});
}

TEST(GltfBroken, MismatchedInputAndOutputCounts) {
  Json document = basic().gltf();
  document["accessors"][1]["count"] = 2;
  expect_error(load_json(document),
               {"test.gltf: animation 0 'Move' channel 0: sampler 0: input accessor 0 has 3 keys "
                "but output accessor 1 has 2 values"});
  document = basic().gltf();
  document["accessors"][5]["count"] = 5;  // CUBICSPLINE needs 3 per key
  expect_error(load_json(document), {"channel 2: sampler 2: input accessor 4 has 2 keys but "
                                     "output accessor 5 has 5 values",
                                     "CUBICSPLINE needs 3"});
  document = basic().gltf();
  document["accessors"][7]["count"] = 5;  // weights: not a multiple of 3 keys
  expect_error(load_json(document), {"channel 3: sampler 3: input accessor 6 has 3 keys but "
                                     "output accessor 7 has 5 values, not a multiple of 3 keys"});
  document = basic().gltf();
  document["meshes"][0]["primitives"][0]["targets"].push_back(Json::object());
  document["meshes"][0]["weights"].push_back(0);
  expect_error(load_json(document), {"channel 3: 2 weights per key, but mesh 0 of node 2 has 3 "
                                     "morph targets"});
}

TEST(GltfBroken, KeyTimesAndValues) {
  BasicOptions decreasing;
  decreasing.translation_times = {0, 2, 1};
  expect_error(load_text(basic(decreasing).gltf_text()),
               {"test.gltf: animation 0 'Move' channel 0", "strictly increasing", "key 2"});
  BasicOptions equal;
  equal.translation_times = {0, 1, 1};
  expect_error(load_text(basic(equal).gltf_text()), {"channel 0", "strictly increasing"});
  BasicOptions nan_value;
  nan_value.translations[4] = std::numeric_limits<float>::quiet_NaN();
  expect_error(load_text(basic(nan_value).gltf_text()),
               {"animation 0 'Move' channel 0", "key 1 component 1 is not finite"});
  BasicOptions infinite_time;
  infinite_time.translation_times[2] = std::numeric_limits<float>::infinity();
  expect_error(load_text(basic(infinite_time).gltf_text()),
               {"channel 0", "key 2 has a non-finite time"});
}

TEST(GltfBroken, UnknownInterpolation) {
  Json document = basic().gltf();
  document["animations"][0]["samplers"][1]["interpolation"] = "BEZIER";
  expect_error(load_json(document), {"test.gltf: animation 0 'Move' sampler 1: unknown "
                                     "interpolation 'BEZIER' (expected STEP, LINEAR or "
                                     "CUBICSPLINE)"});
}

TEST(GltfBroken, ChannelTargets) {
  Json document = basic().gltf();
  document["animations"][0]["channels"][2]["target"]["node"] = 7;
  expect_error(load_json(document), {"animation 0 'Move' channel 2 target: node 7 is out of range "
                                     "(the file has 3 nodes)"});
  document = basic().gltf();
  document["animations"][0]["channels"][2]["target"].erase("node");
  expect_error(load_json(document), {"channel 2: the target has no node"});
  document = basic().gltf();
  document["animations"][0]["channels"][2]["target"] = {{"node", 1}, {"path", "translation"}};
  expect_error(load_json(document), {"animation 0 'Move': ", "channels 0 and 2 both drive"});
  document = basic().gltf();
  document["accessors"][1]["type"] = "VEC4";
  document["accessors"][1]["count"] = 2;
  expect_error(load_json(document), {"output accessor 1 is VEC4, expected VEC3"});
  document = basic().gltf();
  document["animations"][0].erase("samplers");
  expect_error(load_json(document), {"test.gltf: animation 0 'Move': 'samplers' is missing"});
}

TEST(GltfBroken, NodeHierarchy) {
  Json document = basic().gltf();
  document["nodes"][1]["children"] = {2};
  expect_error(load_json(document), {"node 2 is a child of both node 0 and node 1"});
  document = basic().gltf();
  document["nodes"][1]["children"] = {1};
  expect_error(load_json(document), {"node 1: it lists itself as a child"});
  document = basic().gltf();
  document["nodes"][1]["children"] = {0};  // 0 → 1 → 0
  expect_error(load_json(document), {"test.gltf: nodes: skeleton: ", "cycle"});
  document = basic().gltf();
  document["nodes"][1]["children"] = {"x"};
  expect_error(load_json(document), {"node 1: child '\"x\"' is not a node index"});
  document = basic().gltf();
  document["nodes"][1]["translation"] = {1, 2};
  expect_error(load_json(document), {"node 1: 'translation' must be an array of 3 numbers"});
  document = basic().gltf();
  document["nodes"][2]["mesh"] = 5;
  expect_error(load_json(document), {"node 2 'morph': mesh 5 is out of range (the file has 1"});
}

TEST(GltfBroken, ImagesAreNotReadSoTheirBrokenBufferViewsCannotHurt) {
  // tinygltf 2.7.0 reads an image's bufferView without a bounds check (fixed later, PR #512).
  Json document = basic().gltf();
  document["images"] = Json::array({{{"bufferView", 7}, {"mimeType", "image/png"}}});
  document["bufferViews"][7]["byteOffset"] = 0;
  document["textures"] = Json::array({{{"source", 0}}});
  Result<Asset> asset = load_json(document);
  ASSERT_TRUE(asset.ok()) << asset.error().message;
  EXPECT_EQ(asset->clips.size(), 1u);
}

// Seeded random corruption of a valid file: every result is an asset or an error naming the file,
// never a crash (AddressSanitizer catches out-of-bounds reads when the suite runs under it).
TEST(GltfBroken, RandomCorruptionNeverCrashes) {
  std::mt19937 random(12345);
  const Bytes glb = basic().glb();
  const std::string text = basic().gltf_text();
  int errors = 0;
  for (int round = 0; round < 400; ++round) {
    Bytes mutated = round % 2 == 0 ? glb : bytes_of(text);
    const int flips = 1 + int(random() % 4);
    for (int f = 0; f < flips; ++f) {
      mutated[random() % mutated.size()] = std::uint8_t(random());
    }
    Result<Asset> asset = gltf::load_memory(mutated, "fuzz", round % 2 == 0);
    if (!asset.ok()) {
      ++errors;
      EXPECT_EQ(asset.error().message.rfind("fuzz: ", 0), 0u) << asset.error().message;
    }
  }
  EXPECT_GT(errors, 0);
}

}  // namespace
}  // namespace inbetween
