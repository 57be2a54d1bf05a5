// A composition subscription as the server plays it (protocol 1.4, Subscribe.composition): the
// layers the client asked for, checked at the edge, resolved against the library, and blended
// every tick with blend::BlendJob from the layers' poses the tick's batch pass sampled.
//
// Every layer's clip must be of one file (one skeleton): the frame's joints are that skeleton's.
// Each layer keeps its request as blend::LayerSpec (clip names, joint names), the canonical
// state: a reload resolves the specs again, and Subscribed / CompositionChanged echo them.
// Floats (morph weights, properties) are not blended: composition frames carry none.
#pragma once

#include <flatbuffers/flatbuffers.h>

#include <cstddef>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "inbetween/blend/blend_job.h"
#include "inbetween/blend/composition.h"
#include "inbetween/math.h"
#include "inbetween/protocol/compact_codec.h"
#include "inbetween/protocol/wire.h"
#include "inbetween/server/clip_library.h"
#include "inbetween/server/frame_extras.h"
#include "inbetween/server/refusal.h"
#include "inbetween/server/tick_evaluator.h"

namespace inbetween::server {

// The most layers one composition may have.
inline constexpr std::size_t kMaxCompositionLayers = 16;

struct ServedLayer {
  // The layer as requested (spec.animation is the full clip name, "DemoRig/walk").
  blend::LayerSpec spec;
  std::shared_ptr<const LibraryClip> clip;
  // spec resolved: playback, weight, mode, mask weights (one per joint, or empty), fade.
  blend::Layer layer;
  // Additive layers: the clip's pose at its reference time, one per joint; else empty.
  std::vector<Transform> reference;
  InstanceState state;
};

struct ServedComposition {
  std::vector<ServedLayer> layers;
  // Scratch for the tick (sized when the layers change, so a tick allocates nothing).
  std::vector<blend::BlendLayer> blend_layers;
  std::vector<Transform> pose;
  std::vector<glm::mat4> model;

  const LibraryClip& first_clip() const { return *layers.front().clip; }
  // The joints the tick samples for it: every layer samples the whole skeleton.
  std::size_t sampled_joints() const;
};

// A wire layer as a spec, every field checked (finite, in range, known enums, a clip named).
std::optional<Refusal> spec_from_wire(const protocol::CompositionLayer* wire,
                                      blend::LayerSpec& out);

// Resolves spec against the library: the clip (UnknownClip), the same skeleton as `rig` when
// given (BadComposition naming both clips, first_clip being the other), the mask (UnknownJoint),
// the additive reference pose, a prepared sampling state.
std::optional<Refusal> resolve_layer(const blend::LayerSpec& spec, const ClipLibrary& library,
                                     const LibraryClip* first_clip, ServedLayer& out);

// The whole composition of a Subscribe: at least one layer, at most kMaxCompositionLayers, each
// checked and resolved. Errors name the layer (1-based).
std::optional<Refusal> build_composition(const protocol::Composition& wire,
                                         const ClipLibrary& library, ServedComposition& out);

// Resolves every layer's spec again (after a reload): out is left unchanged on failure.
std::optional<Refusal> reresolve(ServedComposition& composition, const ClipLibrary& library);

// Sizes the tick's scratch for the current layers (call after every change).
void prepare_scratch(ServedComposition& composition);

// The layers on the wire (Subscribed.composition, CompositionChanged.layers).
flatbuffers::Offset<flatbuffers::Vector<flatbuffers::Offset<protocol::CompositionLayer>>>
layers_to_wire(flatbuffers::FlatBufferBuilder& b, const ServedComposition& composition);

// The Compact quantisation of a composition's frames: per joint the union of its layers' clip
// ranges (an override blend stays inside it; additive layers can leave it and are clamped), no
// fixed rotations; joints selects the frame's joints.
protocol::CompactScheme compact_scheme_of(const ServedComposition& composition,
                                          std::span<const std::uint32_t> joints);

// The tick, before the batch pass: appends one instance per layer, at each layer's unmapped
// clip time at composition time time_s.
void append_instances(ServedComposition& composition, double time_s,
                      std::vector<TickEvaluator::Instance>& instances);

// The tick, after the batch pass: blends the layers' poses (instances first_instance … of the
// pass, as append_instances() put them) at composition time time_s into composition.pose, and
// into composition.model too when model_space. Allocates nothing.
// (1.5) With root_motion, each layer's root is put in place before the blend and the frame's
// root motion is the override layers' motions since the previous frame (chained) averaged by their
// weights at the root (layer weight × mask weight); additive layers add none.
void blend_layers(ServedComposition& composition, double time_s, const TickEvaluator& evaluator,
                  std::size_t first_instance, bool model_space,
                  RootMotionStream* root_motion = nullptr, bool chained = false);

// (1.5) Appends the events the composition's layers crossed from composition time from_s to
// to_s: each layer's own, on its own time line, for the layers of non-zero weight at to_s.
void append_crossed_events(const ServedComposition& composition, double from_s, double to_s,
                           std::vector<EventCrossing>& crossings,
                           std::vector<protocol::FrameEventView>& out);

// The clips of the layers, in order (for resolve_root_motion).
std::vector<const LibraryClip*> clips_of(const ServedComposition& composition);

}  // namespace inbetween::server
