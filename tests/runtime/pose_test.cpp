// local_to_model against matrices multiplied by hand: T, R and S built separately in double
// (R from Rodrigues' formula, never from the quaternion code under test) down a 3-level chain
// with non-uniform scale, in natural joint order and with parents listed after children.
#include "inbetween/pose.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "test_util.h"

namespace inbetween {
namespace {

using test::Random;

struct Local {
  glm::dvec3 translation;
  glm::dvec3 axis;
  double angle;
  glm::dvec3 scale;
};

Transform to_transform(const Local& l) {
  Transform t;
  t.translation = glm::vec3(l.translation);
  t.rotation = test::to_glm(test::axis_angle(l.axis, l.angle));
  t.scale = glm::vec3(l.scale);
  return t;
}

// The 4×4 matrix T · R · S, each factor written out on its own.
glm::dmat4 hand_matrix(const Transform& t) {
  // Rebuild axis and angle from the float quaternion actually stored, so both sides use the
  // same rotation; the matrix itself comes from Rodrigues' formula.
  const glm::dvec3 v(t.rotation.x, t.rotation.y, t.rotation.z);
  const double sin_half = glm::length(v);
  const double angle = 2 * std::atan2(sin_half, double(t.rotation.w));
  const glm::dmat3 r3 = sin_half > 0 ? test::rodrigues(v / sin_half, angle) : glm::dmat3(1.0);
  glm::dmat4 tr(1.0), r(1.0), s(1.0);
  tr[3] = glm::dvec4(glm::dvec3(t.translation), 1.0);
  for (int c = 0; c < 3; ++c) {
    for (int row = 0; row < 3; ++row) r[c][row] = r3[c][row];
  }
  s[0][0] = t.scale.x;
  s[1][1] = t.scale.y;
  s[2][2] = t.scale.z;
  return tr * r * s;
}

::testing::AssertionResult near_mat4(const glm::mat4& got, const glm::dmat4& want, double tol) {
  for (int c = 0; c < 4; ++c) {
    for (int r = 0; r < 4; ++r) {
      if (!(std::abs(got[c][r] - want[c][r]) <= tol * std::max(1.0, std::abs(want[c][r])))) {
        return ::testing::AssertionFailure()
               << "[col " << c << "][row " << r << "]: " << got[c][r] << " vs " << want[c][r];
      }
    }
  }
  return ::testing::AssertionSuccess();
}

Skeleton make_skeleton(std::vector<std::int32_t> parents) {
  std::vector<std::string> names;
  for (std::size_t i = 0; i < parents.size(); ++i) names.push_back("j" + std::to_string(i));
  std::vector<Transform> rest(parents.size());
  Result<Skeleton> s = Skeleton::make(std::move(names), std::move(parents), std::move(rest));
  EXPECT_TRUE(s.ok()) << s.error().message;
  return std::move(s).value();
}

TEST(LocalToModel, HandCaseOfAThreeLevelChain) {
  // Root: translate (1, 0, 0), no rotation, scale (2, 1, 1).
  // Child: translate (0, 1, 0), 90° about Z, unit scale.
  // Grandchild: translate (1, 0, 0), no rotation, scale (1, 3, 1).
  std::vector<Transform> local(3);
  local[0].translation = {1, 0, 0};
  local[0].scale = {2, 1, 1};
  local[1].translation = {0, 1, 0};
  local[1].rotation = glm::quat(float(std::sqrt(0.5)), 0, 0, float(std::sqrt(0.5)));
  local[2].translation = {1, 0, 0};
  local[2].scale = {1, 3, 1};
  const Skeleton skeleton = make_skeleton({kNoParent, 0, 1});
  std::vector<glm::mat4> model(3);
  local_to_model(skeleton, local, model);
  // The grandchild's origin: (1, 0, 0) in the child's frame turns to (0, 1, 0), plus the
  // child's (0, 1, 0) gives (0, 2, 0) in the root's frame; the root scales x by 2 (nothing) and
  // adds (1, 0, 0): (1, 2, 0).
  const glm::vec4 origin = model[2] * glm::vec4(0, 0, 0, 1);
  EXPECT_NEAR(origin.x, 1.0f, 1e-6f);
  EXPECT_NEAR(origin.y, 2.0f, 1e-6f);
  EXPECT_NEAR(origin.z, 0.0f, 1e-6f);
  // The grandchild's local +Y (scaled by 3) turns to −X (3 long) in the root frame, which the
  // root's x-scale stretches to 6: direction (−6, 0, 0).
  const glm::vec4 y = model[2] * glm::vec4(0, 1, 0, 0);
  EXPECT_NEAR(y.x, -6.0f, 1e-5f);
  EXPECT_NEAR(y.y, 0.0f, 1e-5f);
  EXPECT_NEAR(y.z, 0.0f, 1e-5f);
  // The child's origin: (0, 1, 0) + (1, 0, 0).
  const glm::vec4 child = model[1] * glm::vec4(0, 0, 0, 1);
  EXPECT_NEAR(child.x, 1.0f, 1e-6f);
  EXPECT_NEAR(child.y, 1.0f, 1e-6f);
}

TEST(LocalToModel, RandomChainsWithNonUniformScaleMatchHandProducts) {
  Random rng(500);
  for (int trial = 0; trial < 200; ++trial) {
    std::vector<Transform> local(3);
    for (Transform& t : local) {
      t = to_transform(
          {rng.vector(-2, 2), rng.unit_vector(), rng.uniform(-3, 3), rng.vector(0.3, 3.0)});
    }
    const Skeleton skeleton = make_skeleton({kNoParent, 0, 1});
    std::vector<glm::mat4> model(3);
    local_to_model(skeleton, local, model);
    const glm::dmat4 m0 = hand_matrix(local[0]);
    const glm::dmat4 m1 = m0 * hand_matrix(local[1]);
    const glm::dmat4 m2 = m1 * hand_matrix(local[2]);
    EXPECT_TRUE(near_mat4(model[0], m0, 1e-5)) << trial;
    EXPECT_TRUE(near_mat4(model[1], m1, 1e-5)) << trial;
    EXPECT_TRUE(near_mat4(model[2], m2, 1e-5)) << trial;
    // A point in the leaf's frame, carried up one frame at a time: scale, rotate, translate.
    glm::dvec3 p = rng.vector(-1, 1);
    const glm::vec4 got = model[2] * glm::vec4(glm::vec3(p), 1.0f);
    p = glm::dvec3(glm::vec3(p));
    for (int j = 2; j >= 0; --j) {
      p = glm::dvec3(local[j].translation) +
          test::sandwich(test::from_glm(local[j].rotation), glm::dvec3(local[j].scale) * p);
    }
    EXPECT_TRUE(test::near_vec(glm::dvec3(got), p, 1e-4)) << trial;
  }
}

TEST(LocalToModel, ParentsListedAfterChildrenGiveTheSameMatrices) {
  Random rng(501);
  for (int trial = 0; trial < 100; ++trial) {
    std::vector<Transform> chain(3);
    for (Transform& t : chain) {
      t = to_transform(
          {rng.vector(-2, 2), rng.unit_vector(), rng.uniform(-3, 3), rng.vector(0.3, 3.0)});
    }
    // Natural order: root 0, child 1, grandchild 2.
    const Skeleton natural = make_skeleton({kNoParent, 0, 1});
    std::vector<glm::mat4> want(3);
    local_to_model(natural, chain, want);
    // Reversed: the grandchild is joint 0, its parent joint 1, the root joint 2.
    const Skeleton reversed = make_skeleton({1, 2, kNoParent});
    const std::vector<Transform> local = {chain[2], chain[1], chain[0]};
    std::vector<glm::mat4> got(3);
    local_to_model(reversed, local, got);
    for (int j = 0; j < 3; ++j) EXPECT_EQ(got[j], want[2 - j]) << trial << " joint " << j;
    // And against the hand product directly.
    const glm::dmat4 m = hand_matrix(chain[0]) * hand_matrix(chain[1]) * hand_matrix(chain[2]);
    EXPECT_TRUE(near_mat4(got[0], m, 1e-5)) << trial;
  }
}

TEST(LocalToModel, BranchesAndSeveralRoots) {
  Random rng(502);
  // 0 root, 1 and 2 children of 0, 3 child of 2, 4 a second root, 5 child of 4: siblings share
  // their parent's matrix, and each root starts from its own local matrix.
  const std::vector<std::int32_t> parents = {kNoParent, 0, 0, 2, kNoParent, 4};
  const Skeleton skeleton = make_skeleton(parents);
  std::vector<Transform> local(parents.size());
  for (Transform& t : local) {
    t = to_transform(
        {rng.vector(-2, 2), rng.unit_vector(), rng.uniform(-3, 3), rng.vector(0.3, 3.0)});
  }
  std::vector<glm::mat4> model(parents.size());
  local_to_model(skeleton, local, model);
  std::vector<glm::dmat4> want(parents.size());
  for (std::size_t j = 0; j < parents.size(); ++j) {
    want[j] =
        parents[j] == kNoParent ? hand_matrix(local[j]) : want[parents[j]] * hand_matrix(local[j]);
    EXPECT_TRUE(near_mat4(model[j], want[j], 1e-5)) << "joint " << j;
  }
}

}  // namespace
}  // namespace inbetween
