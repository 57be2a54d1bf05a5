// The exporter's mesh and skin (gltf_export.h with a SkinnedMesh), read back with tinygltf's own
// loader (independent of our importer): the demo library as the server serves it
// (demo::demo_glb()), what our importer makes of it, and every rule a mesh must keep.
#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include "demo/test_assets.h"
#include "inbetween/demo_mesh.h"
#include "inbetween/demo_rig.h"
#include "inbetween/gltf_export.h"
#include "inbetween/gltf_import.h"

namespace inbetween {
namespace {

using testing_assets::make_mode_asset;
using testing_assets::TempDir;

tinygltf::Model parse_glb(const std::string& bytes) {
  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  std::string error, warning;
  EXPECT_TRUE(loader.LoadBinaryFromMemory(&model, &error, &warning,
                                          reinterpret_cast<const unsigned char*>(bytes.data()),
                                          static_cast<unsigned int>(bytes.size())))
      << error;
  EXPECT_TRUE(warning.empty()) << warning;
  return model;
}

std::string as_string(const std::vector<std::uint8_t>& bytes) {
  return std::string(bytes.begin(), bytes.end());
}

std::size_t components_of(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR:
      return 1;
    case TINYGLTF_TYPE_VEC3:
      return 3;
    case TINYGLTF_TYPE_VEC4:
      return 4;
    case TINYGLTF_TYPE_MAT4:
      return 16;
  }
  ADD_FAILURE() << "unexpected accessor type " << type;
  return 0;
}

// An accessor's components as T, read as the spec lays them out (tightly packed, little-endian).
template <class T>
std::vector<T> read_accessor(const tinygltf::Model& model, int index, int component_type) {
  const tinygltf::Accessor& accessor = model.accessors.at(std::size_t(index));
  EXPECT_EQ(accessor.componentType, component_type);
  const tinygltf::BufferView& view = model.bufferViews.at(std::size_t(accessor.bufferView));
  EXPECT_EQ(view.byteStride, 0u);
  const std::size_t n = accessor.count * components_of(accessor.type);
  const std::size_t start = view.byteOffset + accessor.byteOffset;
  EXPECT_EQ(start % sizeof(T), 0u);
  EXPECT_EQ(view.byteOffset % 4, 0u) << "views start on 4-byte boundaries";
  EXPECT_LE(n * sizeof(T), view.byteLength);
  std::vector<T> out(n);
  const std::vector<unsigned char>& data = model.buffers.at(std::size_t(view.buffer)).data;
  if (start + n * sizeof(T) > data.size()) {
    ADD_FAILURE() << "accessor " << index << " runs past its buffer";
    return {};
  }
  std::memcpy(out.data(), data.data() + start, n * sizeof(T));
  return out;
}

template <class Value>
std::vector<float> flat(const std::vector<Value>& values) {
  std::vector<float> out(values.size() * (sizeof(Value) / sizeof(float)));
  std::memcpy(out.data(), values.data(), out.size() * sizeof(float));
  return out;
}

struct Demo {
  Asset asset = demo::make_demo_asset();
  SkinnedMesh mesh = *demo::make_demo_mesh(asset.skeleton);
};

TEST(DemoGlb, IsTheExportOfTheDemoAssetWithItsBodyAndIsBuiltOnce) {
  const Demo demo;
  const auto bytes = gltf::write_to_string(demo.asset, gltf::FileFormat::kGlb, &demo.mesh);
  ASSERT_TRUE(bytes.ok()) << bytes.error().message;
  const std::vector<std::uint8_t>& glb = demo::demo_glb();
  EXPECT_EQ(as_string(glb), *bytes);
  EXPECT_EQ(&demo::demo_glb(), &glb) << "later calls return the kept bytes";
  EXPECT_EQ(as_string(glb).substr(0, 4), "glTF");
}

TEST(DemoGlb, HasTheBodyAsAMeshSkinnedToAll58Joints) {
  const Demo demo;
  const tinygltf::Model model = parse_glb(as_string(demo::demo_glb()));
  const std::size_t joints = demo.asset.skeleton.joint_count();
  ASSERT_EQ(joints, 58u);

  // The joints' nodes, then the mesh's node: a scene root without a transform or children.
  ASSERT_EQ(model.nodes.size(), joints + 1);
  const tinygltf::Node& body = model.nodes.back();
  EXPECT_EQ(body.name, "DemoRigBody");
  EXPECT_TRUE(body.translation.empty() && body.rotation.empty() && body.scale.empty() &&
              body.matrix.empty());
  EXPECT_TRUE(body.children.empty());
  ASSERT_EQ(model.scenes.size(), 1u);
  const std::vector<int>& roots = model.scenes[0].nodes;
  EXPECT_EQ(roots, (std::vector<int>{0, int(joints)})) << "Hips and the body";
  for (std::size_t j = 0; j < joints; ++j) {
    EXPECT_EQ(model.nodes[j].name, demo.asset.skeleton.joint_names()[j]);
    EXPECT_EQ(model.nodes[j].mesh, -1);
    EXPECT_EQ(model.nodes[j].skin, -1);
  }

  ASSERT_EQ(model.skins.size(), 1u);
  ASSERT_EQ(body.skin, 0);
  const tinygltf::Skin& skin = model.skins[0];
  std::vector<int> every_joint(joints);
  for (std::size_t j = 0; j < joints; ++j) every_joint[j] = int(j);
  EXPECT_EQ(skin.joints, every_joint);
  EXPECT_EQ(skin.skeleton, 0) << "the root joint, Hips";
  EXPECT_EQ(model.accessors.at(std::size_t(skin.inverseBindMatrices)).type, TINYGLTF_TYPE_MAT4);
  EXPECT_EQ(read_accessor<float>(model, skin.inverseBindMatrices, TINYGLTF_COMPONENT_TYPE_FLOAT),
            flat(demo.mesh.inverse_bind_matrices));

  ASSERT_EQ(model.meshes.size(), 1u);
  ASSERT_EQ(body.mesh, 0);
  ASSERT_EQ(model.meshes[0].primitives.size(), 1u);
  const tinygltf::Primitive& primitive = model.meshes[0].primitives[0];
  EXPECT_EQ(primitive.mode, TINYGLTF_MODE_TRIANGLES);
  EXPECT_EQ(primitive.attributes.size(), 4u);
  const int position = primitive.attributes.at("POSITION");
  EXPECT_EQ(read_accessor<float>(model, position, TINYGLTF_COMPONENT_TYPE_FLOAT),
            flat(demo.mesh.positions));
  const tinygltf::Accessor& position_accessor = model.accessors.at(std::size_t(position));
  ASSERT_EQ(position_accessor.minValues.size(), 3u);
  ASSERT_EQ(position_accessor.maxValues.size(), 3u);
  for (int c = 0; c < 3; ++c) {
    float lo = std::numeric_limits<float>::max(), hi = std::numeric_limits<float>::lowest();
    for (const glm::vec3& p : demo.mesh.positions) {
      lo = std::min(lo, p[c]);
      hi = std::max(hi, p[c]);
    }
    EXPECT_EQ(position_accessor.minValues[std::size_t(c)], double(lo));
    EXPECT_EQ(position_accessor.maxValues[std::size_t(c)], double(hi));
  }
  EXPECT_EQ(
      read_accessor<float>(model, primitive.attributes.at("NORMAL"), TINYGLTF_COMPONENT_TYPE_FLOAT),
      flat(demo.mesh.normals));
  EXPECT_EQ(read_accessor<float>(model, primitive.attributes.at("WEIGHTS_0"),
                                 TINYGLTF_COMPONENT_TYPE_FLOAT),
            flat(demo.mesh.weights));
  // 58 joints fit in unsigned bytes; unused slots (weight 0) hold joint 0.
  const std::vector<std::uint8_t> written = read_accessor<std::uint8_t>(
      model, primitive.attributes.at("JOINTS_0"), TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE);
  ASSERT_EQ(written.size(), demo.mesh.joints.size() * 4);
  for (std::size_t v = 0; v < demo.mesh.joints.size(); ++v) {
    for (std::size_t k = 0; k < 4; ++k) {
      const bool used = demo.mesh.weights[v][int(k)] > 0.0f;
      ASSERT_EQ(written[v * 4 + k], used ? demo.mesh.joints[v][k] : 0u) << v << " " << k;
    }
  }
  const std::vector<std::uint16_t> indices = read_accessor<std::uint16_t>(
      model, primitive.indices, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT);
  EXPECT_EQ(std::vector<std::uint32_t>(indices.begin(), indices.end()), demo.mesh.indices);

  ASSERT_EQ(model.materials.size(), 1u);
  ASSERT_EQ(primitive.material, 0);
  const tinygltf::PbrMetallicRoughness& pbr = model.materials[0].pbrMetallicRoughness;
  ASSERT_EQ(pbr.baseColorFactor.size(), 4u);
  for (int c = 0; c < 4; ++c) {
    EXPECT_EQ(pbr.baseColorFactor[std::size_t(c)], double(demo.mesh.base_color[c]));
  }
  EXPECT_EQ(pbr.metallicFactor, 0.0);
  EXPECT_EQ(model.animations.size(), 3u);
}

// Our importer takes every node as a joint (gltf_import.h) except a trailing, unanimated one the
// exporter marks as drawing the skeleton (extras.inbetween_joint = false): the body's node. So the
// file imports as the demo's 58 joints and its clips exactly as they were.
TEST(DemoGlb, ImportsAsTheDemoJointsAndClips) {
  const Demo demo;
  const std::vector<std::uint8_t>& glb = demo::demo_glb();
  Result<Asset> loaded = gltf::load_memory(glb, "DemoRig", /*binary=*/true);
  ASSERT_TRUE(loaded.ok()) << loaded.error().message;
  const Skeleton& a = loaded->skeleton;
  const Skeleton& b = demo.asset.skeleton;
  ASSERT_EQ(a.joint_count(), b.joint_count());
  for (std::size_t j = 0; j < b.joint_count(); ++j) {
    EXPECT_EQ(a.joint_names()[j], b.joint_names()[j]);
    EXPECT_EQ(a.parents()[j], b.parents()[j]);
    EXPECT_EQ(a.rest_pose()[j].translation, b.rest_pose()[j].translation);
    EXPECT_EQ(a.rest_pose()[j].rotation, b.rest_pose()[j].rotation);
    EXPECT_EQ(a.rest_pose()[j].scale, b.rest_pose()[j].scale);
  }
  EXPECT_EQ(a.joint_names().back(), b.joint_names().back()) << "no DemoRigBody joint";

  ASSERT_EQ(loaded->clips.size(), demo.asset.clips.size());
  for (std::size_t c = 0; c < demo.asset.clips.size(); ++c) {
    const Clip& p = loaded->clips[c];
    const Clip& q = demo.asset.clips[c];
    SCOPED_TRACE(q.name());
    EXPECT_EQ(p.name(), q.name());
    EXPECT_EQ(p.duration(), q.duration());
    ASSERT_EQ(p.channels().size(), q.channels().size());
    for (std::size_t i = 0; i < q.channels().size(); ++i) {
      const Channel& x = p.channels()[i];
      const Channel& y = q.channels()[i];
      EXPECT_EQ(x.target.joint, y.target.joint);
      EXPECT_EQ(x.target.path, y.target.path);
      EXPECT_EQ(x.track.interpolation(), y.track.interpolation());
      EXPECT_TRUE(std::ranges::equal(x.track.times(), y.track.times()));
      // The importer may renormalise a unit quaternion key, which can move its last bit.
      const float tolerance = y.track.type() == ValueType::kQuat ? 1e-7f : 0.0f;
      ASSERT_EQ(x.track.values().size(), y.track.values().size());
      for (std::size_t k = 0; k < y.track.values().size(); ++k) {
        EXPECT_NEAR(x.track.values()[k], y.track.values()[k], tolerance) << "channel " << i;
      }
      EXPECT_TRUE(std::ranges::equal(x.track.in_tangents(), y.track.in_tangents()));
      EXPECT_TRUE(std::ranges::equal(x.track.out_tangents(), y.track.out_tangents()));
    }
  }
}

// One triangle on make_mode_asset()'s two joints ("Root", "Child"), valid as it stands; the
// error tests below break one rule each.
SkinnedMesh triangle_mesh() {
  SkinnedMesh mesh;
  mesh.name = "Tri";
  mesh.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  mesh.normals = {{0, 0, 1}, {0, 0, 1}, {0, 0, 1}};
  // Vertex 1 names joint 1 in a slot of weight 0, which must be written as joint 0.
  mesh.joints = {{0, 0, 0, 0}, {1, 1, 0, 0}, {0, 1, 0, 0}};
  mesh.weights = {{1, 0, 0, 0}, {1, 0, 0, 0}, {0.25f, 0.75f, 0, 0}};
  mesh.indices = {0, 1, 2};
  mesh.inverse_bind_matrices = {glm::mat4(1.0f), glm::mat4(1.0f)};
  mesh.base_color = {1.0f, 0.5f, 0.0f, 1.0f};
  return mesh;
}

TEST(GltfExportMesh, ATriangleOnTwoJointsWithPaddingAfterItsIndices) {
  const Asset asset = make_mode_asset();
  const SkinnedMesh mesh = triangle_mesh();
  const auto bytes = gltf::write_to_string(asset, gltf::FileFormat::kGlb, &mesh);
  ASSERT_TRUE(bytes.ok()) << bytes.error().message;
  const tinygltf::Model model = parse_glb(*bytes);
  // The mode asset's joints have morph weights, so placeholder meshes come first.
  ASSERT_EQ(model.nodes.size(), 3u);
  const tinygltf::Node& node = model.nodes[2];
  EXPECT_EQ(node.name, "Tri");
  const tinygltf::Primitive& primitive = model.meshes.at(std::size_t(node.mesh)).primitives.at(0);
  EXPECT_EQ(read_accessor<std::uint8_t>(model, primitive.attributes.at("JOINTS_0"),
                                        TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE),
            (std::vector<std::uint8_t>{0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0}));
  // Three 16-bit indices are 6 bytes; the inverse bind matrices after them start 4-byte aligned.
  EXPECT_EQ(read_accessor<std::uint16_t>(model, primitive.indices,
                                         TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT),
            (std::vector<std::uint16_t>{0, 1, 2}));
  const tinygltf::Skin& skin = model.skins.at(std::size_t(node.skin));
  EXPECT_EQ(skin.joints, (std::vector<int>{0, 1}));
  EXPECT_EQ(skin.skeleton, 0);
  EXPECT_EQ(read_accessor<float>(model, skin.inverseBindMatrices, TINYGLTF_COMPONENT_TYPE_FLOAT),
            flat(mesh.inverse_bind_matrices));
  for (const tinygltf::BufferView& view : model.bufferViews) EXPECT_EQ(view.byteOffset % 4, 0u);
}

TEST(GltfExportMesh, ManyJointsTakeShortJointIndicesAndManyVerticesIntIndices) {
  // A chain of 300 joints, and a mesh of 65,535 vertices: 65,535 itself cannot be a 16-bit index
  // (it is the primitive restart value), so 32-bit indices are needed.
  constexpr std::size_t kJoints = 300, kVertices = 65535;
  std::vector<std::string> names;
  std::vector<std::int32_t> parents;
  for (std::size_t j = 0; j < kJoints; ++j) {
    names.push_back("J" + std::to_string(j));
    parents.push_back(j == 0 ? kNoParent : std::int32_t(j - 1));
  }
  Asset asset;
  asset.name = "Chain";
  asset.skeleton = *Skeleton::make(names, parents, std::vector<Transform>(kJoints));
  SkinnedMesh mesh;
  for (std::size_t v = 0; v < kVertices; ++v) {
    mesh.positions.push_back({float(v % 256), float(v / 256), 0.0f});
    mesh.joints.push_back({std::uint16_t(v % kJoints), 0, 0, 0});
    mesh.weights.push_back({1, 0, 0, 0});
  }
  mesh.indices = {0, 1, std::uint32_t(kVertices - 1)};
  mesh.inverse_bind_matrices.assign(kJoints, glm::mat4(1.0f));
  const auto bytes = gltf::write_to_string(asset, gltf::FileFormat::kGlb, &mesh);
  ASSERT_TRUE(bytes.ok()) << bytes.error().message;
  const tinygltf::Model model = parse_glb(*bytes);
  const tinygltf::Primitive& primitive = model.meshes.at(0).primitives.at(0);
  EXPECT_TRUE(primitive.attributes.count("NORMAL") == 0) << "the mesh has no normals";
  const std::vector<std::uint16_t> joints = read_accessor<std::uint16_t>(
      model, primitive.attributes.at("JOINTS_0"), TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT);
  ASSERT_EQ(joints.size(), kVertices * 4);
  EXPECT_EQ(joints[299 * 4], 299);
  EXPECT_EQ(
      read_accessor<std::uint32_t>(model, primitive.indices, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT),
      mesh.indices);
}

struct BrokenMesh {
  const char* what;
  void (*mutate)(SkinnedMesh&);
  const char* message;  // a part of the error
};

TEST(GltfExportMesh, EachBrokenRuleIsAnErrorNamingTheMeshAndWhere) {
  const Asset asset = make_mode_asset();
  const BrokenMesh cases[] = {
      {"no vertices",
       [](SkinnedMesh& m) {
         m = SkinnedMesh{};
         m.name = "Tri";
       },
       "has no vertices"},
      {"a position is NaN",
       [](SkinnedMesh& m) { m.positions[1].y = std::numeric_limits<float>::quiet_NaN(); },
       "vertex 1: position is not finite"},
      {"fewer normals", [](SkinnedMesh& m) { m.normals.pop_back(); }, "has 2 normals for 3"},
      {"a normal too long",
       [](SkinnedMesh& m) {
         m.normals[2] = {0, 0, 2};
       },
       "vertex 2: normal is not of unit length (length 2)"},
      {"fewer weights", [](SkinnedMesh& m) { m.weights.pop_back(); },
       "has 3 joint and 2 weight entries for 3 positions"},
      {"a joint past the skeleton", [](SkinnedMesh& m) { m.joints[2][1] = 2; },
       "vertex 2: influence 1 names joint 2, but the skeleton has 2 joints"},
      {"a negative weight",
       [](SkinnedMesh& m) {
         m.weights[2] = {1.25f, -0.25f, 0, 0};
       },
       "vertex 2: weight 1 is -0.25"},
      {"weights summing to 0.9",
       [](SkinnedMesh& m) {
         m.weights[0] = {0.9f, 0, 0, 0};
       },
       "vertex 0: weights sum to 0.9, not 1"},
      {"no weight at all",
       [](SkinnedMesh& m) {
         m.weights[1] = {0, 0, 0, 0};
       },
       "vertex 1: every weight is 0"},
      {"one joint twice",
       [](SkinnedMesh& m) {
         m.joints[2] = {1, 1, 0, 0};
       },
       "vertex 2: joint 1 'Child' has two non-zero weights (influences 0 and 1)"},
      {"two indices", [](SkinnedMesh& m) { m.indices.pop_back(); },
       "has 2 indices, which is not a positive multiple of 3"},
      {"an index past the vertices", [](SkinnedMesh& m) { m.indices[2] = 3; },
       "index 2 is 3, but there are only 3 vertices"},
      {"one inverse bind matrix", [](SkinnedMesh& m) { m.inverse_bind_matrices.pop_back(); },
       "has 1 inverse bind matrices, but the skeleton has 2 joints"},
      {"a projective inverse bind matrix",
       [](SkinnedMesh& m) { m.inverse_bind_matrices[1][0][3] = 0.5f; },
       "the inverse bind matrix of joint 1 'Child' is not a finite affine matrix"},
      {"a colour above 1", [](SkinnedMesh& m) { m.base_color.g = 1.5f; },
       "base colour component 1 is 1.5, outside [0, 1]"},
  };
  const TempDir dir;
  for (const BrokenMesh& broken : cases) {
    SCOPED_TRACE(broken.what);
    SkinnedMesh mesh = triangle_mesh();
    broken.mutate(mesh);
    const auto bytes = gltf::write_to_string(asset, gltf::FileFormat::kGlb, &mesh);
    ASSERT_FALSE(bytes.ok());
    const std::string& message = bytes.error().message;
    EXPECT_EQ(message.rfind("glTF export of 'Modes': mesh 'Tri'", 0), 0u) << message;
    EXPECT_NE(message.find(broken.message), std::string::npos) << message;
    // save_file refuses it the same way, and leaves no file.
    EXPECT_FALSE(gltf::save_file(dir.path() / "broken.glb", asset, &mesh).ok());
    EXPECT_FALSE(std::filesystem::exists(dir.path() / "broken.glb"));
  }
}

}  // namespace
}  // namespace inbetween
