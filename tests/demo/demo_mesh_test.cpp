// The demo body (demo_mesh.h) against its defining properties: weights, joint indices, inverse
// bind matrices (against rest world matrices composed here joint by joint, not by local_to_model),
// linear blend skinning in the rest pose giving back the bind pose, a human's size, and a closed
// surface that faces outward.
#include "inbetween/demo_mesh.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>

#include "inbetween/demo_rig.h"
#include "inbetween/math.h"

namespace inbetween {
namespace {

const Asset& demo_asset() {
  static const Asset asset = demo::make_demo_asset();
  return asset;
}

const SkinnedMesh& demo_mesh() {
  static const SkinnedMesh mesh = [] {
    Result<SkinnedMesh> made = demo::make_demo_mesh(demo_asset().skeleton);
    EXPECT_TRUE(made.ok()) << made.error().message;
    return made.ok() ? std::move(*made) : SkinnedMesh{};
  }();
  return mesh;
}

// Joint j's rest world matrix, composed up its parent chain from the rest transforms.
glm::dmat4 rest_world(const Skeleton& skeleton, std::int32_t j) {
  glm::dmat4 world(1.0);
  for (std::int32_t k = j; k != kNoParent; k = skeleton.parents()[std::size_t(k)]) {
    world = glm::dmat4(to_matrix(skeleton.rest_pose()[std::size_t(k)])) * world;
  }
  return world;
}

TEST(DemoMesh, HasEveryAttributeForEveryVertexAndAFewThousandTriangles) {
  const SkinnedMesh& mesh = demo_mesh();
  const std::size_t n = mesh.positions.size();
  ASSERT_GT(n, 0u);
  EXPECT_EQ(mesh.normals.size(), n);
  EXPECT_EQ(mesh.joints.size(), n);
  EXPECT_EQ(mesh.weights.size(), n);
  ASSERT_EQ(mesh.indices.size() % 3, 0u);
  const std::size_t triangles = mesh.indices.size() / 3;
  EXPECT_GE(triangles, 1000u);
  EXPECT_LE(triangles, 5000u);
  for (std::uint32_t index : mesh.indices) ASSERT_LT(index, n);
  EXPECT_EQ(mesh.inverse_bind_matrices.size(), demo_asset().skeleton.joint_count());
  EXPECT_EQ(mesh.name, "DemoRigBody");
  for (int c = 0; c < 4; ++c) {
    EXPECT_GE(mesh.base_color[c], 0.0f);
    EXPECT_LE(mesh.base_color[c], 1.0f);
  }
}

TEST(DemoMesh, WeightsAreNonNegativeAndSumToOne) {
  const SkinnedMesh& mesh = demo_mesh();
  std::size_t blended = 0;
  for (std::size_t v = 0; v < mesh.weights.size(); ++v) {
    double sum = 0.0;
    int non_zero = 0;
    for (int k = 0; k < 4; ++k) {
      ASSERT_GE(mesh.weights[v][k], 0.0f) << "vertex " << v;
      sum += mesh.weights[v][k];
      non_zero += mesh.weights[v][k] > 0.0f;
    }
    ASSERT_NEAR(sum, 1.0, 1e-6) << "vertex " << v;
    blended += non_zero > 1;
  }
  // The elbows, wrists, knees, ankles, hips and spine blend two joints; the rest is rigid.
  EXPECT_GT(blended, mesh.weights.size() / 10);
  EXPECT_LT(blended, mesh.weights.size());
}

TEST(DemoMesh, EveryJointIndexIsInTheSkeletonAndOncePerVertex) {
  const SkinnedMesh& mesh = demo_mesh();
  const std::size_t joints = demo_asset().skeleton.joint_count();
  ASSERT_EQ(joints, 58u);
  std::set<std::uint16_t> used;
  for (std::size_t v = 0; v < mesh.joints.size(); ++v) {
    std::set<std::uint16_t> of_vertex;
    for (std::size_t k = 0; k < 4; ++k) {
      ASSERT_LT(mesh.joints[v][k], joints) << "vertex " << v;
      if (mesh.weights[v][int(k)] > 0.0f) {
        EXPECT_TRUE(of_vertex.insert(mesh.joints[v][k]).second) << "vertex " << v;
        used.insert(mesh.joints[v][k]);
      }
    }
  }
  // What the clips move shows: the spine, head, jaw, eyes, arms, hands, thumbs, legs, feet, toes.
  const Skeleton& skeleton = demo_asset().skeleton;
  for (const char* name :
       {"Hips", "Spine", "Chest", "UpperChest", "Neck", "Head", "Jaw", "LeftEye", "RightEye",
        "LeftShoulder", "RightUpperArm", "LeftLowerArm", "RightHand", "LeftHandThumb1",
        "RightUpperLeg", "LeftLowerLeg", "RightFoot", "LeftToes"}) {
    EXPECT_TRUE(used.count(std::uint16_t(skeleton.find_joint(name)))) << name;
  }
}

TEST(DemoMesh, InverseBindMatricesUndoTheRestWorldMatrices) {
  const SkinnedMesh& mesh = demo_mesh();
  const Skeleton& skeleton = demo_asset().skeleton;
  for (std::size_t j = 0; j < skeleton.joint_count(); ++j) {
    const glm::dmat4 product =
        glm::dmat4(mesh.inverse_bind_matrices[j]) * rest_world(skeleton, std::int32_t(j));
    for (int c = 0; c < 4; ++c) {
      for (int r = 0; r < 4; ++r) {
        EXPECT_NEAR(product[c][r], c == r ? 1.0 : 0.0, 1e-5)
            << skeleton.joint_names()[j] << " [" << c << "][" << r << "]";
      }
    }
    // glTF asks for affine inverse bind matrices: the last row is exactly (0, 0, 0, 1).
    const glm::mat4& m = mesh.inverse_bind_matrices[j];
    EXPECT_EQ(m[0][3], 0.0f);
    EXPECT_EQ(m[1][3], 0.0f);
    EXPECT_EQ(m[2][3], 0.0f);
    EXPECT_EQ(m[3][3], 1.0f);
  }
}

TEST(DemoMesh, SkinningInTheRestPoseGivesBackTheBindPose) {
  const SkinnedMesh& mesh = demo_mesh();
  const Skeleton& skeleton = demo_asset().skeleton;
  std::vector<glm::dmat4> skin(skeleton.joint_count());
  for (std::size_t j = 0; j < skin.size(); ++j) {
    skin[j] = rest_world(skeleton, std::int32_t(j)) * glm::dmat4(mesh.inverse_bind_matrices[j]);
  }
  for (std::size_t v = 0; v < mesh.positions.size(); ++v) {
    glm::dvec4 skinned(0.0);
    glm::dvec3 normal(0.0);
    for (int k = 0; k < 4; ++k) {
      const double w = mesh.weights[v][k];
      const glm::dmat4& m = skin[mesh.joints[v][std::size_t(k)]];
      skinned += w * (m * glm::dvec4(glm::dvec3(mesh.positions[v]), 1.0));
      normal += w * (glm::dmat3(m) * glm::dvec3(mesh.normals[v]));
    }
    for (int c = 0; c < 3; ++c) {
      ASSERT_NEAR(skinned[c], mesh.positions[v][c], 1e-5) << "vertex " << v << " axis " << c;
      ASSERT_NEAR(normal[c], mesh.normals[v][c], 1e-5) << "vertex " << v << " axis " << c;
    }
  }
}

TEST(DemoMesh, IsTheSizeOfAStandingAdultInATPose) {
  const SkinnedMesh& mesh = demo_mesh();
  glm::vec3 lo(std::numeric_limits<float>::max()), hi(std::numeric_limits<float>::lowest());
  for (const glm::vec3& p : mesh.positions) {
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  EXPECT_GE(hi.y - lo.y, 1.6f);
  EXPECT_LE(hi.y - lo.y, 2.0f);
  EXPECT_NEAR(lo.y, 0.0f, 0.01f) << "the soles stand on the ground";
  // The crown is the HeadTop joint.
  const Skeleton& skeleton = demo_asset().skeleton;
  EXPECT_NEAR(hi.y, rest_world(skeleton, skeleton.find_joint("HeadTop"))[3][1], 0.005);
  // Arms out along ±X: the span is about the height; left and right mirror each other.
  EXPECT_NEAR(hi.x - lo.x, hi.y - lo.y, 0.2f);
  EXPECT_NEAR(hi.x, -lo.x, 1e-5f);
  // A body is shallower front to back than it is wide.
  EXPECT_LT(hi.z - lo.z, 0.4f);
}

TEST(DemoMesh, NormalsAreUnitAndTrianglesFaceOutward) {
  const SkinnedMesh& mesh = demo_mesh();
  for (const glm::vec3& n : mesh.normals) ASSERT_NEAR(glm::length(n), 1.0f, 1e-5f);
  // Each capsule is convex, so a triangle whose corners' normals agree with its winding faces
  // outward (counter-clockwise seen from outside, as glTF asks); none is degenerate.
  for (std::size_t t = 0; t < mesh.indices.size(); t += 3) {
    const glm::vec3 a = mesh.positions[mesh.indices[t]], b = mesh.positions[mesh.indices[t + 1]];
    const glm::vec3 c = mesh.positions[mesh.indices[t + 2]];
    const glm::vec3 face = glm::cross(b - a, c - a);
    ASSERT_GT(glm::length(face), 1e-9f) << "triangle " << t / 3 << " is degenerate";
    const glm::vec3 corners = mesh.normals[mesh.indices[t]] + mesh.normals[mesh.indices[t + 1]] +
                              mesh.normals[mesh.indices[t + 2]];
    ASSERT_GT(glm::dot(face, corners), 0.0f) << "triangle " << t / 3 << " faces inward";
  }
  // Closed surfaces: every edge is shared by exactly two triangles, in opposite directions.
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> edges;
  for (std::size_t t = 0; t < mesh.indices.size(); t += 3) {
    for (int e = 0; e < 3; ++e) {
      ++edges[{mesh.indices[t + std::size_t(e)], mesh.indices[t + std::size_t((e + 1) % 3)]}];
    }
  }
  for (const auto& [edge, count] : edges) {
    ASSERT_EQ(count, 1) << edge.first << "-" << edge.second;
    ASSERT_EQ(edges.count({edge.second, edge.first}), 1u) << edge.first << "-" << edge.second;
  }
}

TEST(DemoMesh, IsDeterministic) {
  const Result<SkinnedMesh> again = demo::make_demo_mesh(demo_asset().skeleton);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->positions, demo_mesh().positions);
  EXPECT_EQ(again->weights, demo_mesh().weights);
  EXPECT_EQ(again->indices, demo_mesh().indices);
}

TEST(DemoMesh, ASkeletonWithoutTheDemoJointsIsAnErrorNamingOne) {
  const Result<Skeleton> skeleton = Skeleton::make({"Root"}, {kNoParent}, {Transform{}});
  ASSERT_TRUE(skeleton.ok());
  const Result<SkinnedMesh> mesh = demo::make_demo_mesh(*skeleton);
  ASSERT_FALSE(mesh.ok());
  EXPECT_NE(mesh.error().message.find("no joint 'Hips'"), std::string::npos)
      << mesh.error().message;
}

}  // namespace
}  // namespace inbetween
