#include "inbetween/skeleton.h"

#include <algorithm>
#include <cmath>

namespace inbetween {

namespace {
bool finite(const Transform& t) {
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(t.translation[i]) || !std::isfinite(t.scale[i])) return false;
  }
  return std::isfinite(t.rotation.x) && std::isfinite(t.rotation.y) &&
         std::isfinite(t.rotation.z) && std::isfinite(t.rotation.w);
}
}  // namespace

Result<Skeleton> Skeleton::make(std::vector<std::string> joint_names,
                                std::vector<std::int32_t> parents,
                                std::vector<Transform> rest_pose) {
  const std::size_t n = joint_names.size();
  if (parents.size() != n || rest_pose.size() != n) {
    return make_error("skeleton: ", n, " joint names but ", parents.size(), " parents and ",
                      rest_pose.size(), " rest transforms");
  }
  for (std::size_t j = 0; j < n; ++j) {
    if (parents[j] != kNoParent && (parents[j] < 0 || std::size_t(parents[j]) >= n)) {
      return make_error("skeleton: joint ", j, " '", joint_names[j], "' has parent ", parents[j],
                        ", out of range for ", n, " joints");
    }
    if (!finite(rest_pose[j])) {
      return make_error("skeleton: joint ", j, " '", joint_names[j],
                        "' has a non-finite rest transform");
    }
  }

  // Parent-before-child order: joints in index order, except that a joint listed before its parent
  // goes one level later than the parent. (This is the order repeated passes over "ready" joints
  // give, in linear time: those passes cost one pass per backward link, quadratic for a chain
  // listed leaf first.) level(j) = level(parent) + (parent > j), roots 0, computed by walking up
  // to the nearest joint whose level is known and back down; a walk that meets itself is a cycle.
  constexpr std::uint32_t kUnknown = ~std::uint32_t{0};
  constexpr std::uint32_t kOnWalk = kUnknown - 1;
  std::vector<std::uint32_t> level(n, kUnknown);
  std::vector<std::int32_t> walk;
  for (std::size_t start = 0; start < n; ++start) {
    std::int32_t j = static_cast<std::int32_t>(start);
    while (j != kNoParent && level[j] == kUnknown) {
      level[j] = kOnWalk;
      walk.push_back(j);
      j = parents[j];
    }
    if (j != kNoParent && level[j] == kOnWalk) {
      return make_error("skeleton: joint ", j, " '", joint_names[j],
                        "' is its own ancestor (the hierarchy has a cycle)");
    }
    for (auto it = walk.rbegin(); it != walk.rend(); ++it) {
      const std::int32_t parent = parents[*it];
      level[*it] = parent == kNoParent ? 0 : level[parent] + (parent > *it ? 1 : 0);
    }
    walk.clear();
  }
  // A counting sort by level keeps index order within a level.
  std::uint32_t levels = 0;
  for (std::uint32_t l : level) levels = std::max(levels, l + 1);
  std::vector<std::size_t> first(std::size_t(levels) + 1, 0);
  for (std::uint32_t l : level) ++first[l + 1];
  for (std::size_t l = 1; l < first.size(); ++l) first[l] += first[l - 1];
  std::vector<std::int32_t> order(n);
  for (std::size_t j = 0; j < n; ++j) order[first[level[j]]++] = static_cast<std::int32_t>(j);

  Skeleton skeleton;
  skeleton.names_ = std::move(joint_names);
  skeleton.parents_ = std::move(parents);
  skeleton.rest_pose_ = std::move(rest_pose);
  skeleton.order_ = std::move(order);
  return skeleton;
}

std::int32_t Skeleton::find_joint(std::string_view name) const {
  for (std::size_t j = 0; j < names_.size(); ++j) {
    if (names_[j] == name) return static_cast<std::int32_t>(j);
  }
  return -1;
}

}  // namespace inbetween
