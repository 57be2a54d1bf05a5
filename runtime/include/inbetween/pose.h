// A pose: a local transform per joint plus the float outputs (morph weights, properties) of a
// clip, and the conversion of local transforms to model space down the hierarchy.
#pragma once

#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "inbetween/math.h"
#include "inbetween/skeleton.h"

namespace inbetween {

struct Pose {
  std::vector<Transform> local;  // one per skeleton joint
  std::vector<float> floats;     // Clip::float_count() values, at each channel's float_offset
};

// model[j] = model[parent(j)] · to_matrix(local[j]); roots use their local matrix.
// model.size() must equal skeleton.joint_count() and local.size() too.
void local_to_model(const Skeleton& skeleton, std::span<const Transform> local,
                    std::span<glm::mat4> model);

}  // namespace inbetween
