// A skeleton: joints with names, parents and a rest pose. Joint order is the caller's (for glTF:
// the file's node order), so parents may come after their children; the skeleton keeps a
// parent-before-child evaluation order of its own.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "inbetween/math.h"
#include "inbetween/result.h"

namespace inbetween {

inline constexpr std::int32_t kNoParent = -1;

class Skeleton {
 public:
  Skeleton() = default;

  // Validates: equal sizes, parents in range or kNoParent, no cycles, finite rest transforms.
  static Result<Skeleton> make(std::vector<std::string> joint_names,
                               std::vector<std::int32_t> parents,
                               std::vector<Transform> rest_pose);

  std::size_t joint_count() const { return names_.size(); }
  std::span<const std::string> joint_names() const { return names_; }
  std::span<const std::int32_t> parents() const { return parents_; }
  std::span<const Transform> rest_pose() const { return rest_pose_; }
  // Every joint once, each after its parent.
  std::span<const std::int32_t> evaluation_order() const { return order_; }
  // The joint with this name, or −1.
  std::int32_t find_joint(std::string_view name) const;

 private:
  std::vector<std::string> names_;
  std::vector<std::int32_t> parents_;
  std::vector<Transform> rest_pose_;
  std::vector<std::int32_t> order_;
};

}  // namespace inbetween
