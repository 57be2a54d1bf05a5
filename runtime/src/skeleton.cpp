#include "inbetween/skeleton.h"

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

  // Parent-before-child order by repeated passes over "ready" joints; a joint never reached lies
  // on a cycle.
  std::vector<std::int32_t> order;
  order.reserve(n);
  std::vector<char> placed(n, 0);
  bool progress = true;
  while (order.size() < n && progress) {
    progress = false;
    for (std::size_t j = 0; j < n; ++j) {
      if (placed[j]) continue;
      if (parents[j] == kNoParent || placed[parents[j]]) {
        placed[j] = 1;
        order.push_back(static_cast<std::int32_t>(j));
        progress = true;
      }
    }
  }
  if (order.size() < n) {
    for (std::size_t j = 0; j < n; ++j) {
      if (!placed[j]) {
        return make_error("skeleton: joint ", j, " '", joint_names[j],
                          "' is its own ancestor (the hierarchy has a cycle)");
      }
    }
  }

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
