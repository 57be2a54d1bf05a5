#include "inbetween/server/frame_encoder.h"

#include <algorithm>
#include <cassert>
#include <cstddef>
#include <optional>

#include "inbetween/protocol/pose_codec.h"

namespace inbetween::server {

namespace {

// A builder with room for a frame whose pose takes pose_bytes, its floats and its extras (root
// motion and events; null: none), and the builder's scratch: it never grows, so its buffer moves
// into the SharedFrame as it is (and a pose written into it stays where it was written).
flatbuffers::FlatBufferBuilder frame_builder(std::size_t pose_bytes, std::size_t float_count,
                                             const protocol::FrameExtras* extras,
                                             BufferPool& pool) {
  std::size_t extras_bytes = 0;
  if (extras != nullptr) {
    extras_bytes = sizeof(protocol::RootMotion) + 8;
    for (const protocol::FrameEventView& e : extras->events) extras_bytes += e.name.size() + 40;
  }
  return flatbuffers::FlatBufferBuilder(
      pose_bytes + float_count * sizeof(float) + extras_bytes + 512, &pool);
}

// The frame's scalars, with id and sequence 0 but stored (HeaderFields::kPatchable): every
// subscriber's frame has this one layout, and head_for() patches them in a copy of the head.
protocol::FrameHeader patchable_header(const FrameFields& fields) {
  return {0, 0, fields.tick, fields.time_ns, fields.clip_time_s, fields.extras};
}

// Where head_for() patches out's bytes.
void record_patch(SharedFrame& out) {
  // FlatBuffers writes back to front: the tables built last (PoseFrame, the envelope) come first,
  // so the per-subscriber fields sit in the first hundred bytes or so, before the pose.
  const std::optional<protocol::FrameHeaderOffsets> at =
      protocol::locate_frame_header({out.bytes.data(), out.bytes.size()});
  assert(at.has_value());
  out.patch.subscription_id_offset = at->subscription_id;
  out.patch.sequence_offset = at->sequence;
  out.patch.compact_base_offset = at->compact_base;
  out.patch.head_bytes = std::max<std::uint32_t>(
      {at->subscription_id + std::uint32_t(sizeof(std::uint32_t)),
       at->sequence + std::uint32_t(sizeof(std::uint64_t)),
       at->compact_base == 0 ? 0u : at->compact_base + std::uint32_t(sizeof(std::uint64_t))});
}

}  // namespace

void encode_shared_frame(const SampledPose& pose, const FrameFields& fields, BufferPool& pool,
                         std::span<protocol::QuantizedJoint> quantized, SharedFrame& out) {
  const std::size_t n = fields.all_joints ? pose.local.size() : fields.joints.size();
  // A bound on the bytes a joint takes (a compact key frame takes at most its float32 size).
  const std::size_t joint_bytes = fields.space == protocol::Space::Local
                                      ? sizeof(protocol::Transform)
                                      : sizeof(protocol::Affine);
  flatbuffers::FlatBufferBuilder b =
      frame_builder(n * joint_bytes, pose.floats.size(), fields.extras, pool);
  const protocol::FrameHeader header = patchable_header(fields);
  const std::span<const std::uint32_t> joints =
      fields.all_joints ? std::span<const std::uint32_t>() : fields.joints;
  if (fields.compact != nullptr) {
    assert(fields.space == protocol::Space::Local && quantized.size() >= n);
    const std::span<protocol::QuantizedJoint> frame_joints = quantized.first(n);
    protocol::quantize_pose(*fields.compact, pose.local, joints, frame_joints);
    protocol::encode_compact_pose_frame(b, header, *fields.compact, frame_joints, pose.floats);
  } else if (fields.space == protocol::Space::Local) {
    protocol::encode_pose_frame(b, header, pose.local, joints, pose.floats);
  } else {
    protocol::encode_pose_frame(b, header, pose.model, joints, pose.floats);
  }
  out.bytes = b.Release();
  record_patch(out);
}

void begin_shared_frame(std::size_t joint_count, std::size_t float_count, BufferPool& pool,
                        InPlaceFrame& in_place) {
  // A frame sampled in place has no extras (end_shared_frame checks).
  in_place.builder =
      frame_builder(joint_count * sizeof(protocol::Transform), float_count, nullptr, pool);
  in_place.frame = protocol::begin_pose_frame(in_place.builder, joint_count);
}

void end_shared_frame(InPlaceFrame& in_place, const FrameFields& fields,
                      std::span<const float> floats, SharedFrame& out) {
  assert(fields.compact == nullptr && fields.space == protocol::Space::Local && fields.all_joints &&
         fields.extras == nullptr);
  protocol::end_pose_frame(in_place.builder, patchable_header(fields), in_place.frame, floats);
  out.bytes = in_place.builder.Release();
  in_place.frame = {};
  record_patch(out);
}

void encode_shared_delta(const FrameFields& fields, std::span<const protocol::QuantizedJoint> pose,
                         std::span<const protocol::QuantizedJoint> base,
                         std::span<const float> floats, BufferPool& pool, SharedFrame& out) {
  assert(fields.compact != nullptr && pose.size() == fields.compact->joint_count() &&
         base.size() == pose.size());
  flatbuffers::FlatBufferBuilder b = frame_builder(
      protocol::compact_stream_bytes(*fields.compact, pose, base), floats.size(), fields.extras,
      pool);
  // Base sequence 0, stored (every delta stores compact_base): head_for() patches it.
  protocol::encode_compact_pose_frame(b, patchable_header(fields), *fields.compact, pose, floats,
                                      {0, base});
  out.bytes = b.Release();
  record_patch(out);
  assert(out.patch.compact_base_offset != 0);
}

}  // namespace inbetween::server
