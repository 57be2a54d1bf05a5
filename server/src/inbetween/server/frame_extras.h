// (1.5) What a subscription's frames carry beyond the pose: its root motion and the events its
// frames' intervals crossed (schema/README.md, "Root motion" and "Events").
//
// Both are about the interval from a subscription's previous frame to this one, so both hang on
// a FrameChain: the playback time of the previous frame, or none (the first frame, a seek, a
// reload), when the frame reports no motion and crosses nothing. Root motion is sampled with the
// pose, in the tick's batch pass: the root's local transform at the clip time gives its ground
// frame within the loop (SampledRootMotion), the loop wraps since the previous frame add whole
// loops, and the pose goes out with the root in place.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "inbetween/clip_events.h"
#include "inbetween/math.h"
#include "inbetween/protocol/pose_codec.h"
#include "inbetween/root_motion.h"
#include "inbetween/server/clip_library.h"
#include "inbetween/server/refusal.h"

namespace inbetween::server {

// Where a subscription's previous frame was.
struct FrameChain {
  bool live = false;  // false: the next frame starts a chain
  double time_s = 0.0;  // its playback time before loop mapping (a composition's own time)
};

// One clip's root as a subscription (or a composition layer) plays it.
struct RootTracker {
  SampledRootMotion motion;
  GroundFrame last_within;
  double last_time_s = 0.0;  // playback time of the previous frame, before mapping
  double last_clip_s = 0.0;  // the clip time it mapped to
  bool live = false;  // false until its first frame (a layer added later starts a chain of its own)

  // The motion since the previous frame of the root sampled at clip_time_s for playback time
  // time_s; identity when !chained or on the tracker's first frame (then only remembered).
  GroundFrame advance(const Transform& root_local, double time_s, double clip_time_s,
                      LoopMode loop, double duration_s, bool chained);
};

// A root-motion subscription's state: its motion root, a tracker per clip it plays (one, or one
// per composition layer), where it has got to, and scratch for the in-place pose.
struct RootMotionStream {
  std::string requested_joint;  // as the client named it; empty: chosen from the clip
  std::int32_t joint = -1;
  std::vector<RootTracker> trackers;
  GroundFrame total;
  protocol::RootMotion wire;
  // A clip subscription's pose with the root in place (and its model matrices); a composition's
  // layers' poses, each with its root in place.
  std::vector<Transform> pose;
  std::vector<glm::mat4> model;
  std::vector<std::vector<Transform>> layer_poses;

  // Adds a frame's delta to the total and fills wire.
  void record(const GroundFrame& delta);
};

// Resolves a root-motion request against the clips a subscription plays (its clip, or its
// layers' clips; one skeleton): the named joint, or the motion root of the first clip that
// translates a joint (kept when
// out.joint is already set and no name was asked: reset it to -1 for another skeleton). The
// refusal (UnknownJoint) names what is missing. Samples each clip's start and end; the new
// trackers start chains of their own, the total carries on (a reload or a layer change does not
// move the character).
std::optional<Refusal> resolve_root_motion(std::span<const LibraryClip* const> clips,
                                           RootMotionStream& out);

// A clip subscription's frame: stream.pose becomes the sampled pose with the root in place (and
// stream.model its model matrices when model_space), and the root's motion since the previous
// frame is recorded. Allocates nothing.
void put_root_in_place(RootMotionStream& stream, const LibraryClip& clip,
                       std::span<const Transform> sampled, double time_s, double clip_time_s,
                       LoopMode loop, bool chained, bool model_space);

// Appends to out the events of clip crossed from playback time from_s to to_s (EventCrossing
// semantics), as layer `layer`. crossings is scratch. Allocates nothing once both have grown.
void append_crossed_events(const LibraryClip& clip, LoopMode loop, double from_s, double to_s,
                           std::uint16_t layer, std::vector<EventCrossing>& crossings,
                           std::vector<protocol::FrameEventView>& out);

}  // namespace inbetween::server
