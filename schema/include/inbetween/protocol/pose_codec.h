// Pure frame codecs: the PoseFrame and Subscribed messages built from plain inputs, with no server
// state, so that sampling and encoding can run anywhere (a worker thread, a test, a benchmark) and
// one encoding can be shared by many subscribers.
//
// Shared frames. A PoseFrame's bytes depend on (clip, clip time, space/encoding, joint selection)
// and on two per-subscriber fields, subscription_id and sequence (and a Compact delta's on the
// integers of its base and on a third, compact_base). encode_pose_frame() writes those
// two fields always (even when 0, where FlatBuffers would normally leave a default out), so they
// sit at fixed offsets inside that one encoding. locate_frame_header() finds the offsets once;
// patch_frame_header() then overwrites the two scalars in a copy of the bytes, which is a valid
// frame for another subscriber, without re-encoding or re-verifying anything:
//
//   flatbuffers::FlatBufferBuilder b(4096);
//   encode_pose_frame(b, {first_id, first_seq, tick, time_ns, clip_time_s}, pose, {}, floats);
//   const auto shared = b.GetBufferSpan();                  // encoded once
//   const FrameHeaderOffsets at = *locate_frame_header(shared);
//   for (Subscriber& s : subscribers) {                     // per subscriber: a copy and 12 bytes
//     std::vector<std::uint8_t> mine(shared.begin(), shared.end());
//     patch_frame_header(mine, at, s.id, s.sequence++);
//   }
//
// A 1.0–1.2 client cannot tell a patched frame from one encoded for it: the fields hold the same
// values, FlatBuffers readers do not care whether a scalar equal to its default is stored, and
// everything else in the frame is the same for every subscriber of that (clip, time, encoding,
// joints) by construction.
#pragma once

#include <flatbuffers/flatbuffers.h>

#include <cstddef>
#include <cstdint>
#include <glm/glm.hpp>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "inbetween/math.h"
#include "inbetween/protocol/inbetween_generated.h"

namespace inbetween::protocol {

struct CompactScheme;  // compact_codec.h

// (1.5) An event a frame reports (FrameEvent). name must outlive the encoding.
struct FrameEventView {
  std::string_view name;
  double time_s = 0.0;
  std::uint16_t layer = 0;
};

// (1.5) What one subscription's frame carries beyond its pose: its root motion (null: none) and
// the events its interval crossed. Not owned.
struct FrameExtras {
  const RootMotion* root_motion = nullptr;
  std::span<const FrameEventView> events;
};

// The scalar fields of a PoseFrame (see schema/inbetween.fbs for their meaning).
struct FrameHeader {
  std::uint32_t subscription_id = 0;
  std::uint64_t sequence = 0;
  std::uint64_t tick = 0;
  // The server's monotonic clock at the tick's instant, nanoseconds.
  std::int64_t time_ns = 0;
  // The sampled time on the clip's own time line (after loop mapping), seconds.
  double clip_time_s = 0.0;
  // (1.5) Root motion and events; null for a frame with neither.
  const FrameExtras* extras = nullptr;
};

// How the per-subscriber fields are stored.
enum class HeaderFields {
  // subscription_id and sequence are stored even when 0, so patch_frame_header() can always
  // rewrite them. The default: the frame can be shared.
  kPatchable,
  // FlatBuffers' usual rule, a field equal to its default (0) is left out: the bytes the 1.2
  // server wrote, the same as kPatchable whenever both fields are non-zero.
  kOmitDefaults,
};

// Builds a float32 PoseFrame in Space Local, in an envelope with request id 0, finished as a
// size-prefixed buffer: builder.GetBufferSpan() is then the message to write. builder must be
// empty (new or Clear()ed); it allocates through its own allocator and nothing else does.
// joints selects the transforms to send: frame entry k is pose[joints[k]] (every index must be
// < pose.size()); empty sends every entry of pose in order. floats may be empty (no floats field).
void encode_pose_frame(flatbuffers::FlatBufferBuilder& builder, const FrameHeader& header,
                       std::span<const inbetween::Transform> pose,
                       std::span<const std::uint32_t> joints, std::span<const float> floats,
                       HeaderFields fields = HeaderFields::kPatchable);

// The same from transforms already in wire layout (a sampler that writes the wire structs
// directly); frame entry k is pose[joints[k]], or pose[k] when joints is empty.
void encode_pose_frame(flatbuffers::FlatBufferBuilder& builder, const FrameHeader& header,
                       std::span<const protocol::Transform> pose,
                       std::span<const std::uint32_t> joints, std::span<const float> floats,
                       HeaderFields fields = HeaderFields::kPatchable);

// The same frame in two steps, for a sampler that writes the transforms straight into the
// message: begin_pose_frame() places the vector of joint_count transforms (the first thing a
// float32 frame's encoding writes) and returns where it is, as runtime transforms (the layout is
// the wire's: wire.h checks it); the caller fills every one, then end_pose_frame() writes the
// rest. The bytes are encode_pose_frame()'s for the same pose, with every joint sent. The builder
// must not grow in between (give it room for the whole frame): growing moves the transforms.
struct PoseFrameInPlace {
  flatbuffers::Offset<flatbuffers::Vector<const Transform*>> local;
  std::span<inbetween::Transform> transforms;
};
PoseFrameInPlace begin_pose_frame(flatbuffers::FlatBufferBuilder& builder,
                                  std::size_t joint_count);
void end_pose_frame(flatbuffers::FlatBufferBuilder& builder, const FrameHeader& header,
                    const PoseFrameInPlace& frame, std::span<const float> floats,
                    HeaderFields fields = HeaderFields::kPatchable);

// Space Model: frame entry k is the affine part of model[joints[k]] (or model[k] when joints is
// empty); each matrix's bottom row is dropped (it must be 0, 0, 0, 1).
void encode_pose_frame(flatbuffers::FlatBufferBuilder& builder, const FrameHeader& header,
                       std::span<const glm::mat4> model, std::span<const std::uint32_t> joints,
                       std::span<const float> floats,
                       HeaderFields fields = HeaderFields::kPatchable);

// Adds header's fields to a PoseFrame under construction, the 8-byte ones (clip time, time,
// tick, sequence) or the subscription id, as fields asks: the part of a frame every encoding's
// encoder shares. Called by encode_pose_frame() and encode_compact_pose_frame().
void add_frame_scalars(flatbuffers::FlatBufferBuilder& builder, PoseFrameBuilder& frame,
                       const FrameHeader& header, HeaderFields fields);
// The extras' vectors (built before the PoseFrame table starts), then the fields themselves.
flatbuffers::Offset<flatbuffers::Vector<flatbuffers::Offset<FrameEvent>>> write_frame_events(
    flatbuffers::FlatBufferBuilder& builder, const FrameHeader& header);
void add_frame_extras(PoseFrameBuilder& frame, const FrameHeader& header,
                      flatbuffers::Offset<flatbuffers::Vector<flatbuffers::Offset<FrameEvent>>> events);
void add_frame_subscription_id(flatbuffers::FlatBufferBuilder& builder, PoseFrameBuilder& frame,
                               const FrameHeader& header, HeaderFields fields);

// Where a frame's per-subscriber scalars are: byte offsets from the start of the size-prefixed
// message (the first byte of its size prefix).
struct FrameHeaderOffsets {
  std::uint32_t subscription_id = 0;
  std::uint32_t sequence = 0;
  // (1.3) A Compact delta frame's compact_base; 0 when the frame has none (a key frame or
  // Float32). encode_compact_pose_frame() stores it whenever the frame is a delta, even when the
  // base is frame 0, so every delta of one encoding can be patched to another base.
  std::uint32_t compact_base = 0;
};

// The offsets of subscription_id, sequence and (when present) compact_base in a size-prefixed
// PoseFrame message, or nullopt when frame is not a PoseFrame envelope or lacks id or sequence
// (one encoded with HeaderFields::kOmitDefaults and a 0 in it). frame must be a message this
// process encoded or one that passed verify_envelope(): it is read without bounds checks beyond
// the fields' own.
std::optional<FrameHeaderOffsets> locate_frame_header(std::span<const std::uint8_t> frame);

// Overwrites subscription_id and sequence of a frame at offsets from locate_frame_header() on the
// same encoding (or a byte copy of it). Two unaligned little-endian stores; no allocation.
void patch_frame_header(std::span<std::uint8_t> frame, const FrameHeaderOffsets& offsets,
                        std::uint32_t subscription_id, std::uint64_t sequence);

// The same for a Compact delta frame (offsets.compact_base != 0), whose compact_base becomes
// compact_base too: one delta encoding serves every subscriber whose base holds the same
// integers, whatever its sequence.
void patch_frame_header(std::span<std::uint8_t> frame, const FrameHeaderOffsets& offsets,
                        std::uint32_t subscription_id, std::uint64_t sequence,
                        std::uint64_t compact_base);

// Locates and patches in one call; false (frame unchanged) when locate_frame_header() fails.
[[nodiscard]] bool patch_frame_header(std::span<std::uint8_t> frame, std::uint32_t subscription_id,
                                      std::uint64_t sequence);

// Everything a Subscribed message carries (see schema/inbetween.fbs), as plain views the caller
// keeps alive during encode_subscribed().
struct SubscribedContent {
  std::uint32_t subscription_id = 0;
  SubscribedReason reason = SubscribedReason::Subscribed;
  std::string_view clip;
  // The clip's time line: [start_time_s, start_time_s + duration_s], seconds.
  float duration_s = 0.0f;
  float start_time_s = 0.0f;
  LoopMode loop_mode = LoopMode::Loop;
  Space space = Space::Local;
  // The full skeleton in skeleton order: names, parents (-1 for a root), rest pose.
  std::span<const std::string> joint_names;
  std::span<const std::int32_t> parents;
  std::span<const inbetween::Transform> rest_pose;
  // The skeleton index of each joint a frame carries, in frame order.
  std::span<const std::uint32_t> joints;
  std::span<const std::string> float_names;
  // The send rate in effect, frames per second.
  double send_hz = 0.0;
  // Clip seconds per server second.
  float rate = 1.0f;
  bool paused = false;
  // The first tick this (re)subscription's frames are evaluated at.
  std::uint64_t tick = 0;
  // (1.3) The frames' encoding. Compact needs compact, the quantisation its frames use (one range
  // per entry of joints), kept alive by the caller. Float32 adds neither field, so its bytes stay
  // the 1.2 server's.
  Encoding encoding = Encoding::Float32;
  const CompactScheme* compact = nullptr;
  // (1.4) A composition subscription's layers, built in the same builder before
  // encode_subscribed(); null (the default) leaves the field out.
  flatbuffers::Offset<Composition> composition;
  // (1.5) A root-motion subscription's motion root (skeleton index); -1: none.
  std::int32_t root_motion_joint = -1;
  // (1.5, NATS) A cluster's character: its name; empty leaves the field out.
  std::string_view character;
};

// Builds a Subscribed message in an envelope with request_id, finished size-prefixed, into an
// empty builder (or one holding only content.composition): for Float32 without a composition,
// the bytes the 1.2 server wrote for the same content.
void encode_subscribed(flatbuffers::FlatBufferBuilder& builder, std::uint32_t request_id,
                       const SubscribedContent& content);

}  // namespace inbetween::protocol
