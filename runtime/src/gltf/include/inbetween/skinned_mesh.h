// A skinned triangle mesh bound to a Skeleton: what the glTF exporter writes as a mesh and a skin
// (gltf_export.h), for viewers that draw a body instead of bones.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <glm/glm.hpp>

namespace inbetween {

// Linear blend skinning: a vertex at bind-pose position p is drawn at
//   Σ_k weights[v][k] · model[joints[v][k]] · inverse_bind_matrices[joints[v][k]] · p,
// where model[j] is joint j's model-space matrix in the pose being drawn (local_to_model).
// Plain data; gltf::write_to_string checks every rule below and names the first one broken.
struct SkinnedMesh {
  // The mesh's name, also given to the glTF node that draws it. May be empty.
  std::string name;

  // Vertex positions in the bind pose, model space, metres. At least one; finite.
  std::vector<glm::vec3> positions;
  // Unit vertex normals, one per position (within 1e-3 of unit length), or empty for none.
  std::vector<glm::vec3> normals;
  // Up to four influences per vertex, one entry per position: joint indices into the skeleton
  // (each < its joint count) and their weights (each ≥ 0, summing to 1 within float precision:
  // 2e-7 per non-zero weight, glTF's rule). A joint may appear once per vertex with a non-zero
  // weight; slots of weight 0 are unused, whatever their joint (they are written as joint 0).
  std::vector<std::array<std::uint16_t, 4>> joints;
  std::vector<glm::vec4> weights;
  // Triangles, three indices into positions per triangle, counter-clockwise seen from outside.
  std::vector<std::uint32_t> indices;

  // One per skeleton joint, in joint order: the inverse of the joint's model-space matrix in the
  // bind pose (for a mesh built on the rest pose, the inverse of its rest world matrix). Affine
  // (last row 0, 0, 0, 1) and finite.
  std::vector<glm::mat4> inverse_bind_matrices;

  // The one material's base colour: linear RGBA, each component in [0, 1].
  glm::vec4 base_color{0.8f, 0.8f, 0.8f, 1.0f};
};

}  // namespace inbetween
