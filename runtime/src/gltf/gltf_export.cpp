#include "inbetween/gltf_export.h"

#include <tiny_gltf.h>

#include <algorithm>
#include <bit>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <span>
#include <sstream>
#include <system_error>
#include <utility>
#include <vector>

namespace inbetween::gltf {

namespace {

// glTF buffers are little-endian; the accessors below copy floats as they sit in memory.
static_assert(std::endian::native == std::endian::little,
              "glTF export assumes a little-endian host");

constexpr int kArrayBuffer = TINYGLTF_TARGET_ARRAY_BUFFER;
constexpr int kElementArrayBuffer = TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER;

// The mesh's vectors are copied into the buffer as they sit in memory, as tightly packed floats.
static_assert(sizeof(glm::vec3) == 3 * sizeof(float) && sizeof(glm::vec4) == 4 * sizeof(float) &&
                  sizeof(glm::mat4) == 16 * sizeof(float),
              "glm vectors and matrices must be tightly packed floats");

// The material of a SkinnedMesh: a plain matte dielectric in its base colour.
constexpr double kMeshMetallic = 0.0;
constexpr double kMeshRoughness = 0.8;
// How far from unit length a normal may be (glTF's validator allows about 0.0067).
constexpr float kNormalUnitTolerance = 1e-3f;

std::string joint_label(const Skeleton& skeleton, std::int32_t joint) {
  std::string label = "joint " + std::to_string(joint);
  if (joint >= 0 && std::size_t(joint) < skeleton.joint_count()) {
    label += " '" + skeleton.joint_names()[joint] + "'";
  }
  return label;
}

// Builds the tinygltf model: one buffer holding every accessor's floats, one buffer view per
// accessor (all data is float32, so every offset is 4-byte aligned without padding).
class ModelBuilder {
 public:
  // mesh may be null (no geometry); otherwise it must outlive the builder.
  ModelBuilder(const Asset& asset, const SkinnedMesh* mesh) : asset_(asset), mesh_(mesh) {}

  Result<tinygltf::Model> build() && {
    if (Status s = check_asset(); !s) return s.error();
    if (mesh_ != nullptr) {
      if (Status s = check_mesh(*mesh_); !s) return s.error();
    }
    add_nodes();
    for (std::size_t c = 0; c < asset_.clips.size(); ++c) add_animation(asset_.clips[c]);
    // The mesh's data comes after the animations', so an export without a mesh is byte for byte
    // what it was before meshes existed.
    if (mesh_ != nullptr) add_skinned_mesh(*mesh_);
    if (!data_.empty()) {
      tinygltf::Buffer buffer;
      buffer.data = std::move(data_);
      model_.buffers.push_back(std::move(buffer));
    }
    model_.asset.version = "2.0";
    model_.asset.generator = "Inbetween";
    return std::move(model_);
  }

 private:
  // Everything that could make the file invalid or lossy is refused up front, so the writer
  // below has no failure paths of its own.
  Status check_asset() {
    const Skeleton& skeleton = asset_.skeleton;
    for (std::size_t j = 0; j < skeleton.joint_count(); ++j) {
      const glm::quat& q = skeleton.rest_pose()[j].rotation;
      const float norm = quat_norm(q);
      if (!(std::abs(norm - 1.0f) <= kQuatUnitTolerance)) {
        return make_error("glTF export of '", asset_.name,
                          "': ", joint_label(skeleton, std::int32_t(j)),
                          " has a rest rotation that is not a unit quaternion (norm ", norm, ")");
      }
    }
    for (const Clip& clip : asset_.clips) {
      const std::string where = "glTF export of '" + asset_.name + "': clip '" + clip.name() + "'";
      if (clip.channels().empty()) {
        return make_error(where, " has no channels, and a glTF animation needs at least one");
      }
      for (std::size_t i = 0; i < clip.channels().size(); ++i) {
        const Channel& channel = clip.channels()[i];
        const ChannelTarget& target = channel.target;
        if (target.joint < 0 || std::size_t(target.joint) >= skeleton.joint_count()) {
          return make_error(where, " channel ", i, ": ", joint_label(skeleton, target.joint),
                            " is not in the skeleton of ", skeleton.joint_count(), " joints");
        }
        if (channel.track.key_count() > 0 && channel.track.start_time() < 0.0f) {
          return make_error(where, " channel ", i, " (", joint_label(skeleton, target.joint), " ",
                            to_string(target.path), "): its first key is at ",
                            channel.track.start_time(),
                            " s, but glTF key times must not be negative");
        }
        if (target.path == TargetPath::kProperty) {
          return make_error(where, " channel ", i, ": property '", target.property, "' on ",
                            joint_label(skeleton, target.joint),
                            " cannot be expressed in core glTF 2.0 (it would need the "
                            "KHR_animation_pointer extension, which this exporter does not "
                            "write)");
        }
        if (target.path == TargetPath::kWeights) {
          const int targets = channel.track.components();
          auto [it, inserted] = morph_targets_.emplace(target.joint, targets);
          if (!inserted && it->second != targets) {
            return make_error(where, " channel ", i, ": ", joint_label(skeleton, target.joint),
                              " has morph weights for ", targets,
                              " targets, but another clip animates ", it->second,
                              " targets on the same joint");
          }
        }
      }
    }
    return {};
  }

  // Appends bytes to the buffer as a view of their own. Views start on 4-byte boundaries, which
  // every accessor's component type and every vertex attribute needs (glTF), so the bytes after
  // 16-bit indices are padded with zeros; float data alone never needs padding.
  int add_view(const void* bytes, std::size_t size, int buffer_target) {
    data_.resize((data_.size() + 3) / 4 * 4, 0);
    tinygltf::BufferView view;
    view.buffer = 0;
    view.byteOffset = data_.size();
    view.byteLength = size;
    view.target = buffer_target;
    const std::size_t offset = data_.size();
    data_.resize(offset + size);
    std::memcpy(data_.data() + offset, bytes, size);
    model_.bufferViews.push_back(view);
    return int(model_.bufferViews.size() - 1);
  }

  int add_accessor(int view, int component_type, int type, std::size_t count) {
    tinygltf::Accessor accessor;
    accessor.bufferView = view;
    accessor.byteOffset = 0;
    accessor.componentType = component_type;
    accessor.type = type;
    accessor.count = count;
    model_.accessors.push_back(std::move(accessor));
    return int(model_.accessors.size() - 1);
  }

  int add_accessor(std::span<const float> floats, int type, int components, bool with_min_max,
                   int buffer_target) {
    const int view = add_view(floats.data(), floats.size_bytes(), buffer_target);
    const int index = add_accessor(view, TINYGLTF_COMPONENT_TYPE_FLOAT, type,
                                   floats.size() / std::size_t(components));
    tinygltf::Accessor& accessor = model_.accessors[std::size_t(index)];
    if (with_min_max && !floats.empty()) {
      // float → double is exact, so min/max are the stored floats themselves.
      accessor.minValues.assign(std::size_t(components), 0.0);
      accessor.maxValues.assign(std::size_t(components), 0.0);
      for (int c = 0; c < components; ++c) {
        accessor.minValues[c] = accessor.maxValues[c] = floats[c];
      }
      for (std::size_t i = 0; i < floats.size(); ++i) {
        const int c = int(i % std::size_t(components));
        accessor.minValues[c] = std::min<double>(accessor.minValues[c], floats[i]);
        accessor.maxValues[c] = std::max<double>(accessor.maxValues[c], floats[i]);
      }
    }
    return index;
  }

  void add_nodes() {
    const Skeleton& skeleton = asset_.skeleton;
    model_.nodes.resize(skeleton.joint_count());
    tinygltf::Scene scene;
    for (std::size_t j = 0; j < skeleton.joint_count(); ++j) {
      tinygltf::Node& node = model_.nodes[j];
      node.name = skeleton.joint_names()[j];
      // Defaults are left out, as glTF writers usually do; reading them back gives the same
      // floats either way.
      const Transform& rest = skeleton.rest_pose()[j];
      if (rest.translation != glm::vec3(0.0f)) {
        node.translation = {rest.translation.x, rest.translation.y, rest.translation.z};
      }
      if (rest.rotation != glm::quat(1.0f, 0.0f, 0.0f, 0.0f)) {
        node.rotation = {rest.rotation.x, rest.rotation.y, rest.rotation.z, rest.rotation.w};
      }
      if (rest.scale != glm::vec3(1.0f)) {
        node.scale = {rest.scale.x, rest.scale.y, rest.scale.z};
      }
      const std::int32_t parent = skeleton.parents()[j];
      if (parent == kNoParent) {
        scene.nodes.push_back(int(j));
      } else {
        model_.nodes[std::size_t(parent)].children.push_back(int(j));
      }
    }
    for (const auto& [joint, targets] : morph_targets_) {
      model_.nodes[std::size_t(joint)].mesh = placeholder_mesh(targets);
    }
    model_.scenes.push_back(std::move(scene));
    model_.defaultScene = 0;
  }

  // A mesh with `targets` morph targets that draws nothing: one triangle whose three corners are
  // the origin, and targets that displace nothing. glTF requires it on a node whose weights are
  // animated (the target count gives the weights their meaning); meshes are shared between
  // joints with the same count.
  int placeholder_mesh(int targets) {
    if (auto it = meshes_.find(targets); it != meshes_.end()) return it->second;
    if (zero_positions_ < 0) {
      const float zeros[9] = {};
      zero_positions_ = add_accessor(zeros, TINYGLTF_TYPE_VEC3, 3, true, kArrayBuffer);
    }
    tinygltf::Primitive primitive;
    primitive.mode = TINYGLTF_MODE_TRIANGLES;
    primitive.attributes["POSITION"] = zero_positions_;
    // Every target may share the zero-displacement accessor: nothing in glTF asks them to differ.
    primitive.targets.assign(std::size_t(targets), {{"POSITION", zero_positions_}});
    tinygltf::Mesh mesh;
    mesh.name = "morph_targets_" + std::to_string(targets);
    mesh.primitives.push_back(std::move(primitive));
    mesh.weights.assign(std::size_t(targets), 0.0);
    model_.meshes.push_back(std::move(mesh));
    const int index = int(model_.meshes.size() - 1);
    meshes_.emplace(targets, index);
    return index;
  }

  // Channels with identical key times (every track of a baked clip) share one input accessor.
  int input_accessor(std::span<const float> times) {
    std::vector<float> key(times.begin(), times.end());
    if (auto it = inputs_.find(key); it != inputs_.end()) return it->second;
    const int index = add_accessor(times, TINYGLTF_TYPE_SCALAR, 1, true, 0);
    inputs_.emplace(std::move(key), index);
    return index;
  }

  void add_animation(const Clip& clip) {
    // Inputs are shared per animation only, so that each animation's accessors stay its own.
    inputs_.clear();
    tinygltf::Animation animation;
    animation.name = clip.name();
    for (const Channel& channel : clip.channels()) {
      const Track& track = channel.track;
      const int components = track.components();
      int type = TINYGLTF_TYPE_SCALAR;  // weights: one scalar per morph target per key
      const char* path = "weights";
      switch (channel.target.path) {
        case TargetPath::kTranslation:
          type = TINYGLTF_TYPE_VEC3;
          path = "translation";
          break;
        case TargetPath::kRotation:
          type = TINYGLTF_TYPE_VEC4;
          path = "rotation";
          break;
        case TargetPath::kScale:
          type = TINYGLTF_TYPE_VEC3;
          path = "scale";
          break;
        case TargetPath::kWeights:
          break;
        case TargetPath::kProperty:
          break;  // refused by check_asset()
      }
      const int value_components = type == TINYGLTF_TYPE_SCALAR ? 1 : components;

      tinygltf::AnimationSampler sampler;
      sampler.input = input_accessor(track.times());
      const bool cubic = track.interpolation() == Interpolation::kCubic && track.key_count() > 1;
      if (cubic) {
        // glTF CUBICSPLINE: per key, the in-tangent, the value, then the out-tangent, each with
        // every component (every morph target for weights); tangents per second, as in Track.
        std::vector<float> output;
        output.reserve(track.values().size() * 3);
        const std::size_t n = std::size_t(components);
        for (std::size_t k = 0; k < track.key_count(); ++k) {
          for (auto source : {track.in_tangents(), track.values(), track.out_tangents()}) {
            const auto key = source.subspan(k * n, n);
            output.insert(output.end(), key.begin(), key.end());
          }
        }
        sampler.output = add_accessor(output, type, value_components, false, 0);
        sampler.interpolation = "CUBICSPLINE";
      } else {
        sampler.output = add_accessor(track.values(), type, value_components, false, 0);
        switch (track.interpolation()) {
          case Interpolation::kStep:
            sampler.interpolation = "STEP";
            break;
          // glTF has no normalised lerp: LINEAR on rotations is SLERP, which visits the same
          // rotations between two keys at constant speed instead. It is the closest core mode;
          // the keys themselves are kept exactly.
          case Interpolation::kNlerp:
          case Interpolation::kLinear:
          // A one-key cubic track is a constant; see the header.
          case Interpolation::kCubic:
            sampler.interpolation = "LINEAR";
            break;
        }
      }
      animation.samplers.push_back(std::move(sampler));

      tinygltf::AnimationChannel out;
      out.sampler = int(animation.samplers.size() - 1);
      out.target_node = channel.target.joint;
      out.target_path = path;
      animation.channels.push_back(std::move(out));
    }
    model_.animations.push_back(std::move(animation));
  }

  // Every rule of SkinnedMesh (skinned_mesh.h), checked before anything is written.
  Status check_mesh(const SkinnedMesh& mesh) const {
    const std::string where = "glTF export of '" + asset_.name + "': mesh '" + mesh.name + "'";
    const std::size_t vertices = mesh.positions.size();
    const std::size_t joints = asset_.skeleton.joint_count();
    if (vertices == 0) return make_error(where, " has no vertices");
    if (joints == 0) return make_error(where, " is skinned, but the skeleton has no joints");
    if (vertices > std::numeric_limits<std::uint32_t>::max()) {
      return make_error(where, " has ", vertices, " vertices, more than 32-bit indices can reach");
    }
    if (!mesh.normals.empty() && mesh.normals.size() != vertices) {
      return make_error(where, " has ", mesh.normals.size(), " normals for ", vertices,
                        " positions");
    }
    if (mesh.joints.size() != vertices || mesh.weights.size() != vertices) {
      return make_error(where, " has ", mesh.joints.size(), " joint and ", mesh.weights.size(),
                        " weight entries for ", vertices, " positions");
    }
    for (std::size_t v = 0; v < vertices; ++v) {
      const std::string vertex = where + " vertex " + std::to_string(v);
      if (!all_finite(mesh.positions[v])) return make_error(vertex, ": position is not finite");
      if (!mesh.normals.empty()) {
        const float length = glm::length(mesh.normals[v]);
        if (!(std::abs(length - 1.0f) <= kNormalUnitTolerance)) {
          return make_error(vertex, ": normal is not of unit length (length ", length, ")");
        }
      }
      // The sum is accumulated in float, as glTF's validator does, over the non-zero weights.
      float sum = 0.0f;
      int used = 0;
      for (int k = 0; k < 4; ++k) {
        const float weight = mesh.weights[v][k];
        const std::uint16_t joint = mesh.joints[v][std::size_t(k)];
        if (!std::isfinite(weight) || weight < 0.0f) {
          return make_error(vertex, ": weight ", k, " is ", weight, " (weights must be >= 0)");
        }
        if (weight == 0.0f) continue;
        if (joint >= joints) {
          return make_error(vertex, ": influence ", k, " names joint ", joint,
                            ", but the skeleton has ", joints, " joints");
        }
        for (int other = 0; other < k; ++other) {
          if (mesh.weights[v][other] != 0.0f && mesh.joints[v][std::size_t(other)] == joint) {
            return make_error(vertex, ": ", joint_label(asset_.skeleton, joint),
                              " has two non-zero weights (influences ", other, " and ", k, ")");
          }
        }
        sum += weight;
        ++used;
      }
      if (used == 0) return make_error(vertex, ": every weight is 0");
      if (!(std::abs(sum - 1.0f) <= 2e-7f * float(used))) {
        return make_error(vertex, ": weights sum to ", sum, ", not 1");
      }
    }
    if (mesh.indices.empty() || mesh.indices.size() % 3 != 0) {
      return make_error(where, " has ", mesh.indices.size(),
                        " indices, which is not a positive multiple of 3 (triangles)");
    }
    for (std::size_t i = 0; i < mesh.indices.size(); ++i) {
      if (mesh.indices[i] >= vertices) {
        return make_error(where, " index ", i, " is ", mesh.indices[i], ", but there are only ",
                          vertices, " vertices");
      }
    }
    if (mesh.inverse_bind_matrices.size() != joints) {
      return make_error(where, " has ", mesh.inverse_bind_matrices.size(),
                        " inverse bind matrices, but the skeleton has ", joints, " joints");
    }
    for (std::size_t j = 0; j < joints; ++j) {
      const glm::mat4& m = mesh.inverse_bind_matrices[j];
      bool finite = true;
      for (int c = 0; c < 4; ++c) finite = finite && all_finite(m[c]);
      // glm is column-major: m[c][3] is the last row.
      if (!finite || m[0][3] != 0.0f || m[1][3] != 0.0f || m[2][3] != 0.0f || m[3][3] != 1.0f) {
        return make_error(where, ": the inverse bind matrix of ",
                          joint_label(asset_.skeleton, std::int32_t(j)),
                          " is not a finite affine matrix (last row 0, 0, 0, 1)");
      }
    }
    for (int c = 0; c < 4; ++c) {
      if (!(mesh.base_color[c] >= 0.0f && mesh.base_color[c] <= 1.0f)) {
        return make_error(where, ": base colour component ", c, " is ", mesh.base_color[c],
                          ", outside [0, 1]");
      }
    }
    return {};
  }

  template <class Vector>
  static bool all_finite(const Vector& v) {
    for (int i = 0; i < Vector::length(); ++i) {
      if (!std::isfinite(v[i])) return false;
    }
    return true;
  }

  // The floats of glm vectors or matrices, in memory order (a matrix column by column, as glTF
  // stores matrices).
  template <class Value>
  static std::span<const float> floats_of(const std::vector<Value>& values) {
    return {reinterpret_cast<const float*>(values.data()),
            values.size() * (sizeof(Value) / sizeof(float))};
  }

  // JOINTS_0 as unsigned bytes or shorts, whichever holds every joint index; a slot of weight 0
  // is written as joint 0, as glTF asks of unused influences.
  template <class Component>
  int add_joints_accessor(const SkinnedMesh& mesh, int component_type) {
    std::vector<Component> joints(mesh.joints.size() * 4);
    for (std::size_t v = 0; v < mesh.joints.size(); ++v) {
      for (std::size_t k = 0; k < 4; ++k) {
        joints[v * 4 + k] =
            mesh.weights[v][int(k)] == 0.0f ? Component{0} : Component(mesh.joints[v][k]);
      }
    }
    const int view = add_view(joints.data(), joints.size() * sizeof(Component), kArrayBuffer);
    return add_accessor(view, component_type, TINYGLTF_TYPE_VEC4, mesh.joints.size());
  }

  template <class Index>
  int add_indices_accessor(const SkinnedMesh& mesh, int component_type) {
    const std::vector<Index> indices(mesh.indices.begin(), mesh.indices.end());
    const int view = add_view(indices.data(), indices.size() * sizeof(Index), kElementArrayBuffer);
    return add_accessor(view, component_type, TINYGLTF_TYPE_SCALAR, indices.size());
  }

  // The mesh, its material and its skin (whose joints are every node of the skeleton, in joint
  // order, so JOINTS_0 holds joint indices), drawn by a node of its own at the end of the node
  // list. That node is a scene root without a transform: glTF ignores a skinned mesh node's
  // transform and its parents', and its validator warns when either is there. It is marked as not
  // a joint, so the file imports with the skeleton it was written from.
  void add_skinned_mesh(const SkinnedMesh& mesh) {
    tinygltf::Primitive primitive;
    primitive.mode = TINYGLTF_MODE_TRIANGLES;
    primitive.attributes["POSITION"] =
        add_accessor(floats_of(mesh.positions), TINYGLTF_TYPE_VEC3, 3, true, kArrayBuffer);
    if (!mesh.normals.empty()) {
      primitive.attributes["NORMAL"] =
          add_accessor(floats_of(mesh.normals), TINYGLTF_TYPE_VEC3, 3, false, kArrayBuffer);
    }
    const std::size_t joint_count = asset_.skeleton.joint_count();
    primitive.attributes["JOINTS_0"] =
        joint_count <= 256
            ? add_joints_accessor<std::uint8_t>(mesh, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE)
            : add_joints_accessor<std::uint16_t>(mesh, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT);
    primitive.attributes["WEIGHTS_0"] =
        add_accessor(floats_of(mesh.weights), TINYGLTF_TYPE_VEC4, 4, false, kArrayBuffer);
    // 65535 is the primitive restart value of 16-bit indices, so it must not be an index.
    primitive.indices =
        mesh.positions.size() < 65535
            ? add_indices_accessor<std::uint16_t>(mesh, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT)
            : add_indices_accessor<std::uint32_t>(mesh, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT);

    tinygltf::Material material;
    material.name = mesh.name;
    material.emissiveFactor = {0.0, 0.0, 0.0};  // tinygltf writes an empty list as []
    material.pbrMetallicRoughness.baseColorFactor.assign(&mesh.base_color[0],
                                                         &mesh.base_color[0] + 4);
    material.pbrMetallicRoughness.metallicFactor = kMeshMetallic;
    material.pbrMetallicRoughness.roughnessFactor = kMeshRoughness;
    model_.materials.push_back(std::move(material));
    primitive.material = int(model_.materials.size() - 1);

    tinygltf::Mesh gltf_mesh;
    gltf_mesh.name = mesh.name;
    gltf_mesh.primitives.push_back(std::move(primitive));
    model_.meshes.push_back(std::move(gltf_mesh));

    tinygltf::Skin skin;
    skin.name = mesh.name;
    skin.inverseBindMatrices =
        add_accessor(floats_of(mesh.inverse_bind_matrices), TINYGLTF_TYPE_MAT4, 16, false, 0);
    std::vector<int> roots;
    for (std::size_t j = 0; j < joint_count; ++j) {
      skin.joints.push_back(int(j));
      if (asset_.skeleton.parents()[j] == kNoParent) roots.push_back(int(j));
    }
    // glTF's skeleton is the joints' common root, which only a single-rooted skeleton has.
    if (roots.size() == 1) skin.skeleton = roots[0];
    model_.skins.push_back(std::move(skin));

    tinygltf::Node node;
    node.name = mesh.name;
    node.mesh = int(model_.meshes.size() - 1);
    node.skin = int(model_.skins.size() - 1);
    // Tells our importer, which makes every node a joint, that this one draws the skeleton
    // rather than being a bone of it (gltf_import.cpp: kNotAJointExtra).
    tinygltf::Value::Object extras;
    extras["inbetween_joint"] = tinygltf::Value(false);
    node.extras = tinygltf::Value(std::move(extras));
    model_.nodes.push_back(std::move(node));
    model_.scenes.at(0).nodes.push_back(int(model_.nodes.size() - 1));
  }

  const Asset& asset_;
  const SkinnedMesh* mesh_;
  tinygltf::Model model_;
  std::vector<unsigned char> data_;
  std::map<std::int32_t, int> morph_targets_;  // joint → morph target count
  std::map<int, int> meshes_;                  // morph target count → placeholder mesh
  std::map<std::vector<float>, int> inputs_;   // key times → input accessor
  int zero_positions_ = -1;
};

std::string lower(std::string text) {
  std::transform(text.begin(), text.end(), text.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return text;
}

}  // namespace

Result<FileFormat> format_from_path(const std::filesystem::path& path) {
  const std::string extension = lower(path.extension().string());
  if (extension == ".glb") return FileFormat::kGlb;
  if (extension == ".gltf") return FileFormat::kGltf;
  return make_error("'", path.string(), "': unknown glTF file extension '",
                    path.extension().string(), "' (expected .glb or .gltf)");
}

Result<std::string> write_to_string(const Asset& asset, FileFormat format,
                                    const SkinnedMesh* mesh) {
  Result<tinygltf::Model> model = ModelBuilder(asset, mesh).build();
  if (!model) return model.error();
  tinygltf::TinyGLTF writer;
  std::ostringstream stream(std::ios::out | std::ios::binary);
  const bool binary = format == FileFormat::kGlb;
  if (!writer.WriteGltfSceneToStream(&*model, stream, /*prettyPrint=*/!binary, binary) || !stream) {
    return make_error("glTF export of '", asset.name, "': tinygltf failed to serialise the model");
  }
  return std::move(stream).str();
}

Status save_file(const std::filesystem::path& path, const Asset& asset, const SkinnedMesh* mesh) {
  Result<FileFormat> format = format_from_path(path);
  if (!format) return format.error();
  Result<std::string> bytes = write_to_string(asset, *format, mesh);
  if (!bytes) return bytes.error();

  std::filesystem::path partial = path;
  partial += ".partial";
  {
    std::ofstream file(partial, std::ios::out | std::ios::binary | std::ios::trunc);
    if (!file) {
      return make_error("'", path.string(), "': cannot open '", partial.string(),
                        "' for writing: ", std::strerror(errno));
    }
    file.write(bytes->data(), static_cast<std::streamsize>(bytes->size()));
    file.close();
    if (!file) {
      std::error_code ignored;
      std::filesystem::remove(partial, ignored);
      return make_error("'", path.string(), "': writing ", bytes->size(), " bytes failed");
    }
  }
  std::error_code error;
  std::filesystem::rename(partial, path, error);
  if (error) {
    std::error_code ignored;
    std::filesystem::remove(partial, ignored);
    return make_error("'", path.string(),
                      "': cannot move the written file into place: ", error.message());
  }
  return {};
}

}  // namespace inbetween::gltf
