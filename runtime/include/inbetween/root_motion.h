// Root motion: a clip's travel over the ground taken out of its poses and handed over as a delta
// per frame — what a networked game replicates and applies to a character's capsule, while the
// animation plays in place.
//
// Conventions: Y is up (glTF's and BVH's). The motion root is one joint; its ground frame at a
// time is its local translation's X and Z and its yaw (the twist of its rotation about Y, from the
// swing-twist decomposition), in its parent's space. A ground frame composes like a 2D rigid
// transform: (yaw₁, p₁) ∘ (yaw₂, p₂) = (yaw₁ + yaw₂, p₁ + R_y(yaw₁) p₂).
//
// Playback times are unmapped (before loop mapping, see clip_events.h). For kLoop the ground
// frame keeps accumulating over cycles — each cycle adds the clip's start-to-end motion, turned
// by the yaw gathered so far — so deltas are continuous across the wrap; kPingPong walks back the
// way it came; kClamp stops at the ends.
#pragma once

#include <cstdint>
#include <string_view>

#include "inbetween/clip.h"
#include "inbetween/math.h"
#include "inbetween/result.h"
#include "inbetween/skeleton.h"

namespace inbetween {

struct GroundFrame {
  glm::dvec3 position{0.0};  // y is always 0
  double yaw_rad = 0.0;
};

// a ∘ b, and the inverse.
GroundFrame compose(const GroundFrame& a, const GroundFrame& b);
GroundFrame inverse(const GroundFrame& a);

// The yaw of a rotation: the angle of its twist about +Y, in (−π, π]. 0 when the rotation has no
// twist part (a half turn about a horizontal axis).
double yaw_of(const glm::dquat& q);

// The ground frame of a root's local transform: its X and Z, and the yaw of its rotation.
GroundFrame ground_frame_of(const Transform& root_local);

// root_local with its ground frame replaced by ground's: height, pitch and roll stay.
Transform with_ground_frame(const Transform& root_local, const GroundFrame& ground);

// The motion root: the named joint, or without a name the highest joint (fewest ancestors; the
// first of equals) that the clip translates. Errors name what is missing.
Result<std::int32_t> motion_root(const Clip& clip, const Skeleton& skeleton,
                                 std::string_view name = {});

// The root's motion over a clip, sampled with the reference evaluator.
class RootMotion {
 public:
  RootMotion(const Clip& clip, const Skeleton& skeleton, std::int32_t root);

  // The root's ground frame relative to its frame at the clip's start, at a playback time.
  GroundFrame at(double playback_time_s, LoopMode mode) const;
  // The motion from one playback time to another, in the frame of the first: translation in
  // the character's facing at from_s, yaw the turn since. What a frame's root-motion delta is.
  GroundFrame delta(double from_s, double to_s, LoopMode mode) const;
  // Takes the ground motion out of the root's local transform: X and Z and the yaw become those
  // of the clip's start; height, pitch and roll stay.
  Transform in_place(const Transform& root_local) const;

 private:
  GroundFrame ground_at_clip_time(double clip_time_s) const;

  const Clip& clip_;
  const Skeleton& skeleton_;
  std::int32_t root_;
  const Track* translation_ = nullptr;
  const Track* rotation_ = nullptr;
  GroundFrame start_, start_inverse_, cycle_;  // cycle_: start-to-end motion of one loop
};

// Root motion from root transforms sampled elsewhere (the server's batch pass samples them with
// the rest of the pose): the root's local transform at the clip's start and at its end fix one
// loop's motion; each frame then gives the root's transform at the clip time its playback time
// mapped to, and the number of whole loops between two frames. Equal to RootMotion on the same
// samples (tests/runtime/root_motion_test.cpp).
class SampledRootMotion {
 public:
  SampledRootMotion(const Transform& root_at_start, const Transform& root_at_end);

  // Where within a loop a sampled root is: its ground frame relative to the clip's start.
  GroundFrame within_loop(const Transform& root_local) const;
  // The motion from one frame to the next, in the frame of the first: loops is the number of
  // loop wraps between them (positive forward, negative backward; 0 unless the mode is kLoop).
  GroundFrame delta(const GroundFrame& from_within, std::int64_t loops,
                    const GroundFrame& to_within) const;
  // The root with its ground motion taken out (as RootMotion::in_place).
  Transform in_place(const Transform& root_local) const { return with_ground_frame(root_local, start_); }

 private:
  GroundFrame start_, start_inverse_, cycle_;
};

// The loop wraps between two playback times of a clip, from the clip times they were sampled at:
// the whole loops by which (playback − clip time) differs, 0 for a clip of no duration.
std::int64_t loops_between(double from_playback_s, double from_clip_s, double to_playback_s,
                           double to_clip_s, double duration_s);

}  // namespace inbetween
