#include "inbetween/blend/reference_blend.h"

#include <cassert>
#include <cmath>

#include <glm/gtc/quaternion.hpp>

#include "inbetween/reference_evaluator.h"

namespace inbetween::blend {

namespace {

using DQuat = glm::dquat;
using DVec3 = glm::dvec3;

float joint_weight(const LayerPose& layer, std::size_t joint) {
  return layer.joint_weights.empty() ? layer.weight : layer.weight * layer.joint_weights[joint];
}

// slerp(identity, d, w) on the shortest arc, for a unit d.
DQuat partial_rotation(DQuat d, double w) {
  if (d.w < 0.0) d = -d;
  const double sin_half = std::sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
  if (sin_half == 0.0) return DQuat(1.0, 0.0, 0.0, 0.0);
  const double half = std::atan2(sin_half, d.w);
  const double k = std::sin(w * half) / sin_half;
  return DQuat(std::cos(w * half), k * d.x, k * d.y, k * d.z);
}

double scale_ratio(double clip, double reference) { return reference == 0.0 ? 1.0 : clip / reference; }

}  // namespace

void reference_blend(std::span<const LayerPose> layers, std::span<const Transform> rest_pose,
                     std::span<Transform> out) {
  assert(out.size() == rest_pose.size());
  for (std::size_t j = 0; j < rest_pose.size(); ++j) {
    double total = 0.0;
    DVec3 translation(0.0), scale(0.0);
    DQuat rotation(0.0, 0.0, 0.0, 0.0), first(1.0, 0.0, 0.0, 0.0);
    for (const LayerPose& layer : layers) {
      const double w = joint_weight(layer, j);
      if (layer.mode != BlendMode::kOverride || !(w > 0.0)) continue;
      const Transform& x = layer.local[j];
      DQuat q(x.rotation);
      if (total == 0.0) first = q;
      if (std::signbit(glm::dot(first, q))) q = -q;  // −0 too, as BlendJob's sign-bit flip
      rotation = DQuat(rotation.w + w * q.w, rotation.x + w * q.x, rotation.y + w * q.y,
                       rotation.z + w * q.z);
      translation += w * DVec3(x.translation);
      scale += w * DVec3(x.scale);
      total += w;
    }
    if (total > 0.0) {
      translation /= total;
      scale /= total;
      rotation = glm::normalize(rotation);
    } else {
      translation = DVec3(rest_pose[j].translation);
      scale = DVec3(rest_pose[j].scale);
      rotation = DQuat(rest_pose[j].rotation);
    }
    for (const LayerPose& layer : layers) {
      const double w = joint_weight(layer, j);
      if (layer.mode != BlendMode::kAdditive || !(w > 0.0)) continue;
      const Transform& x = layer.local[j];
      const Transform& r = layer.reference[j];
      const DQuat delta = glm::normalize(glm::conjugate(glm::normalize(DQuat(r.rotation))) *
                                         glm::normalize(DQuat(x.rotation)));
      rotation = glm::normalize(rotation * partial_rotation(delta, w));
      translation += w * (DVec3(x.translation) - DVec3(r.translation));
      for (int k = 0; k < 3; ++k) {
        scale[k] *= 1.0 + w * (scale_ratio(x.scale[k], r.scale[k]) - 1.0);
      }
    }
    out[j].translation = glm::vec3(translation);
    out[j].rotation = glm::quat(rotation);
    out[j].scale = glm::vec3(scale);
  }
}

namespace {

bool same_target(const ChannelTarget& a, const ChannelTarget& b) {
  return a.joint == b.joint && a.path == b.path && a.property == b.property;
}

}  // namespace

void reference_sample_composition(const Composition& composition, const Asset& asset,
                                  double time_s, ComposedPose& out) {
  const Skeleton& skeleton = asset.skeleton;
  const std::size_t n = skeleton.joint_count();
  std::vector<Pose> poses(composition.layers.size()), references(composition.layers.size());
  std::vector<LayerPose> layer_poses;
  for (std::size_t i = 0; i < composition.layers.size(); ++i) {
    const Layer& layer = composition.layers[i];
    const Clip& clip = asset.clips[layer.clip_index];
    // Times are mapped by the layer already: sample them as clamped clip times.
    reference::sample_clip(clip, skeleton, layer.clip_time(clip, time_s), LoopMode::kClamp,
                           poses[i]);
    if (layer.mode == BlendMode::kAdditive) {
      reference::sample_clip(clip, skeleton, layer.reference_time(clip), LoopMode::kClamp,
                             references[i]);
    }
    layer_poses.push_back({poses[i].local, layer.weight_at(time_s), layer.mask.weights,
                           layer.mode, references[i].local});
  }
  out.local.resize(n);
  reference_blend(layer_poses, skeleton.rest_pose(), out.local);

  // Float targets, in the order the layers first animate them.
  out.floats.clear();
  for (const Layer& layer : composition.layers) {
    for (const Channel& channel : asset.clips[layer.clip_index].channels()) {
      if (channel.float_offset < 0) continue;
      bool seen = false;
      for (const FloatTarget& f : out.floats) seen = seen || same_target(f.target, channel.target);
      if (!seen) {
        out.floats.push_back({channel.target, std::vector<float>(
                                                  std::size_t(channel.track.components()), 0.0f)});
      }
    }
  }
  std::vector<double> sum;
  for (FloatTarget& f : out.floats) {
    const std::size_t count = f.values.size();
    sum.assign(count, 0.0);
    double weight_sum = 0.0;
    const std::size_t joint = std::size_t(f.target.joint);
    // Override layers that animate the target, normalised; then the additive ones.
    for (int pass = 0; pass < 2; ++pass) {
      const BlendMode mode = pass == 0 ? BlendMode::kOverride : BlendMode::kAdditive;
      if (pass == 1 && weight_sum > 0.0) {
        for (double& v : sum) v /= weight_sum;
      }
      for (std::size_t i = 0; i < composition.layers.size(); ++i) {
        const Layer& layer = composition.layers[i];
        if (layer.mode != mode) continue;
        const double w = layer_poses[i].joint_weights.empty()
                             ? layer_poses[i].weight
                             : layer_poses[i].weight * layer_poses[i].joint_weights[joint];
        if (!(w > 0.0)) continue;
        for (const Channel& channel : asset.clips[layer.clip_index].channels()) {
          if (channel.float_offset < 0 || !same_target(channel.target, f.target)) continue;
          const std::size_t offset = std::size_t(channel.float_offset);
          for (std::size_t k = 0; k < count && k < std::size_t(channel.track.components()); ++k) {
            const double value = poses[i].floats[offset + k];
            if (mode == BlendMode::kOverride) {
              sum[k] += w * value;
            } else {
              sum[k] += w * (value - double(references[i].floats[offset + k]));
            }
          }
          if (mode == BlendMode::kOverride) weight_sum += w;
        }
      }
    }
    for (std::size_t k = 0; k < count; ++k) f.values[k] = static_cast<float>(sum[k]);
  }
}

}  // namespace inbetween::blend
