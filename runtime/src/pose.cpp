#include "inbetween/pose.h"

#include <cassert>

namespace inbetween {

void local_to_model(const Skeleton& skeleton, std::span<const Transform> local,
                    std::span<glm::mat4> model) {
  assert(local.size() == skeleton.joint_count() && model.size() == skeleton.joint_count());
  const std::span<const std::int32_t> parents = skeleton.parents();
  for (const std::int32_t j : skeleton.evaluation_order()) {
    const glm::mat4 m = to_matrix(local[j]);
    model[j] = parents[j] == kNoParent ? m : model[parents[j]] * m;
  }
}

}  // namespace inbetween
