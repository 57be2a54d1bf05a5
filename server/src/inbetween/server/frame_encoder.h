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
// A Compact frame is a key frame (never a delta: a delta depends on what one subscriber
// acknowledged, so it cannot be shared), its joints quantised into quantized, caller-owned
// scratch of at least the frame's joint count.
void encode_shared_frame(const SampledPose& pose, const FrameFields& fields, BufferPool& pool,
                         std::span<protocol::QuantizedJoint> quantized, SharedFrame& out);

}  // namespace inbetween::server
