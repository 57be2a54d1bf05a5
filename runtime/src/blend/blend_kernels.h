// The override blend's SIMD kernels, one table per target (blend_kernels.cpp), chosen by the
// batch evaluator's active SIMD target so that forcing a target forces it here too.
#pragma once

#include <cstddef>

#include "inbetween/batch/simd_target.h"
#include "inbetween/blend/blend_job.h"

namespace inbetween::blend::detail {

// Blends the override layers among layers[0, layer_count) into out[0, joint_count): normalised
// weighted sums, rotations flipped onto the first contributing layer's hemisphere; rest pose
// where the total weight is 0. Additive layers are skipped (blend_job.cpp applies them).
using OverrideBlend = void (*)(const BlendLayer* layers, std::size_t layer_count,
                               const Transform* rest_pose, Transform* out,
                               std::size_t joint_count);

// The kernel of one target, or null when it is not compiled in or this CPU cannot run it.
OverrideBlend override_blend_for(batch::SimdTarget target);

}  // namespace inbetween::blend::detail
