// The blend's SIMD kernels, one per target (blend_kernels.cpp), chosen by the batch evaluator's
// active SIMD target so that forcing a target forces it here too.
#pragma once

#include <cstddef>

#include "inbetween/batch/simd_target.h"
#include "inbetween/blend/blend_job.h"

namespace inbetween::blend::detail {

// Blends layers[0, layer_count) into out[0, joint_count) as BlendJob::run() documents: the
// override layers' normalised weighted sums (rotations flipped onto the first contributing
// layer's hemisphere; the rest pose where the total weight is 0), then each additive layer in
// order. The input is trusted (BlendJob::validate()).
using Blend = void (*)(const BlendLayer* layers, std::size_t layer_count,
                       const Transform* rest_pose, Transform* out, std::size_t joint_count);

// The kernel of one target, or null when it is not compiled in or this CPU cannot run it.
Blend blend_for(batch::SimdTarget target);

}  // namespace inbetween::blend::detail
