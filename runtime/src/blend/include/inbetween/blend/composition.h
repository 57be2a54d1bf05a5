// A composition: an ordered list of layers, each a clip with its own playback, weight, blend mode
// and joint mask, sampled at one composition time and blended into one pose. This is what a
// character plays: walk and run crossfading, an additive look-around on the neck.
//
// Semantics (blend_job.h and reference_blend.h implement them; tests/blend checks them):
// - A layer's clip time at composition time t is time_offset_s + rate · t, mapped onto its clip by
//   its loop mode (map_time). Its weight at t is weight × fade.weight_at(t) when it has a fade.
// - Override layers blend per joint by normalised weights (layer weight × mask weight):
//   translations and scales as weighted averages, rotations as the weighted sum of quaternions
//   each flipped onto the hemisphere of the first contributing layer's rotation, then
//   normalised. Where a joint's total override weight is 0 it takes the rest pose.
// - Additive layers apply after the override blend, in order, as deltas of their clip against
//   its reference pose (the clip's own pose at reference_time_s, by default its start time):
//     q = q_base · slerp(identity, q_ref⁻¹ · q_clip, w)      (shortest arc)
//     t = t_base + w · (t_clip − t_ref)
//     s = s_base · lerp(1, s_clip / s_ref, w)               (per component; ratio 1 where s_ref = 0)
// - Float outputs (morph weights, properties) blend by target: an override layer contributes to
//   a target only if its clip animates it (normalised weights as above, 0 where none does), and
//   an additive one adds w · (f_clip − f_ref).
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "inbetween/asset.h"
#include "inbetween/clip.h"
#include "inbetween/result.h"
#include "inbetween/skeleton.h"

namespace inbetween::blend {

enum class BlendMode : std::uint8_t { kOverride, kAdditive };
const char* to_string(BlendMode mode);               // "override", "additive"
Result<BlendMode> parse_blend_mode(std::string_view text);

// A weight in [0, 1] per skeleton joint, in skeleton order. Empty: every joint weighs 1.
struct JointMask {
  std::vector<float> weights;
};

// The mask of `root` and every joint below it (weight 1), every other joint 0. The error names
// the joint when the skeleton has none of that name.
Result<JointMask> mask_of_subtree(const Skeleton& skeleton, std::string_view root);
// The named joints with their weights (each finite, in [0, 1]; no name twice), every other 0.
Result<JointMask> mask_of_joints(const Skeleton& skeleton,
                                 std::span<const std::pair<std::string, float>> joints);

enum class FadeCurve : std::uint8_t { kLinear, kSmoothstep };
Result<FadeCurve> parse_fade_curve(std::string_view text);  // "linear", "smoothstep"

// A weight ramp on the composition's time line: `from` until start_s, `to` from start_s +
// duration_s on, between them linear or smoothstep (3x² − 2x³). duration_s 0 is a cut at start_s.
struct Fade {
  double start_s = 0.0;
  double duration_s = 0.0;
  float from = 0.0f;
  float to = 1.0f;
  FadeCurve curve = FadeCurve::kLinear;

  float weight_at(double time_s) const;
};

// A crossfade from one layer to another over [start_s, start_s + duration_s]: the outgoing
// layer's fade goes 1 → 0 while the incoming one's goes 0 → 1, on the same curve, so their
// weights sum to 1 throughout.
struct Crossfade {
  Fade out;
  Fade in;
};
Crossfade crossfade(double start_s, double duration_s, FadeCurve curve = FadeCurve::kLinear);

struct Layer {
  std::size_t clip_index = 0;  // into the asset's clips
  double time_offset_s = 0.0;
  float rate = 1.0f;
  LoopMode loop = LoopMode::kLoop;
  float weight = 1.0f;  // in [0, 1]
  BlendMode mode = BlendMode::kOverride;
  JointMask mask;
  // Additive layers only: where on the clip's time line its reference pose is taken (default:
  // the clip's start time).
  std::optional<double> reference_time_s;
  std::optional<Fade> fade;

  // The layer's clip time at composition time time_s, on its clip's time line.
  double clip_time(const Clip& clip, double time_s) const;
  // weight × the fade's weight at time_s.
  float weight_at(double time_s) const;
  // The additive reference time on the clip's time line.
  double reference_time(const Clip& clip) const;
};

struct Composition {
  std::vector<Layer> layers;
};

// A layer as a file names it (see tools' composition reader): by animation and joint names.
struct LayerSpec {
  std::string animation;  // a clip name, or its index ("0")
  double time_offset_s = 0.0;
  float rate = 1.0f;
  LoopMode loop = LoopMode::kLoop;
  float weight = 1.0f;
  BlendMode mode = BlendMode::kOverride;
  std::optional<std::string> mask_root;                         // {"root": NAME}
  std::optional<std::vector<std::pair<std::string, float>>> mask_joints;  // {"joints": {…}}
  std::optional<double> reference_time_s;
  std::optional<Fade> fade;
};

// The mask spec names, on skeleton (mask_of_subtree or mask_of_joints); empty (every joint 1)
// when it names none.
Result<JointMask> mask_of(const LayerSpec& spec, const Skeleton& skeleton);
// spec's playback, weight, mode, reference time and fade, as a layer of clip clip_index with mask.
// Checks nothing: resolve() and the server check spec first.
Layer layer_of(const LayerSpec& spec, std::size_t clip_index, JointMask mask);

// Resolves names against the asset and checks every value: at least one layer, each animation
// found, weight and rate finite (weight in [0, 1], |rate| ≤ 1000), offsets finite, masks valid.
// Errors name the layer (1-based) and what is wrong.
Result<Composition> resolve(std::span<const LayerSpec> layers, const Asset& asset);

}  // namespace inbetween::blend
