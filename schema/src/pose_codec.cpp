#include "inbetween/protocol/pose_codec.h"

#include <algorithm>
#include <cassert>
#include <cstring>
#include <vector>

#include "inbetween/protocol/compact_codec.h"
#include "inbetween/protocol/wire.h"

namespace inbetween::protocol {
namespace {

// The PoseFrame table around already-built vectors, with the fields added in the order the
// generated CreatePoseFrame() adds them (largest first), so that the bytes match it.
flatbuffers::Offset<PoseFrame> finish_pose_frame(
    flatbuffers::FlatBufferBuilder& b, const FrameHeader& h,
    flatbuffers::Offset<flatbuffers::Vector<const Transform*>> local,
    flatbuffers::Offset<flatbuffers::Vector<const Affine*>> model,
    flatbuffers::Offset<flatbuffers::Vector<float>> floats, HeaderFields fields) {
  const auto events = write_frame_events(b, h);
  PoseFrameBuilder frame(b);
  add_frame_scalars(b, frame, h, fields);
  add_frame_extras(frame, h, events);
  frame.add_floats(floats);
  frame.add_model(model);
  frame.add_local(local);
  add_frame_subscription_id(b, frame, h, fields);
  return frame.Finish();
}

}  // namespace

void add_frame_scalars(flatbuffers::FlatBufferBuilder& b, PoseFrameBuilder& frame,
                       const FrameHeader& h, HeaderFields fields) {
  frame.add_clip_time(h.clip_time_s);
  frame.add_time_ns(h.time_ns);
  frame.add_tick(h.tick);
  if (fields == HeaderFields::kPatchable) {
    // The two-argument AddElement stores the value even when it equals the default.
    b.AddElement<std::uint64_t>(PoseFrame::VT_SEQUENCE, h.sequence);
  } else {
    frame.add_sequence(h.sequence);
  }
}

flatbuffers::Offset<flatbuffers::Vector<flatbuffers::Offset<FrameEvent>>> write_frame_events(
    flatbuffers::FlatBufferBuilder& b, const FrameHeader& h) {
  if (h.extras == nullptr || h.extras->events.empty()) return {};
  // At most a few per frame (events_crossed caps them): a small array on the stack.
  constexpr std::size_t kMaxEvents = 256;
  flatbuffers::Offset<FrameEvent> events[kMaxEvents];
  const std::size_t n = std::min(h.extras->events.size(), kMaxEvents);
  for (std::size_t k = 0; k < n; ++k) {
    const FrameEventView& e = h.extras->events[k];
    const auto name = b.CreateString(e.name.data(), e.name.size());
    events[k] = CreateFrameEvent(b, name, e.time_s, e.layer);
  }
  return b.CreateVector(events, n);
}

void add_frame_extras(PoseFrameBuilder& frame, const FrameHeader& h,
                      flatbuffers::Offset<flatbuffers::Vector<flatbuffers::Offset<FrameEvent>>> events) {
  if (h.extras == nullptr) return;
  if (h.extras->root_motion != nullptr) frame.add_root_motion(h.extras->root_motion);
  if (!events.IsNull()) frame.add_events(events);
}

void add_frame_subscription_id(flatbuffers::FlatBufferBuilder& b, PoseFrameBuilder& frame,
                               const FrameHeader& h, HeaderFields fields) {
  if (fields == HeaderFields::kPatchable) {
    b.AddElement<std::uint32_t>(PoseFrame::VT_SUBSCRIPTION_ID, h.subscription_id);
  } else {
    frame.add_subscription_id(h.subscription_id);
  }
}

namespace {

flatbuffers::Offset<flatbuffers::Vector<float>> float_vector(flatbuffers::FlatBufferBuilder& b,
                                                             std::span<const float> floats) {
  if (floats.empty()) return {};
  return b.CreateVector(floats.data(), floats.size());
}

// Fills a vector of n wire structs in place: out[k] = convert(source[joints[k]]), or
// convert(source[k]) when joints is empty.
template <class Wire, class Source, class Convert>
flatbuffers::Offset<flatbuffers::Vector<const Wire*>> joint_vector(
    flatbuffers::FlatBufferBuilder& b, std::span<const Source> source,
    std::span<const std::uint32_t> joints, Convert convert) {
  const std::size_t n = joints.empty() ? source.size() : joints.size();
  Wire* out = nullptr;
  const auto vector = b.CreateUninitializedVectorOfStructs(n, &out);
  if (joints.empty()) {
    for (std::size_t k = 0; k < n; ++k) out[k] = convert(source[k]);
  } else {
    for (std::size_t k = 0; k < n; ++k) {
      assert(joints[k] < source.size());
      out[k] = convert(source[joints[k]]);
    }
  }
  return vector;
}

}  // namespace

void encode_pose_frame(flatbuffers::FlatBufferBuilder& builder, const FrameHeader& header,
                       std::span<const inbetween::Transform> pose,
                       std::span<const std::uint32_t> joints, std::span<const float> floats,
                       HeaderFields fields) {
  const auto local = joint_vector<Transform>(
      builder, pose, joints, [](const inbetween::Transform& t) { return to_wire(t); });
  const auto floats_offset = float_vector(builder, floats);
  finish_envelope(builder, 0, finish_pose_frame(builder, header, local, {}, floats_offset, fields));
}

void encode_pose_frame(flatbuffers::FlatBufferBuilder& builder, const FrameHeader& header,
                       std::span<const protocol::Transform> pose,
                       std::span<const std::uint32_t> joints, std::span<const float> floats,
                       HeaderFields fields) {
  const auto local =
      joint_vector<Transform>(builder, pose, joints, [](const Transform& t) { return t; });
  const auto floats_offset = float_vector(builder, floats);
  finish_envelope(builder, 0, finish_pose_frame(builder, header, local, {}, floats_offset, fields));
}

PoseFrameInPlace begin_pose_frame(flatbuffers::FlatBufferBuilder& builder,
                                  std::size_t joint_count) {
  Transform* out = nullptr;
  const auto local = builder.CreateUninitializedVectorOfStructs(joint_count, &out);
  // The builder's bytes become runtime transforms: an implicit-lifetime type of the wire layout.
  return {local, {reinterpret_cast<inbetween::Transform*>(out), joint_count}};
}

void end_pose_frame(flatbuffers::FlatBufferBuilder& builder, const FrameHeader& header,
                    const PoseFrameInPlace& frame, std::span<const float> floats,
                    HeaderFields fields) {
  const auto floats_offset = float_vector(builder, floats);
  finish_envelope(builder, 0,
                  finish_pose_frame(builder, header, frame.local, {}, floats_offset, fields));
}

void encode_pose_frame(flatbuffers::FlatBufferBuilder& builder, const FrameHeader& header,
                       std::span<const glm::mat4> model, std::span<const std::uint32_t> joints,
                       std::span<const float> floats, HeaderFields fields) {
  const auto matrices =
      joint_vector<Affine>(builder, model, joints, [](const glm::mat4& m) { return to_wire(m); });
  const auto floats_offset = float_vector(builder, floats);
  finish_envelope(builder, 0,
                  finish_pose_frame(builder, header, {}, matrices, floats_offset, fields));
}

std::optional<FrameHeaderOffsets> locate_frame_header(std::span<const std::uint8_t> frame) {
  if (frame.size() < kSizePrefixBytes + kMinMessageBytes) return std::nullopt;
  const Envelope* envelope = GetSizePrefixedEnvelope(frame.data());
  const PoseFrame* pose_frame = envelope->message_as_PoseFrame();
  if (pose_frame == nullptr) return std::nullopt;
  // A generated table is a flatbuffers::Table (privately derived, no members of its own): ask the
  // table itself where each field is stored; nullptr means the field was left out.
  const auto* table = reinterpret_cast<const flatbuffers::Table*>(pose_frame);
  const std::uint8_t* id = table->GetAddressOf(PoseFrame::VT_SUBSCRIPTION_ID);
  const std::uint8_t* sequence = table->GetAddressOf(PoseFrame::VT_SEQUENCE);
  if (id == nullptr || sequence == nullptr) return std::nullopt;
  const auto offset_of = [&frame](const std::uint8_t* p) {
    return std::uint32_t(p - frame.data());
  };
  const std::uint8_t* base = table->GetAddressOf(PoseFrame::VT_COMPACT_BASE);
  const FrameHeaderOffsets offsets{offset_of(id), offset_of(sequence),
                                   base == nullptr ? 0u : offset_of(base)};
  if (offsets.subscription_id + sizeof(std::uint32_t) > frame.size() ||
      offsets.sequence + sizeof(std::uint64_t) > frame.size() ||
      offsets.compact_base + sizeof(std::uint64_t) > frame.size()) {
    return std::nullopt;
  }
  return offsets;
}

void patch_frame_header(std::span<std::uint8_t> frame, const FrameHeaderOffsets& offsets,
                        std::uint32_t subscription_id, std::uint64_t sequence) {
  assert(offsets.subscription_id + sizeof subscription_id <= frame.size());
  assert(offsets.sequence + sizeof sequence <= frame.size());
  flatbuffers::WriteScalar(frame.data() + offsets.subscription_id, subscription_id);
  flatbuffers::WriteScalar(frame.data() + offsets.sequence, sequence);
}

void patch_frame_header(std::span<std::uint8_t> frame, const FrameHeaderOffsets& offsets,
                        std::uint32_t subscription_id, std::uint64_t sequence,
                        std::uint64_t compact_base) {
  patch_frame_header(frame, offsets, subscription_id, sequence);
  assert(offsets.compact_base != 0 && offsets.compact_base + sizeof compact_base <= frame.size());
  flatbuffers::WriteScalar(frame.data() + offsets.compact_base, compact_base);
}

bool patch_frame_header(std::span<std::uint8_t> frame, std::uint32_t subscription_id,
                        std::uint64_t sequence) {
  const auto offsets = locate_frame_header(frame);
  if (!offsets) return false;
  patch_frame_header(frame, *offsets, subscription_id, sequence);
  return true;
}

void encode_subscribed(flatbuffers::FlatBufferBuilder& b, std::uint32_t request_id,
                       const SubscribedContent& c) {
  // Built in the order the 1.2 server built it, so the bytes are the same.
  std::vector<Transform> rest;
  rest.reserve(c.rest_pose.size());
  for (const inbetween::Transform& t : c.rest_pose) rest.push_back(to_wire(t));
  const auto names = b.CreateVectorOfStrings(c.joint_names.begin(), c.joint_names.end());
  const auto parents = b.CreateVector(c.parents.data(), c.parents.size());
  const auto rest_pose = b.CreateVectorOfStructs(rest.data(), rest.size());
  const auto joints = b.CreateVector(c.joints.data(), c.joints.size());
  const auto float_names = b.CreateVectorOfStrings(c.float_names.begin(), c.float_names.end());
  const auto clip_name = b.CreateString(c.clip.data(), c.clip.size());
  const auto character = c.character.empty()
                             ? flatbuffers::Offset<flatbuffers::String>()
                             : b.CreateString(c.character.data(), c.character.size());
  flatbuffers::Offset<CompactLayout> compact;
  if (c.encoding == Encoding::Compact) {
    assert(c.compact != nullptr && c.compact->joint_count() == c.joints.size());
    compact = write_compact_layout(b, *c.compact);
  }
  SubscribedBuilder s(b);
  s.add_subscription_id(c.subscription_id);
  s.add_reason(c.reason);
  s.add_clip(clip_name);
  s.add_duration(c.duration_s);
  s.add_start_time(c.start_time_s);
  s.add_loop_mode(c.loop_mode);
  s.add_space(c.space);
  s.add_joint_names(names);
  s.add_parents(parents);
  s.add_rest_pose(rest_pose);
  s.add_joints(joints);
  s.add_float_names(float_names);
  s.add_send_hz(c.send_hz);
  s.add_rate(c.rate);
  s.add_paused(c.paused);
  s.add_tick(c.tick);
  s.add_encoding(c.encoding);
  s.add_compact(compact);
  s.add_composition(c.composition);
  s.add_root_motion_joint(c.root_motion_joint);
  s.add_character(character);
  finish_envelope(b, request_id, s.Finish());
}

}  // namespace inbetween::protocol
