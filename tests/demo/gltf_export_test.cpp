// glTF export, checked by reading the written bytes back with tinygltf's own loader (independent
// of our importer): the structure the glTF 2.0 spec asks for, and every float as stored.
#include "inbetween/gltf_export.h"

#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <string>
#include <vector>

#include "demo/test_assets.h"
#include "inbetween/demo_rig.h"

namespace inbetween {
namespace {

using testing_assets::make_mode_asset;
using testing_assets::TempDir;

tinygltf::Model parse(const std::string& bytes, gltf::FileFormat format) {
  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  std::string error, warning;
  const bool ok =
      format == gltf::FileFormat::kGlb
          ? loader.LoadBinaryFromMemory(&model, &error, &warning,
                                        reinterpret_cast<const unsigned char*>(bytes.data()),
                                        static_cast<unsigned int>(bytes.size()))
          : loader.LoadASCIIFromString(&model, &error, &warning, bytes.data(),
                                       static_cast<unsigned int>(bytes.size()), "");
  EXPECT_TRUE(ok) << error;
  EXPECT_TRUE(warning.empty()) << warning;
  return model;
}

int type_components(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR:
      return 1;
    case TINYGLTF_TYPE_VEC2:
      return 2;
    case TINYGLTF_TYPE_VEC3:
      return 3;
    case TINYGLTF_TYPE_VEC4:
      return 4;
  }
  return 0;
}

// The floats of an accessor, read the way the spec lays them out (tightly packed float32).
std::vector<float> read_floats(const tinygltf::Model& model, int accessor_index) {
  const tinygltf::Accessor& accessor = model.accessors.at(accessor_index);
  EXPECT_EQ(accessor.componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
  const tinygltf::BufferView& view = model.bufferViews.at(accessor.bufferView);
  const tinygltf::Buffer& buffer = model.buffers.at(view.buffer);
  const std::size_t n = accessor.count * type_components(accessor.type);
  EXPECT_TRUE(view.byteStride == 0 ||
              view.byteStride == std::size_t(type_components(accessor.type) * 4));
  const std::size_t start = view.byteOffset + accessor.byteOffset;
  EXPECT_LE(start + n * 4, view.byteOffset + view.byteLength);
  EXPECT_LE(view.byteOffset + view.byteLength, buffer.data.size());
  EXPECT_EQ(start % 4, 0u) << "accessor data must be aligned to its component size";
  std::vector<float> out(n);
  std::memcpy(out.data(), buffer.data.data() + start, n * 4);
  return out;
}

std::vector<float> as_vector(std::span<const float> s) { return {s.begin(), s.end()}; }

const char* expected_interpolation(const Track& track) {
  if (track.interpolation() == Interpolation::kStep) return "STEP";
  if (track.interpolation() == Interpolation::kCubic && track.key_count() > 1) {
    return "CUBICSPLINE";
  }
  return "LINEAR";
}

// Checks the model against the asset: nodes, hierarchy, rest pose, and every animation's
// samplers and floats, exactly.
void expect_model_matches(const tinygltf::Model& model, const Asset& asset) {
  const Skeleton& skeleton = asset.skeleton;
  EXPECT_EQ(model.asset.version, "2.0");
  ASSERT_EQ(model.nodes.size(), skeleton.joint_count());
  ASSERT_EQ(model.scenes.size(), 1u);
  std::set<int> roots(model.scenes[0].nodes.begin(), model.scenes[0].nodes.end());
  std::vector<int> parent_of(model.nodes.size(), -1);
  for (std::size_t n = 0; n < model.nodes.size(); ++n) {
    for (int child : model.nodes[n].children) {
      ASSERT_EQ(parent_of.at(child), -1) << "node " << child << " has two parents";
      parent_of[child] = int(n);
    }
  }
  for (std::size_t j = 0; j < skeleton.joint_count(); ++j) {
    const tinygltf::Node& node = model.nodes[j];
    EXPECT_EQ(node.name, skeleton.joint_names()[j]);
    EXPECT_EQ(parent_of[j], skeleton.parents()[j]) << node.name;
    EXPECT_EQ(roots.count(int(j)) == 1, skeleton.parents()[j] == kNoParent) << node.name;
    EXPECT_TRUE(node.matrix.empty());
    const Transform& rest = skeleton.rest_pose()[j];
    // Absent TRS properties mean their defaults.
    const std::vector<double> t =
        node.translation.empty() ? std::vector<double>{0, 0, 0} : node.translation;
    const std::vector<double> r =
        node.rotation.empty() ? std::vector<double>{0, 0, 0, 1} : node.rotation;
    const std::vector<double> s = node.scale.empty() ? std::vector<double>{1, 1, 1} : node.scale;
    for (int c = 0; c < 3; ++c) {
      EXPECT_EQ(float(t[c]), rest.translation[c]) << node.name;
      EXPECT_EQ(double(float(t[c])), t[c]) << "translation written with more than float precision";
      EXPECT_EQ(float(s[c]), rest.scale[c]) << node.name;
    }
    EXPECT_EQ(float(r[0]), rest.rotation.x);
    EXPECT_EQ(float(r[1]), rest.rotation.y);
    EXPECT_EQ(float(r[2]), rest.rotation.z);
    EXPECT_EQ(float(r[3]), rest.rotation.w);
  }

  ASSERT_EQ(model.animations.size(), asset.clips.size());
  for (std::size_t a = 0; a < asset.clips.size(); ++a) {
    const Clip& clip = asset.clips[a];
    const tinygltf::Animation& animation = model.animations[a];
    SCOPED_TRACE(clip.name());
    EXPECT_EQ(animation.name, clip.name());
    ASSERT_EQ(animation.channels.size(), clip.channels().size());
    for (std::size_t i = 0; i < clip.channels().size(); ++i) {
      const Channel& channel = clip.channels()[i];
      const Track& track = channel.track;
      const tinygltf::AnimationChannel& out = animation.channels[i];
      SCOPED_TRACE("channel " + std::to_string(i));
      EXPECT_EQ(out.target_node, channel.target.joint);
      EXPECT_EQ(out.target_path, to_string(channel.target.path));
      const tinygltf::AnimationSampler& sampler = animation.samplers.at(out.sampler);
      EXPECT_EQ(sampler.interpolation, expected_interpolation(track));

      // The input: float times with min and max, as the spec requires of sampler inputs.
      const tinygltf::Accessor& input = model.accessors.at(sampler.input);
      EXPECT_EQ(input.type, TINYGLTF_TYPE_SCALAR);
      EXPECT_EQ(read_floats(model, sampler.input), as_vector(track.times()));
      ASSERT_EQ(input.minValues.size(), 1u);
      ASSERT_EQ(input.maxValues.size(), 1u);
      EXPECT_EQ(input.minValues[0], double(track.start_time()));
      EXPECT_EQ(input.maxValues[0], double(track.end_time()));

      // The output: values (weights: scalars, one per morph target per key), and for
      // CUBICSPLINE each key's in-tangent, value and out-tangent in that order.
      const tinygltf::Accessor& output = model.accessors.at(sampler.output);
      const std::vector<float> floats = read_floats(model, sampler.output);
      const std::size_t c = std::size_t(track.components());
      switch (channel.target.path) {
        case TargetPath::kTranslation:
        case TargetPath::kScale:
          EXPECT_EQ(output.type, TINYGLTF_TYPE_VEC3);
          break;
        case TargetPath::kRotation:
          EXPECT_EQ(output.type, TINYGLTF_TYPE_VEC4);
          break;
        default:
          EXPECT_EQ(output.type, TINYGLTF_TYPE_SCALAR);
          break;
      }
      if (sampler.interpolation == "CUBICSPLINE") {
        ASSERT_EQ(floats.size(), 3 * track.key_count() * c);
        for (std::size_t k = 0; k < track.key_count(); ++k) {
          for (std::size_t m = 0; m < c; ++m) {
            EXPECT_EQ(floats[(3 * k + 0) * c + m], track.in_tangents()[k * c + m]);
            EXPECT_EQ(floats[(3 * k + 1) * c + m], track.values()[k * c + m]);
            EXPECT_EQ(floats[(3 * k + 2) * c + m], track.out_tangents()[k * c + m]);
          }
        }
      } else {
        EXPECT_EQ(floats, as_vector(track.values()));
      }
      EXPECT_EQ(output.count * type_components(output.type), floats.size());

      // A weights target needs a mesh with one morph target per weight.
      if (channel.target.path == TargetPath::kWeights) {
        const tinygltf::Node& node = model.nodes.at(channel.target.joint);
        ASSERT_GE(node.mesh, 0);
        const tinygltf::Mesh& mesh = model.meshes.at(node.mesh);
        ASSERT_FALSE(mesh.primitives.empty());
        for (const tinygltf::Primitive& primitive : mesh.primitives) {
          EXPECT_EQ(primitive.targets.size(), c);
          ASSERT_TRUE(primitive.attributes.count("POSITION"));
          const tinygltf::Accessor& position =
              model.accessors.at(primitive.attributes.at("POSITION"));
          EXPECT_EQ(position.minValues.size(), 3u) << "POSITION accessors need min and max";
          EXPECT_EQ(position.maxValues.size(), 3u);
          for (const auto& target : primitive.targets) {
            const int displacement = target.at("POSITION");
            EXPECT_EQ(model.accessors.at(displacement).count, position.count);
            for (float d : read_floats(model, displacement)) EXPECT_EQ(d, 0.0f);
          }
        }
        EXPECT_EQ(mesh.weights, std::vector<double>(c, 0.0));
      }
    }
  }
}

TEST(GltfExport, FormatFollowsTheExtension) {
  EXPECT_EQ(*gltf::format_from_path("a/b/DemoRig.glb"), gltf::FileFormat::kGlb);
  EXPECT_EQ(*gltf::format_from_path("x.GLTF"), gltf::FileFormat::kGltf);
  const auto bad = gltf::format_from_path("x.fbx");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find(".fbx"), std::string::npos) << bad.error().message;
  EXPECT_FALSE(gltf::format_from_path("noextension").ok());
}

TEST(GltfExport, DemoAssetAsGlbIsABinaryGltfWithEveryFloatAsStored) {
  const Asset asset = demo::make_demo_asset();
  const auto bytes = gltf::write_to_string(asset, gltf::FileFormat::kGlb);
  ASSERT_TRUE(bytes.ok()) << bytes.error().message;
  // GLB header: magic "glTF", version 2, total length.
  ASSERT_GE(bytes->size(), 20u);
  EXPECT_EQ(bytes->substr(0, 4), "glTF");
  std::uint32_t version = 0, length = 0;
  std::memcpy(&version, bytes->data() + 4, 4);
  std::memcpy(&length, bytes->data() + 8, 4);
  EXPECT_EQ(version, 2u);
  EXPECT_EQ(length, bytes->size());
  EXPECT_EQ(bytes->size() % 4, 0u);
  const tinygltf::Model model = parse(*bytes, gltf::FileFormat::kGlb);
  ASSERT_EQ(model.buffers.size(), 1u);
  EXPECT_TRUE(model.buffers[0].uri.empty()) << "a GLB keeps its buffer in the BIN chunk";
  expect_model_matches(model, asset);
}

TEST(GltfExport, DemoAssetAsGltfEmbedsItsBufferAsBase64) {
  const Asset asset = demo::make_demo_asset();
  const auto bytes = gltf::write_to_string(asset, gltf::FileFormat::kGltf);
  ASSERT_TRUE(bytes.ok()) << bytes.error().message;
  EXPECT_EQ(bytes->front(), '{');
  EXPECT_NE(bytes->find("\"uri\": \"data:application/octet-stream;base64,"), std::string::npos);
  const tinygltf::Model model = parse(*bytes, gltf::FileFormat::kGltf);
  expect_model_matches(model, asset);
}

TEST(GltfExport, BakedTracksShareOneInputAccessor) {
  const Asset asset = demo::make_demo_asset();
  const auto bytes = gltf::write_to_string(asset, gltf::FileFormat::kGlb);
  ASSERT_TRUE(bytes.ok());
  const tinygltf::Model model = parse(*bytes, gltf::FileFormat::kGlb);
  const tinygltf::Animation& walk = model.animations.at(0);
  ASSERT_EQ(walk.name, "walk");
  std::set<int> inputs;
  for (const auto& sampler : walk.samplers) inputs.insert(sampler.input);
  EXPECT_EQ(inputs.size(), 1u);
}

TEST(GltfExport, EveryInterpolationModeAndWeights) {
  const Asset asset = make_mode_asset();
  for (gltf::FileFormat format : {gltf::FileFormat::kGlb, gltf::FileFormat::kGltf}) {
    const auto bytes = gltf::write_to_string(asset, format);
    ASSERT_TRUE(bytes.ok()) << bytes.error().message;
    const tinygltf::Model model = parse(*bytes, format);
    expect_model_matches(model, asset);
    // The interpolations written, in the asset's channel order (see test_assets.h).
    std::vector<std::string> modes;
    for (const auto& channel : model.animations.at(0).channels) {
      modes.push_back(model.animations[0].samplers.at(channel.sampler).interpolation);
    }
    EXPECT_EQ(modes, (std::vector<std::string>{"STEP", "LINEAR", "CUBICSPLINE", "LINEAR",
                                               "CUBICSPLINE", "LINEAR", "STEP", "LINEAR"}));
    // Joints whose weights are animated share one placeholder mesh per morph target count.
    EXPECT_EQ(model.meshes.size(), 1u);
  }
}

// Builders of small assets that cannot be exported.
Asset with_clip(std::vector<Channel> channels, std::size_t joints = 2) {
  Asset asset = make_mode_asset();
  asset.clips.clear();
  auto clip = Clip::make("bad", std::move(channels), joints);
  EXPECT_TRUE(clip.ok()) << clip.error().message;
  asset.clips.push_back(std::move(*clip));
  return asset;
}

Channel float_channel(std::int32_t joint, TargetPath path, std::vector<float> times,
                      std::vector<float> values, int components = 1, std::string property = {}) {
  Channel channel;
  channel.target.joint = joint;
  channel.target.path = path;
  channel.target.property = std::move(property);
  auto track = Track::make(ValueType::kFloat, Interpolation::kLinear, times, values, components);
  EXPECT_TRUE(track.ok()) << track.error().message;
  channel.track = std::move(*track);
  return channel;
}

void expect_refused(const Asset& asset, std::initializer_list<const char*> words) {
  for (gltf::FileFormat format : {gltf::FileFormat::kGlb, gltf::FileFormat::kGltf}) {
    const auto bytes = gltf::write_to_string(asset, format);
    ASSERT_FALSE(bytes.ok());
    for (const char* word : words) {
      EXPECT_NE(bytes.error().message.find(word), std::string::npos)
          << "'" << word << "' missing from: " << bytes.error().message;
    }
  }
}

TEST(GltfExport, RefusesPropertyChannelsWhichCoreGltfCannotExpress) {
  expect_refused(
      with_clip({float_channel(1, TargetPath::kProperty, {0.0f, 1.0f}, {0.0f, 1.0f}, 1,
                               "material.emissive_strength")}),
      {"clip 'bad'", "material.emissive_strength", "KHR_animation_pointer", "joint 1 'Child'"});
}

TEST(GltfExport, RefusesAClipWithoutChannels) {
  expect_refused(with_clip({}), {"clip 'bad'", "no channels"});
}

TEST(GltfExport, RefusesNegativeKeyTimes) {
  expect_refused(with_clip({float_channel(0, TargetPath::kWeights, {-0.5f, 1.0f}, {0.0f, 1.0f})}),
                 {"clip 'bad'", "negative", "-0.5"});
}

TEST(GltfExport, RefusesDisagreeingMorphTargetCounts) {
  Asset asset = make_mode_asset();  // animates 3 weights on joint 1
  auto clip = Clip::make("two_weights",
                         {float_channel(1, TargetPath::kWeights, {0.0f, 1.0f}, {0, 0, 1, 1}, 2)},
                         asset.skeleton.joint_count());
  ASSERT_TRUE(clip.ok()) << clip.error().message;
  asset.clips.push_back(std::move(*clip));
  expect_refused(asset, {"clip 'two_weights'", "2 targets", "3 targets"});
}

TEST(GltfExport, RefusesNonUnitRestRotations) {
  Asset asset = make_mode_asset();
  std::vector<Transform> rest(asset.skeleton.rest_pose().begin(), asset.skeleton.rest_pose().end());
  rest[1].rotation = glm::quat(2.0f, 0.0f, 0.0f, 0.0f);
  auto skeleton = Skeleton::make({"Root", "Child"}, {kNoParent, 0}, rest);
  ASSERT_TRUE(skeleton.ok());
  asset.skeleton = std::move(*skeleton);
  expect_refused(asset, {"joint 1 'Child'", "unit quaternion"});
}

TEST(GltfExport, ARigWithoutClipsIsNodesOnly) {
  Asset asset = make_mode_asset();
  asset.clips.clear();
  const auto bytes = gltf::write_to_string(asset, gltf::FileFormat::kGlb);
  ASSERT_TRUE(bytes.ok()) << bytes.error().message;
  const tinygltf::Model model = parse(*bytes, gltf::FileFormat::kGlb);
  EXPECT_TRUE(model.buffers.empty()) << "glTF buffers must not be empty, so none is written";
  EXPECT_TRUE(model.animations.empty());
  expect_model_matches(model, asset);
}

TEST(GltfExport, SaveFileWritesTheFormatOfTheExtensionAndLeavesNothingElse) {
  const TempDir dir;
  const Asset asset = make_mode_asset();
  for (const char* name : {"rig.glb", "rig.gltf"}) {
    const std::filesystem::path path = dir.path() / name;
    const Status status = gltf::save_file(path, asset);
    ASSERT_TRUE(status.ok()) << status.error().message;
    std::ifstream file(path, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(file)), {});
    const auto expected = gltf::write_to_string(asset, *gltf::format_from_path(path));
    EXPECT_EQ(bytes, *expected) << name;
  }
  // Saving again replaces the file in place.
  ASSERT_TRUE(gltf::save_file(dir.path() / "rig.glb", demo::make_demo_asset()).ok());
  std::set<std::string> files;
  for (const auto& entry : std::filesystem::directory_iterator(dir.path())) {
    files.insert(entry.path().filename().string());
  }
  EXPECT_EQ(files, (std::set<std::string>{"rig.glb", "rig.gltf"}));
}

TEST(GltfExport, SaveFileReportsWhereItFailed) {
  const TempDir dir;
  const Asset asset = make_mode_asset();
  const Status missing_dir = gltf::save_file(dir.path() / "no" / "such" / "dir" / "a.glb", asset);
  ASSERT_FALSE(missing_dir.ok());
  EXPECT_NE(missing_dir.error().message.find("a.glb"), std::string::npos);
  const Status bad_extension = gltf::save_file(dir.path() / "a.obj", asset);
  ASSERT_FALSE(bad_extension.ok());
  EXPECT_NE(bad_extension.error().message.find(".obj"), std::string::npos);
  // A refused asset leaves no file behind.
  Asset refused = with_clip({});
  ASSERT_FALSE(gltf::save_file(dir.path() / "refused.glb", refused).ok());
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

}  // namespace
}  // namespace inbetween
