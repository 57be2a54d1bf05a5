// BlendJob: blends sampled layer poses into one pose, the semantics of composition.h, in float
// with SIMD (the batch evaluator's targets: SSE4, AVX2, AVX-512, NEON, a portable fallback).
// Results equal reference_blend to 2e-6 per translation/scale component (relative beyond
// magnitude 1) and per rotation component with override layers only, 1e-5 with additive ones;
// tests/blend checks that on every target.
//
// Shaped like ozz's BlendingJob: the caller owns every buffer, validate() once, then run() never
// allocates, locks, logs or throws (it trusts its input; asserts in debug builds only).
//
// The kernel (blend_kernels.cpp) works on blocks of 2, 4 or 8 joints (SSE4/NEON, AVX2, AVX-512):
// translations and scales as the block's floats lie in memory, rotations one per 128-bit block,
// the override layers and then the additive ones (their partial slerps vectorised too) applied
// in registers, the output written once. Joints past the last whole block take plain float. A
// masked layer is skipped over a block its mask leaves out entirely.
#pragma once

#include <span>

#include "inbetween/blend/composition.h"
#include "inbetween/math.h"
#include "inbetween/result.h"

namespace inbetween::blend {

struct BlendLayer {
  // The layer's sampled local pose, not owned: at least as many transforms as the output.
  std::span<const Transform> local;
  // The layer's weight, finite, in [0, 1]; 0 skips the layer.
  float weight = 1.0f;
  // Per-joint weights in [0, 1] (a mask), not owned: empty for 1 everywhere, else at least as
  // many as the output.
  std::span<const float> joint_weights;
  BlendMode mode = BlendMode::kOverride;
  // Additive layers: the layer clip's reference pose, not owned, as long as `local`; unit
  // rotations, and no scale component of 0 where the layer's own is not 0 too.
  std::span<const Transform> reference;
};

struct BlendJob {
  // In order: the override layers blend first, then the additive ones apply in their order.
  std::span<const BlendLayer> layers;
  // Where a joint's total override weight is 0; as long as the output.
  std::span<const Transform> rest_pose;
  // One transform per joint, written in full; must not overlap any input.
  std::span<Transform> output;

  // Checks sizes, weights (finite, in [0, 1], masks included) and overlap; the error names the
  // layer and what is wrong. Allocates only to build an error.
  Status validate() const;
  // Blends on the calling thread.
  void run() const;
};

}  // namespace inbetween::blend
