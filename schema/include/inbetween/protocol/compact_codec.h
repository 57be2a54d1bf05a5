// The Compact encoding of pose frames (protocol 1.3): pure encoder and decoder functions, no
// server or client state. schema/README.md ("Encodings") specifies the bit stream for writers of
// other clients; this header is the C++ implementation every C++ peer shares.
//
// A frame joint is quantised into a QuantizedJoint:
// - rotation: smallest-three. The index of the largest |component| (2 bits) and the other three
//   components, each in [-1/√2, 1/√2], as rotation_bits-bit unsigned integers; the quaternion is
//   negated first if that largest component is negative (q and -q are the same rotation), so the
//   decoder rebuilds it as +sqrt(1 - a² - b² - c²).
// - translation and scale: per frame joint and axis, (v - min) / extent as a translation_bits- or
//   scale_bits-bit unsigned integer, over the ranges CompactScheme carries (sent in
//   Subscribed.compact). A value outside its range is clamped to it (its error is then its distance
//   to the range, plus the bound below). An axis whose extent is 0 is not sent at all.
// - a joint whose rotation never changes in the clip (CompactRangeBuilder saw one value only) is
//   marked fixed: its rotation is sent once, in the layout, and costs no bits in frames.
// A key frame carries every joint's integers; a delta frame carries, per joint, "unchanged" or the
// differences to the integers of an earlier frame the client acknowledged (PoseFrame.compact_base),
// so the client rebuilds exactly the integers a key frame would have carried.
//
// Error bounds, with M = 2^bits - 1 (the functions below compute them):
// - rotation: the angle between source and decoded quaternion is at most 4·asin(√3·δ) with
//   δ = 1 / (√2·M), about 2√6 / M radians: 0.0343° at the default 13 bits (0.0686° at 12, which is
//   why it is 13 and not 12).
// - translation (and scale): at most extent / (2·M) per axis, |extent| / (2·M) as a distance: for
//   a ±5 m range on every axis (extent 10 m) and the default 17 bits, 0.038 mm per axis and
//   0.066 mm in all. Decoding rounds the result to float32 once more: half an ulp of the value
//   (0.24 µm at 5 m).
//
// Usage on the server (per subscription: a scheme; per frame: quantise, encode):
//
//   CompactRangeBuilder ranges(frame_joints);            // once, when the clip is loaded
//   for (const auto& pose : sampled_poses) ranges.add(pose, joints);
//   const CompactScheme scheme = ranges.build();         // → SubscribedContent::compact
//   quantize_pose(scheme, pose, joints, quantized);      // each frame, into a caller-owned span
//   encode_compact_pose_frame(b, header, scheme, quantized, floats);             // a key frame
//   encode_compact_pose_frame(b, header, scheme, quantized, floats, {acked_seq, acked_quantized});
//
// and on a client: read_compact_scheme(subscribed) once, then per frame decode_compact_joints()
// into QuantizedJoints (keeping the ones it acknowledges as bases) and dequantize_pose().
#pragma once

#include <flatbuffers/flatbuffers.h>

#include <cstddef>
#include <cstdint>
#include <deque>
#include <glm/glm.hpp>
#include <span>
#include <vector>

#include "inbetween/math.h"
#include "inbetween/protocol/inbetween_generated.h"
#include "inbetween/protocol/pose_codec.h"
#include "inbetween/result.h"

namespace inbetween::protocol {

// The bit counts a 1.3 server uses (CompactLayout carries them, so a decoder reads any valid one).
inline constexpr int kCompactRotationBits = 13;
inline constexpr int kCompactTranslationBits = 17;
inline constexpr int kCompactScaleBits = 16;
// A key frame at least once a second at 60 Hz, for clients that joined late or lost their base.
inline constexpr std::uint32_t kCompactKeyInterval = 60;
// A client keeps at least its latest kCompactBaseWindow decoded frames as possible delta bases;
// a server bases a delta only on an acknowledged frame less than this many sequences back.
inline constexpr std::uint64_t kCompactBaseWindow = 32;

// Valid bit counts: a decoder refuses a CompactLayout outside them.
inline constexpr int kMinRotationBits = 2;
inline constexpr int kMaxRotationBits = 15;
inline constexpr int kMinAxisBits = 1;
inline constexpr int kMaxAxisBits = 24;

// The range of one joint's translation or scale: each axis from min to min + extent (extent ≥ 0).
struct AxisRange {
  glm::vec3 min{0.0f};
  glm::vec3 extent{0.0f};
};

// What a Compact subscription's frames are quantised against (Subscribed.compact).
struct CompactScheme {
  int rotation_bits = kCompactRotationBits;
  int translation_bits = kCompactTranslationBits;
  int scale_bits = kCompactScaleBits;
  std::uint32_t key_interval = kCompactKeyInterval;
  // One per frame joint (Subscribed.joints order); both the same length.
  std::vector<AxisRange> translation;
  std::vector<AxisRange> scale;
  // Empty (no rotation is fixed), or one per frame joint: rotation_fixed[k] != 0 means frame joint
  // k's rotation is always rotation_value[k] and is not sent in frames.
  std::vector<std::uint8_t> rotation_fixed;
  std::vector<glm::quat> rotation_value;

  std::size_t joint_count() const { return translation.size(); }
  bool is_fixed(std::size_t k) const { return !rotation_fixed.empty() && rotation_fixed[k] != 0; }
};

// Widens every non-zero extent of scheme's translation and scale ranges by relative × extent +
// absolute on each side (values a clip produces between the poses its ranges were built from stay
// inside, rather than clamping); zero extents stay zero (a constant axis costs nothing), and the
// fixed rotations are kept. relative, absolute ≥ 0.
void widen_ranges(CompactScheme& scheme, float relative, float absolute);

// The scheme of a subscription that carries only some joints: frame joint k is scheme's joint
// joints[k] (every index < scheme.joint_count()). Use it, not a copy of some of the vectors, so
// that every per-joint vector is selected.
CompactScheme select_frame_joints(const CompactScheme& scheme,
                                  std::span<const std::uint32_t> joints);

// One joint as the bit stream carries it: what a delta refers to.
struct QuantizedJoint {
  std::uint32_t translation[3] = {0, 0, 0};
  std::uint32_t scale[3] = {0, 0, 0};
  std::uint16_t rotation[3] = {0, 0, 0};
  // 0..3: which of x, y, z, w was dropped.
  std::uint8_t largest = 0;

  bool operator==(const QuantizedJoint&) const = default;
};

// The worst-case angle, in radians, between a unit quaternion and its decoding at rotation_bits.
double rotation_error_bound_rad(int rotation_bits);
// The worst-case distance between a value inside range and its decoding at bits (float32
// rounding of the result excluded).
double axis_error_bound(const AxisRange& range, int bits);

// Accumulates the range of every frame joint's translation and scale over poses of a clip (say,
// its samples at the tick rate over its duration, or at its key times for linear keys).
class CompactRangeBuilder {
 public:
  explicit CompactRangeBuilder(std::size_t frame_joints);
  // Frame joint k is pose[joints[k]] (pose[k] when joints is empty); every index < pose.size().
  void add(std::span<const inbetween::Transform> pose, std::span<const std::uint32_t> joints = {});
  // The ranges seen (all zero where nothing was added), with the default bit counts; a joint whose
  // every added rotation had the same components, bit for bit, is fixed to that rotation.
  CompactScheme build() const;

 private:
  std::vector<glm::vec3> translation_min_, translation_max_, scale_min_, scale_max_;
  std::vector<glm::quat> first_rotation_;
  std::vector<std::uint8_t> rotation_constant_;
  bool empty_ = true;
};

// Quantises frame joint k = pose[joints[k]] (pose[k] when joints is empty) into out[k].
// out.size() must equal scheme.joint_count(). No allocation.
void quantize_pose(const CompactScheme& scheme, std::span<const inbetween::Transform> pose,
                   std::span<const std::uint32_t> joints, std::span<QuantizedJoint> out);

// The transforms quantized stands for, into out (the same size). Computed in double precision and
// rounded to float32 once, so that any decoder following schema/README.md gets the same floats.
void dequantize_pose(const CompactScheme& scheme, std::span<const QuantizedJoint> quantized,
                     std::span<inbetween::Transform> out);

// The frame a delta refers to: its sequence and its quantised joints.
struct CompactBase {
  std::uint64_t sequence = 0;
  std::span<const QuantizedJoint> pose;
};

// The size of the bit stream (PoseFrame.compact) in bytes: a key frame when base is empty.
std::size_t compact_stream_bytes(const CompactScheme& scheme, std::span<const QuantizedJoint> pose,
                                 std::span<const QuantizedJoint> base = {});

// Builds a Compact PoseFrame (envelope, request id 0, size-prefixed) into an empty builder: a key
// frame when base.pose is empty, else a delta against base (base.pose.size() == pose.size()).
// header is stored as encode_pose_frame() stores it, so patch_frame_header() works on the result.
// floats go out as float32, as in Float32 frames. The builder's allocator is the only allocation.
void encode_compact_pose_frame(flatbuffers::FlatBufferBuilder& builder, const FrameHeader& header,
                               const CompactScheme& scheme, std::span<const QuantizedJoint> pose,
                               std::span<const float> floats, const CompactBase& base = {},
                               HeaderFields fields = HeaderFields::kPatchable);

// The CompactLayout table for Subscribed (encode_subscribed() calls it).
flatbuffers::Offset<CompactLayout> write_compact_layout(flatbuffers::FlatBufferBuilder& builder,
                                                        const CompactScheme& scheme);

// Reads and validates Subscribed.compact for a subscription whose frames carry frame_joints
// joints: bit counts in range, every range vector present with frame_joints entries, every min
// and extent finite, every extent ≥ 0; rotation_fixed and rotation_value both absent, or both
// with frame_joints entries and every fixed value finite.
Result<CompactScheme> read_compact_scheme(const CompactLayout* layout, std::size_t frame_joints);

// Decodes a bit stream (PoseFrame.compact) into out (scheme.joint_count() entries): a key frame
// when base is empty, else a delta against base (the frame PoseFrame.compact_base names, the same
// size as out). Every read is checked: a stream shorter or longer than its content, non-zero
// padding bits, a bad width, or a delta leading outside the integer range is an error naming it,
// and never reads outside bits or base. out is unspecified after an error.
Status decode_compact_joints(const CompactScheme& scheme, std::span<const std::uint8_t> bits,
                             std::span<const QuantizedJoint> base, std::span<QuantizedJoint> out);

// What a receiver keeps to decode one subscription's deltas: its latest kCompactBaseWindow
// decoded frames (their integers). The C++ client and `client replay` each hold one per
// subscription and clear() it when a new Subscribed replaces the layout. Not thread-safe.
class CompactHistory {
 public:
  // Decodes a Compact PoseFrame (its compact bits, against the kept frame compact_base names)
  // into out (scheme.joint_count() transforms) and keeps it as a possible base. An error naming
  // the frame when it has no compact bits, names a base this history does not keep, or does not
  // decode; out is then unspecified and nothing is kept.
  Status decode(const CompactScheme& scheme, const PoseFrame& frame,
                std::span<inbetween::Transform> out);
  void clear() { kept_.clear(); }

 private:
  struct Kept {
    std::uint64_t sequence = 0;
    std::vector<QuantizedJoint> joints;
  };
  std::deque<Kept> kept_;  // oldest first
};

}  // namespace inbetween::protocol
