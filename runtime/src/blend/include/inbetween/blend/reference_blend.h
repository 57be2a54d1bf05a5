// The scalar reference blend: the semantics of composition.h written out plainly in double
// precision. It is the oracle BlendJob is tested against and what `inbetween sample
// --composition` prints, so it stays simple; speed lives in BlendJob.
#pragma once

#include <span>
#include <vector>

#include "inbetween/asset.h"
#include "inbetween/blend/composition.h"
#include "inbetween/clip.h"
#include "inbetween/math.h"

namespace inbetween::blend {

// One layer's sampled pose, as the blend sees it.
struct LayerPose {
  std::span<const Transform> local;  // one per joint
  float weight = 1.0f;               // in [0, 1]
  std::span<const float> joint_weights;  // one per joint in [0, 1], or empty for all 1
  BlendMode mode = BlendMode::kOverride;
  std::span<const Transform> reference;  // additive layers: the reference pose, one per joint
};

// out[j] for every joint j of rest_pose (out.size() == rest_pose.size(), every layer's spans at
// least that long).
void reference_blend(std::span<const LayerPose> layers, std::span<const Transform> rest_pose,
                     std::span<Transform> out);

// A float output of a composition: one animated morph-weights or property target.
struct FloatTarget {
  ChannelTarget target;
  std::vector<float> values;  // one per component (a morph target each, or one property)
};

struct ComposedPose {
  std::vector<Transform> local;      // one per skeleton joint
  std::vector<FloatTarget> floats;   // every float target any layer animates, first seen first
};

// The composition's pose at composition time time_s: every layer sampled by the reference
// evaluator at its clip time, then blended. The composition must have been resolved against
// `asset`.
void reference_sample_composition(const Composition& composition, const Asset& asset,
                                  double time_s, ComposedPose& out);

}  // namespace inbetween::blend
