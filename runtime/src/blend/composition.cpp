#include "inbetween/blend/composition.h"

#include <algorithm>
#include <cmath>

namespace inbetween::blend {

const char* to_string(BlendMode mode) {
  return mode == BlendMode::kAdditive ? "additive" : "override";
}

Result<BlendMode> parse_blend_mode(std::string_view text) {
  if (text == "override") return BlendMode::kOverride;
  if (text == "additive") return BlendMode::kAdditive;
  return make_error("unknown blend mode '", text, "' (expected override or additive)");
}

Result<FadeCurve> parse_fade_curve(std::string_view text) {
  if (text == "linear") return FadeCurve::kLinear;
  if (text == "smoothstep") return FadeCurve::kSmoothstep;
  return make_error("unknown fade curve '", text, "' (expected linear or smoothstep)");
}

Result<JointMask> mask_of_subtree(const Skeleton& skeleton, std::string_view root) {
  const std::int32_t root_joint = skeleton.find_joint(root);
  if (root_joint < 0) return make_error("the skeleton has no joint '", root, "'");
  JointMask mask;
  mask.weights.assign(skeleton.joint_count(), 0.0f);
  mask.weights[std::size_t(root_joint)] = 1.0f;
  // The evaluation order puts every parent before its children, so one pass marks the subtree.
  for (const std::int32_t joint : skeleton.evaluation_order()) {
    const std::int32_t parent = skeleton.parents()[std::size_t(joint)];
    if (parent != kNoParent && mask.weights[std::size_t(parent)] == 1.0f) {
      mask.weights[std::size_t(joint)] = 1.0f;
    }
  }
  return mask;
}

Result<JointMask> mask_of_joints(const Skeleton& skeleton,
                                 std::span<const std::pair<std::string, float>> joints) {
  JointMask mask;
  mask.weights.assign(skeleton.joint_count(), 0.0f);
  std::vector<bool> named(skeleton.joint_count(), false);
  for (const auto& [name, weight] : joints) {
    const std::int32_t joint = skeleton.find_joint(name);
    if (joint < 0) return make_error("the skeleton has no joint '", name, "'");
    if (!(weight >= 0.0f && weight <= 1.0f)) {
      return make_error("joint '", name, "' has weight ", weight, ", outside [0, 1]");
    }
    if (named[std::size_t(joint)]) return make_error("joint '", name, "' is named twice");
    named[std::size_t(joint)] = true;
    mask.weights[std::size_t(joint)] = weight;
  }
  return mask;
}

float Fade::weight_at(double time_s) const {
  double x = duration_s > 0.0 ? (time_s - start_s) / duration_s : (time_s < start_s ? 0.0 : 1.0);
  x = std::clamp(x, 0.0, 1.0);
  if (curve == FadeCurve::kSmoothstep) x = x * x * (3.0 - 2.0 * x);
  return static_cast<float>(double(from) + (double(to) - double(from)) * x);
}

Crossfade crossfade(double start_s, double duration_s, FadeCurve curve) {
  return {Fade{start_s, duration_s, 1.0f, 0.0f, curve}, Fade{start_s, duration_s, 0.0f, 1.0f, curve}};
}

double Layer::clip_time(const Clip& clip, double time_s) const {
  return map_time(time_offset_s + double(rate) * time_s, clip.start_time(), clip.duration(), loop);
}

float Layer::weight_at(double time_s) const {
  return fade ? weight * fade->weight_at(time_s) : weight;
}

double Layer::reference_time(const Clip& clip) const {
  return reference_time_s ? map_time(*reference_time_s, clip.start_time(), clip.duration(), loop)
                          : double(clip.start_time());
}

namespace {

Status check_fade(const Fade& fade) {
  if (!std::isfinite(fade.start_s)) return make_error("fade start is not finite");
  if (!(fade.duration_s >= 0.0 && std::isfinite(fade.duration_s))) {
    return make_error("fade duration ", fade.duration_s, " is not a finite number ≥ 0");
  }
  if (!(fade.from >= 0.0f && fade.from <= 1.0f && fade.to >= 0.0f && fade.to <= 1.0f)) {
    return make_error("fade weights must lie in [0, 1]");
  }
  return {};
}

Result<Layer> resolve_layer(const LayerSpec& spec, const Asset& asset) {
  Result<std::size_t> clip = find_clip(asset, spec.animation);
  if (!clip) return clip.error();
  if (!std::isfinite(spec.time_offset_s)) return make_error("time_offset is not finite");
  if (!(std::abs(spec.rate) <= 1000.0f)) {
    return make_error("rate ", spec.rate, " is not a finite number within ±1000");
  }
  if (!(spec.weight >= 0.0f && spec.weight <= 1.0f)) {
    return make_error("weight ", spec.weight, " is outside [0, 1]");
  }
  if (spec.reference_time_s && !std::isfinite(*spec.reference_time_s)) {
    return make_error("reference_time is not finite");
  }
  if (spec.reference_time_s && spec.mode != BlendMode::kAdditive) {
    return make_error("reference_time is for additive layers only");
  }
  if (spec.fade) {
    if (Status fade = check_fade(*spec.fade); !fade) return fade.error();
  }
  if (spec.mask_root && spec.mask_joints) {
    return make_error("a mask names either a root or joints, not both");
  }
  Result<JointMask> mask = mask_of(spec, asset.skeleton);
  if (!mask) return make_error("mask: ", mask.error().message);
  return layer_of(spec, *clip, std::move(*mask));
}

}  // namespace

Result<JointMask> mask_of(const LayerSpec& spec, const Skeleton& skeleton) {
  if (spec.mask_root) return mask_of_subtree(skeleton, *spec.mask_root);
  if (spec.mask_joints) return mask_of_joints(skeleton, *spec.mask_joints);
  return JointMask{};
}

Layer layer_of(const LayerSpec& spec, std::size_t clip_index, JointMask mask) {
  Layer layer;
  layer.clip_index = clip_index;
  layer.time_offset_s = spec.time_offset_s;
  layer.rate = spec.rate;
  layer.loop = spec.loop;
  layer.weight = spec.weight;
  layer.mode = spec.mode;
  layer.mask = std::move(mask);
  layer.reference_time_s = spec.reference_time_s;
  layer.fade = spec.fade;
  return layer;
}

Result<Composition> resolve(std::span<const LayerSpec> layers, const Asset& asset) {
  if (layers.empty()) return make_error("a composition needs at least one layer");
  Composition composition;
  for (std::size_t i = 0; i < layers.size(); ++i) {
    Result<Layer> layer = resolve_layer(layers[i], asset);
    if (!layer) return make_error("layer ", i + 1, ": ", layer.error().message);
    composition.layers.push_back(std::move(*layer));
  }
  return composition;
}

}  // namespace inbetween::blend
