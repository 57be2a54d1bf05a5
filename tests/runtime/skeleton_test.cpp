// Skeleton validation, the parent-before-child evaluation order (also when parents come after
// their children in joint order), and joint lookup by name.
#include "inbetween/skeleton.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>
#include <vector>

#include "test_util.h"

namespace inbetween {
namespace {

using test::fails_with;
using test::Random;

std::vector<std::string> names(std::size_t n) {
  std::vector<std::string> v;
  for (std::size_t i = 0; i < n; ++i) v.push_back("j" + std::to_string(i));
  return v;
}

// Each joint exactly once, every joint after its parent.
::testing::AssertionResult is_parents_first(const Skeleton& s) {
  const std::span<const std::int32_t> order = s.evaluation_order();
  if (order.size() != s.joint_count()) {
    return ::testing::AssertionFailure()
           << "order has " << order.size() << " joints, skeleton " << s.joint_count();
  }
  std::vector<int> position(s.joint_count(), -1);
  for (std::size_t i = 0; i < order.size(); ++i) {
    const std::int32_t j = order[i];
    if (j < 0 || std::size_t(j) >= s.joint_count() || position[j] != -1) {
      return ::testing::AssertionFailure() << "joint " << j << " is out of range or repeated";
    }
    position[j] = int(i);
  }
  for (std::size_t j = 0; j < s.joint_count(); ++j) {
    const std::int32_t p = s.parents()[j];
    if (p != kNoParent && position[p] > position[j]) {
      return ::testing::AssertionFailure() << "joint " << j << " comes before its parent " << p;
    }
  }
  return ::testing::AssertionSuccess();
}

TEST(SkeletonValidation, SizesMustMatch) {
  EXPECT_TRUE(fails_with(Skeleton::make(names(3), {kNoParent, 0}, std::vector<Transform>(3)),
                         "skeleton: 3 joint names but 2 parents and 3 rest transforms"));
  EXPECT_TRUE(fails_with(Skeleton::make(names(2), {kNoParent, 0}, std::vector<Transform>(1)),
                         "2 joint names but 2 parents and 1 rest transforms"));
}

TEST(SkeletonValidation, ParentOutOfRange) {
  EXPECT_TRUE(fails_with(Skeleton::make(names(3), {kNoParent, 3, 0}, std::vector<Transform>(3)),
                         "joint 1 'j1' has parent 3, out of range for 3 joints"));
  EXPECT_TRUE(fails_with(Skeleton::make(names(2), {kNoParent, -2}, std::vector<Transform>(2)),
                         "joint 1 'j1' has parent -2"));
}

TEST(SkeletonValidation, CyclesAreRefused) {
  // 1 → 2 → 3 → 1 under a valid root, and a joint that is its own parent.
  EXPECT_TRUE(fails_with(Skeleton::make(names(4), {kNoParent, 3, 1, 2}, std::vector<Transform>(4)),
                         "the hierarchy has a cycle"));
  EXPECT_TRUE(fails_with(Skeleton::make(names(2), {kNoParent, 1}, std::vector<Transform>(2)),
                         "joint 1 'j1' is its own ancestor"));
  EXPECT_TRUE(fails_with(Skeleton::make(names(2), {1, 0}, std::vector<Transform>(2)), "cycle"));
}

TEST(SkeletonValidation, NonFiniteRestTransformsAreRefused) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  for (int which = 0; which < 3; ++which) {
    std::vector<Transform> rest(2);
    if (which == 0) rest[1].translation.y = nan;
    if (which == 1) rest[1].rotation.w = inf;
    if (which == 2) rest[1].scale.z = -inf;
    EXPECT_TRUE(fails_with(Skeleton::make(names(2), {kNoParent, 0}, rest),
                           "joint 1 'j1' has a non-finite rest transform"))
        << which;
  }
}

TEST(Skeleton, StoresWhatItIsGiven) {
  std::vector<Transform> rest(2);
  rest[1].translation = {1, 2, 3};
  const Result<Skeleton> s = Skeleton::make({"hip", "knee"}, {kNoParent, 0}, rest);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->joint_count(), 2u);
  EXPECT_EQ(s->joint_names()[1], "knee");
  EXPECT_EQ(s->parents()[0], kNoParent);
  EXPECT_EQ(s->parents()[1], 0);
  EXPECT_EQ(s->rest_pose()[1].translation, glm::vec3(1, 2, 3));
  const Result<Skeleton> empty = Skeleton::make({}, {}, {});
  ASSERT_TRUE(empty.ok());
  EXPECT_EQ(empty->joint_count(), 0u);
  EXPECT_TRUE(empty->evaluation_order().empty());
}

TEST(SkeletonOrder, ParentsAfterChildrenInJointOrder) {
  // A chain listed leaf first (0's parent is 1, 1's parent is 2, 2 is the root), a second root 3
  // with child 4, and a child 5 of joint 0.
  const Result<Skeleton> s =
      Skeleton::make(names(6), {1, 2, kNoParent, kNoParent, 3, 0}, std::vector<Transform>(6));
  ASSERT_TRUE(s.ok()) << s.error().message;
  EXPECT_TRUE(is_parents_first(*s));
  const std::span<const std::int32_t> order = s->evaluation_order();
  auto pos = [&](std::int32_t j) {
    return std::find(order.begin(), order.end(), j) - order.begin();
  };
  EXPECT_LT(pos(2), pos(1));
  EXPECT_LT(pos(1), pos(0));
  EXPECT_LT(pos(0), pos(5));
  EXPECT_LT(pos(3), pos(4));
}

TEST(SkeletonOrder, RandomTreesInShuffledJointOrder) {
  Random rng(400);
  for (int trial = 0; trial < 200; ++trial) {
    const int n = rng.integer(1, 80);
    // A random forest in "natural" order (each parent before its child)...
    std::vector<int> natural_parent(n);
    for (int j = 0; j < n; ++j)
      natural_parent[j] = j == 0 || rng.integer(0, 9) == 0 ? -1 : rng.integer(0, j - 1);
    // ...then relabelled by a random permutation, so parents land anywhere in joint order.
    std::vector<int> label(n);
    std::iota(label.begin(), label.end(), 0);
    for (int i = n - 1; i > 0; --i) std::swap(label[i], label[rng.integer(0, i)]);
    std::vector<std::int32_t> parents(n);
    for (int j = 0; j < n; ++j) {
      parents[label[j]] = natural_parent[j] < 0 ? kNoParent : label[natural_parent[j]];
    }
    const Result<Skeleton> s =
        Skeleton::make(names(std::size_t(n)), parents, std::vector<Transform>(std::size_t(n)));
    ASSERT_TRUE(s.ok()) << s.error().message;
    EXPECT_TRUE(is_parents_first(*s)) << "trial " << trial;
  }
}

// The order of repeated passes over the joints, each placing in index order every joint whose
// parent is placed: the order Skeleton::make has always given, which it now computes in one pass.
std::vector<std::int32_t> repeated_pass_order(const std::vector<std::int32_t>& parents) {
  const std::size_t n = parents.size();
  std::vector<std::int32_t> order;
  std::vector<char> placed(n, 0);
  while (order.size() < n) {
    for (std::size_t j = 0; j < n; ++j) {
      if (!placed[j] && (parents[j] == kNoParent || placed[parents[j]])) {
        placed[j] = 1;
        order.push_back(std::int32_t(j));
      }
    }
  }
  return order;
}

TEST(SkeletonOrder, SameOrderAsRepeatedPassesOverTheJoints) {
  Random rng(401);
  for (int trial = 0; trial < 300; ++trial) {
    const int n = rng.integer(1, 60);
    std::vector<int> natural_parent(n);
    for (int j = 0; j < n; ++j)
      natural_parent[j] = j == 0 || rng.integer(0, 5) == 0 ? -1 : rng.integer(0, j - 1);
    std::vector<int> label(n);
    std::iota(label.begin(), label.end(), 0);
    for (int i = n - 1; i > 0; --i) std::swap(label[i], label[rng.integer(0, i)]);
    std::vector<std::int32_t> parents(n);
    for (int j = 0; j < n; ++j) {
      parents[label[j]] = natural_parent[j] < 0 ? kNoParent : label[natural_parent[j]];
    }
    const Result<Skeleton> s =
        Skeleton::make(names(std::size_t(n)), parents, std::vector<Transform>(std::size_t(n)));
    ASSERT_TRUE(s.ok()) << s.error().message;
    const std::span<const std::int32_t> order = s->evaluation_order();
    EXPECT_EQ(std::vector<std::int32_t>(order.begin(), order.end()), repeated_pass_order(parents))
        << "trial " << trial;
  }
}

TEST(SkeletonOrder, ALongChainListedLeafFirstIsOrderedInLinearTime) {
  // Repeated passes need one pass per joint here: 4·10^10 steps, a minute or more. One pass takes
  // milliseconds (ctest's timeout is the bound; docs/RELIABILITY.md has the figures).
  const std::size_t n = 200000;
  std::vector<std::int32_t> parents(n);
  for (std::size_t j = 0; j + 1 < n; ++j) parents[j] = std::int32_t(j + 1);
  parents[n - 1] = kNoParent;
  const Result<Skeleton> s = Skeleton::make(names(n), parents, std::vector<Transform>(n));
  ASSERT_TRUE(s.ok()) << s.error().message;
  const std::span<const std::int32_t> order = s->evaluation_order();
  ASSERT_EQ(order.size(), n);
  for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(order[i], std::int32_t(n - 1 - i)) << i;
}

TEST(Skeleton, FindJoint) {
  const Result<Skeleton> s = Skeleton::make({"root", "spine", "head", "spine"},
                                            {kNoParent, 0, 1, 0}, std::vector<Transform>(4));
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->find_joint("root"), 0);
  EXPECT_EQ(s->find_joint("head"), 2);
  EXPECT_EQ(s->find_joint("spine"), 1);  // the first of equal names
  EXPECT_EQ(s->find_joint("Head"), -1);  // case matters
  EXPECT_EQ(s->find_joint(""), -1);
  EXPECT_EQ(s->find_joint("tail"), -1);
}

}  // namespace
}  // namespace inbetween
