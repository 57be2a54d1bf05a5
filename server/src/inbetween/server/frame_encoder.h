// The one place the server turns a sampled pose into PoseFrame bytes, on the pure codecs of
// inbetween/protocol/pose_codec.h: no server state, only the pose, the frame's fields and the pool
// its memory comes from.
#pragma once

#include <cstdint>
#include <glm/glm.hpp>
#include <span>

#include "inbetween/math.h"
#include "inbetween/protocol/compact_codec.h"
#include "inbetween/protocol/wire.h"
#include "inbetween/server/buffer_pool.h"
#include "inbetween/server/shared_frame.h"

namespace inbetween::server {

// One sampled pose: a local transform per skeleton joint, model matrices (model space only) and
// the clip's floats. Not owned.
struct SampledPose {
  std::span<const Transform> local;
  std::span<const glm::mat4> model;
  std::span<const float> floats;
};

// What a frame carries besides the pose.
struct FrameFields {
  std::uint64_t tick = 0;
  std::int64_t time_ns = 0;
  double clip_time_s = 0.0;
  protocol::Space space = protocol::Space::Local;
  // The skeleton joints the frame carries, in order; all_joints: every joint in skeleton order
  // (then joints is not read).
  std::span<const std::uint32_t> joints;
  bool all_joints = true;
  // Encoding Compact (space Local): the quantisation, one range per frame joint. Null: Float32.
  const protocol::CompactScheme* compact = nullptr;
  // (1.5) Root motion and events (null: none).
  const protocol::FrameExtras* extras = nullptr;
};

// Encodes the frame into out.bytes (a size-prefixed envelope, built in pool) with subscription
// id and sequence left 0 but present, and records where they are (out.patch): head_for() then
// gives each subscriber its own. The bytes equal, for any id and sequence patched in, what
// protocol::encode_pose_frame builds for them.
// A Compact frame is a key frame, its joints quantised into quantized, caller-owned scratch of at
// least the frame's joint count (the integers encode_shared_delta() then takes).
void encode_shared_frame(const SampledPose& pose, const FrameFields& fields, BufferPool& pool,
                         std::span<protocol::QuantizedJoint> quantized, SharedFrame& out);

// The same encoding in two steps, for a Float32 frame of every joint in space Local with no extras
// (the common case, where the wire's layout is the sampler's): begin_shared_frame() lays out the
// frame's transforms in a buffer of pool and says where (in_place.frame.transforms: the span to
// sample into), end_shared_frame() writes the rest around what was sampled there and moves the
// bytes into out. The pose is never copied: the sampler wrote the wire structs.
struct InPlaceFrame {
  flatbuffers::FlatBufferBuilder builder;
  protocol::PoseFrameInPlace frame;
};
void begin_shared_frame(std::size_t joint_count, std::size_t float_count, BufferPool& pool,
                        InPlaceFrame& in_place);
void end_shared_frame(InPlaceFrame& in_place, const FrameFields& fields,
                      std::span<const float> floats, SharedFrame& out);

// (1.3) The Compact delta of the same frame (fields.compact set; pose: its integers, one per
// frame joint) against base (the integers of an earlier frame, as many), with compact_base
// present too (out.patch.compact_base_offset): every subscriber whose acknowledged base holds
// these integers shares it, head_for() writing in its own id, sequence and base sequence.
void encode_shared_delta(const FrameFields& fields, std::span<const protocol::QuantizedJoint> pose,
                         std::span<const protocol::QuantizedJoint> base,
                         std::span<const float> floats, BufferPool& pool, SharedFrame& out);

}  // namespace inbetween::server
