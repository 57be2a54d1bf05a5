#include "inbetween/server/served_composition.h"

#include <fmt/format.h>

#include <algorithm>
#include <cassert>
#include <cmath>

#include "inbetween/pose.h"

namespace inbetween::server {

namespace {

using protocol::ErrorCode;

constexpr float kMaxRate = 1000.0f;

std::string shown(std::string_view text) {
  std::string out;
  for (char c : text.substr(0, 200)) out += (c >= 0x20 && c < 0x7f) ? c : '?';
  return out;
}

Refusal bad(std::string message) { return {ErrorCode::BadRequest, std::move(message)}; }

std::optional<Refusal> with_layer(std::optional<Refusal> refusal, std::size_t index) {
  if (refusal) refusal->message = fmt::format("layer {}: {}", index + 1, refusal->message);
  return refusal;
}

}  // namespace

std::size_t ServedComposition::sampled_joints() const {
  return layers.size() * first_clip().skeleton().joint_count();
}

std::optional<Refusal> spec_from_wire(const protocol::CompositionLayer* wire,
                                      blend::LayerSpec& out) {
  if (wire == nullptr) return Refusal{ErrorCode::BadComposition, "the layer is missing"};
  if (wire->clip() == nullptr || wire->clip()->size() == 0) return bad("the layer names no clip");
  out = blend::LayerSpec();
  out.animation = wire->clip()->str();
  const float weight = wire->weight();
  if (!(weight >= 0.0f && weight <= 1.0f)) {
    return bad(fmt::format("weight {} is outside [0, 1]", weight));
  }
  out.weight = weight;
  if (std::uint8_t(wire->mode()) > std::uint8_t(protocol::BlendMode::MAX)) {
    return bad(fmt::format("unknown blend mode {}", unsigned(wire->mode())));
  }
  out.mode = wire->mode() == protocol::BlendMode::Additive ? blend::BlendMode::kAdditive
                                                           : blend::BlendMode::kOverride;
  if (!std::isfinite(wire->time_offset())) return bad("time_offset is not finite");
  out.time_offset_s = wire->time_offset();
  if (!(std::fabs(wire->rate()) <= kMaxRate)) {
    return {{ErrorCode::BadRate,
             fmt::format("rate {} is not finite with |rate| <= 1000", wire->rate())}};
  }
  out.rate = wire->rate();
  if (std::uint8_t(wire->loop_mode()) > std::uint8_t(protocol::LoopMode::MAX)) {
    return bad(fmt::format("unknown loop mode {}", unsigned(wire->loop_mode())));
  }
  out.loop = static_cast<LoopMode>(wire->loop_mode());
  if (const protocol::JointMask* mask = wire->mask()) {
    const bool has_root = mask->root() != nullptr;
    const bool has_joints = mask->joints() != nullptr;
    if (has_root == has_joints) {
      return bad("a mask names either a root joint or joints with weights, exactly one of them");
    }
    if (has_root) {
      out.mask_root = mask->root()->str();
    } else {
      std::vector<std::pair<std::string, float>> joints;
      for (const protocol::MaskJoint* joint : *mask->joints()) {
        if (joint == nullptr || joint->name() == nullptr) return bad("a mask joint has no name");
        if (!(joint->weight() >= 0.0f && joint->weight() <= 1.0f)) {
          return bad(fmt::format("mask joint '{}' has weight {}, outside [0, 1]",
                                 shown(joint->name()->string_view()), joint->weight()));
        }
        joints.emplace_back(joint->name()->str(), joint->weight());
      }
      out.mask_joints = std::move(joints);
    }
  }
  if (wire->reference_time()) {
    if (!std::isfinite(*wire->reference_time())) return bad("reference_time is not finite");
    if (out.mode != blend::BlendMode::kAdditive) {
      return bad("reference_time is for additive layers only");
    }
    out.reference_time_s = *wire->reference_time();
  }
  if (const protocol::LayerFade* fade = wire->fade()) {
    if (!std::isfinite(fade->start())) return bad("fade start is not finite");
    if (!(fade->duration() >= 0.0 && std::isfinite(fade->duration()))) {
      return bad(fmt::format("fade duration {} is not a finite number >= 0", fade->duration()));
    }
    if (!(fade->from_weight() >= 0.0f && fade->from_weight() <= 1.0f && fade->to_weight() >= 0.0f &&
          fade->to_weight() <= 1.0f)) {
      return bad("fade weights (from_weight, to_weight) must lie in [0, 1]");
    }
    if (std::uint8_t(fade->curve()) > std::uint8_t(protocol::FadeCurve::MAX)) {
      return bad(fmt::format("unknown fade curve {}", unsigned(fade->curve())));
    }
    out.fade =
        blend::Fade{fade->start(), fade->duration(), fade->from_weight(), fade->to_weight(),
                    fade->curve() == protocol::FadeCurve::Smoothstep ? blend::FadeCurve::kSmoothstep
                                                                     : blend::FadeCurve::kLinear};
  }
  return std::nullopt;
}

std::optional<Refusal> resolve_layer(const blend::LayerSpec& spec, const ClipLibrary& library,
                                     const LibraryClip* first_clip, ServedLayer& out) {
  std::shared_ptr<const LibraryClip> clip = library.find(spec.animation);
  if (!clip) {
    return Refusal{ErrorCode::UnknownClip,
                   fmt::format("no clip named '{}' ({} clips served; ListClips lists them)",
                               shown(spec.animation), library.size())};
  }
  if (first_clip != nullptr && clip->rig != first_clip->rig) {
    return Refusal{ErrorCode::BadComposition,
                   fmt::format("clip '{}' has another skeleton than '{}': every layer of a "
                               "composition must play a clip of the same file",
                               clip->name, first_clip->name)};
  }
  const Skeleton& skeleton = clip->skeleton();
  Result<blend::JointMask> mask = blend::mask_of(spec, skeleton);
  if (!mask) {
    // An unknown name is the common case; a repeated one is a bad request.
    const bool unknown = mask.error().message.find("has no joint") != std::string::npos;
    return Refusal{unknown ? ErrorCode::UnknownJoint : ErrorCode::BadRequest,
                   fmt::format("mask of clip '{}': {}", clip->name, mask.error().message)};
  }
  blend::Layer layer = blend::layer_of(spec, 0, std::move(*mask));
  out.reference.clear();
  if (spec.mode == blend::BlendMode::kAdditive) {
    out.reference.resize(skeleton.joint_count());
    if (spec.reference_time_s) {
      sample_pose(*clip->prepared, skeleton, *spec.reference_time_s, spec.loop, out.reference);
    } else {
      sample_pose(*clip->prepared, skeleton, clip->timeline.start_time(), LoopMode::kClamp,
                  out.reference);
    }
  }
  out.spec = spec;
  out.spec.animation = clip->name;
  out.layer = std::move(layer);
  out.state.prepare(*clip->prepared);
  out.clip = std::move(clip);
  return std::nullopt;
}

std::optional<Refusal> build_composition(const protocol::Composition& wire,
                                         const ClipLibrary& library, ServedComposition& out) {
  const std::size_t count = wire.layers() ? wire.layers()->size() : 0;
  if (count == 0) return Refusal{ErrorCode::BadComposition, "the composition has no layer"};
  if (count > kMaxCompositionLayers) {
    return Refusal{ErrorCode::BadComposition,
                   fmt::format("the composition has {} layers, more than the limit of {}", count,
                               kMaxCompositionLayers)};
  }
  out.layers.clear();
  out.layers.reserve(count);
  for (std::size_t i = 0; i < count; ++i) {
    blend::LayerSpec spec;
    if (auto refusal = spec_from_wire(wire.layers()->Get(flatbuffers::uoffset_t(i)), spec)) {
      return with_layer(std::move(refusal), i);
    }
    ServedLayer layer;
    const LibraryClip* first = out.layers.empty() ? nullptr : out.layers.front().clip.get();
    if (auto refusal = resolve_layer(spec, library, first, layer)) {
      return with_layer(std::move(refusal), i);
    }
    out.layers.push_back(std::move(layer));
  }
  prepare_scratch(out);
  return std::nullopt;
}

std::optional<Refusal> reresolve(ServedComposition& composition, const ClipLibrary& library) {
  std::vector<ServedLayer> layers;
  layers.reserve(composition.layers.size());
  for (std::size_t i = 0; i < composition.layers.size(); ++i) {
    ServedLayer layer;
    const LibraryClip* first = layers.empty() ? nullptr : layers.front().clip.get();
    if (auto refusal = resolve_layer(composition.layers[i].spec, library, first, layer)) {
      return with_layer(std::move(refusal), i);
    }
    layers.push_back(std::move(layer));
  }
  composition.layers = std::move(layers);
  prepare_scratch(composition);
  return std::nullopt;
}

void prepare_scratch(ServedComposition& composition) {
  const std::size_t joints = composition.first_clip().skeleton().joint_count();
  composition.blend_layers.resize(composition.layers.size());
  composition.pose.resize(joints);
  composition.model.resize(joints);
}

flatbuffers::Offset<flatbuffers::Vector<flatbuffers::Offset<protocol::CompositionLayer>>>
layers_to_wire(flatbuffers::FlatBufferBuilder& b, const ServedComposition& composition) {
  std::vector<flatbuffers::Offset<protocol::CompositionLayer>> layers;
  for (const ServedLayer& layer : composition.layers) {
    const blend::LayerSpec& spec = layer.spec;
    flatbuffers::Offset<protocol::JointMask> mask;
    if (spec.mask_root) {
      mask = protocol::CreateJointMask(b, b.CreateString(*spec.mask_root));
    } else if (spec.mask_joints) {
      std::vector<flatbuffers::Offset<protocol::MaskJoint>> joints;
      for (const auto& [name, weight] : *spec.mask_joints) {
        joints.push_back(protocol::CreateMaskJoint(b, b.CreateString(name), weight));
      }
      mask = protocol::CreateJointMask(b, 0, b.CreateVector(joints));
    }
    flatbuffers::Offset<protocol::LayerFade> fade;
    if (spec.fade) {
      fade = protocol::CreateLayerFade(
          b, spec.fade->start_s, spec.fade->duration_s, spec.fade->from, spec.fade->to,
          spec.fade->curve == blend::FadeCurve::kSmoothstep ? protocol::FadeCurve::Smoothstep
                                                            : protocol::FadeCurve::Linear);
    }
    const auto clip = b.CreateString(spec.animation);
    protocol::CompositionLayerBuilder lb(b);
    lb.add_clip(clip);
    lb.add_weight(spec.weight);
    lb.add_mode(spec.mode == blend::BlendMode::kAdditive ? protocol::BlendMode::Additive
                                                         : protocol::BlendMode::Override);
    lb.add_time_offset(spec.time_offset_s);
    lb.add_rate(spec.rate);
    lb.add_loop_mode(static_cast<protocol::LoopMode>(spec.loop));
    if (!mask.IsNull()) lb.add_mask(mask);
    if (spec.reference_time_s) lb.add_reference_time(*spec.reference_time_s);
    if (!fade.IsNull()) lb.add_fade(fade);
    layers.push_back(lb.Finish());
  }
  return b.CreateVector(layers);
}

protocol::CompactScheme compact_scheme_of(const ServedComposition& composition,
                                          std::span<const std::uint32_t> joints) {
  protocol::CompactScheme all = composition.first_clip().compact;
  all.rotation_fixed.clear();
  all.rotation_value.clear();
  for (std::size_t l = 1; l < composition.layers.size(); ++l) {
    const protocol::CompactScheme& other = composition.layers[l].clip->compact;
    auto unite = [](protocol::AxisRange& into, const protocol::AxisRange& from) {
      const glm::vec3 high = glm::max(into.min + into.extent, from.min + from.extent);
      into.min = glm::min(into.min, from.min);
      into.extent = high - into.min;
    };
    for (std::size_t j = 0; j < all.joint_count(); ++j) {
      unite(all.translation[j], other.translation[j]);
      unite(all.scale[j], other.scale[j]);
    }
  }
  return protocol::select_frame_joints(all, joints);
}

void append_instances(ServedComposition& composition, double time_s,
                      std::vector<TickEvaluator::Instance>& instances) {
  for (ServedLayer& layer : composition.layers) {
    // The batch sampler maps the unmapped layer time by the layer's loop mode, as
    // blend::Layer::clip_time does.
    const double layer_time = layer.layer.time_offset_s + double(layer.layer.rate) * time_s;
    instances.push_back({layer.clip->prepared.get(), &layer.clip->skeleton(), &layer.state,
                         layer_time, layer.layer.loop, false});
  }
}

void blend_layers(ServedComposition& composition, double time_s, const TickEvaluator& evaluator,
                  std::size_t first_instance, bool model_space, RootMotionStream* root_motion,
                  bool chained) {
  const Skeleton& skeleton = composition.first_clip().skeleton();
  GroundFrame motion;  // the weighted sum of the override layers' root motions
  double motion_weight = 0.0;
  for (std::size_t l = 0; l < composition.layers.size(); ++l) {
    const ServedLayer& layer = composition.layers[l];
    blend::BlendLayer& b = composition.blend_layers[l];
    b.local = evaluator.local(first_instance + l);
    b.weight = layer.layer.weight_at(time_s);
    b.joint_weights = layer.layer.mask.weights;
    b.mode = layer.layer.mode;
    b.reference = layer.reference;
    if (root_motion == nullptr) continue;
    // The layer's pose with its root in place, and the root's motion on the layer's time line.
    std::vector<Transform>& in_place = root_motion->layer_poses[l];
    std::copy(b.local.begin(), b.local.end(), in_place.begin());
    const std::size_t j = std::size_t(root_motion->joint);
    RootTracker& tracker = root_motion->trackers[l];
    const double layer_time = layer.layer.time_offset_s + double(layer.layer.rate) * time_s;
    const GroundFrame delta = tracker.advance(
        in_place[j], layer_time, sampled_time(*layer.clip->prepared, layer_time, layer.layer.loop),
        layer.layer.loop, layer.clip->clip().duration(), chained);
    in_place[j] = tracker.motion.in_place(in_place[j]);
    b.local = in_place;
    if (layer.layer.mode == blend::BlendMode::kAdditive) continue;
    const double w = double(b.weight) * (b.joint_weights.empty() ? 1.0 : double(b.joint_weights[j]));
    motion.position += w * delta.position;
    motion.yaw_rad += w * delta.yaw_rad;
    motion_weight += w;
  }
  const blend::BlendJob job{composition.blend_layers, skeleton.rest_pose(), composition.pose};
  assert(job.validate().ok());
  job.run();
  if (model_space) local_to_model(skeleton, composition.pose, composition.model);
  if (root_motion != nullptr) {
    if (motion_weight > 0.0) {
      motion.position /= motion_weight;
      motion.yaw_rad /= motion_weight;
    }
    root_motion->record(motion);
  }
}

void append_crossed_events(const ServedComposition& composition, double from_s, double to_s,
                           std::vector<EventCrossing>& crossings,
                           std::vector<protocol::FrameEventView>& out) {
  for (std::size_t l = 0; l < composition.layers.size(); ++l) {
    const ServedLayer& layer = composition.layers[l];
    // A layer faded out (a crossfade's source, a weight set to 0) is not seen: nor are its events.
    if (!(layer.layer.weight_at(to_s) > 0.0f)) continue;
    const double rate = double(layer.layer.rate);
    append_crossed_events(*layer.clip, layer.layer.loop, layer.layer.time_offset_s + rate * from_s,
                          layer.layer.time_offset_s + rate * to_s, std::uint16_t(l), crossings,
                          out);
  }
}

std::vector<const LibraryClip*> clips_of(const ServedComposition& composition) {
  std::vector<const LibraryClip*> clips;
  for (const ServedLayer& layer : composition.layers) clips.push_back(layer.clip.get());
  return clips;
}

}  // namespace inbetween::server
