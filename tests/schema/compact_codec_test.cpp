#include "inbetween/protocol/compact_codec.h"

#include <gtest/gtest.h>

#include <cmath>
#include <glm/gtc/quaternion.hpp>
#include <iostream>
#include <random>
#include <vector>

#include "inbetween/demo_rig.h"
#include "inbetween/protocol/wire.h"
#include "inbetween/reference_evaluator.h"

namespace inbetween::protocol {
namespace {

using Bytes = std::vector<std::uint8_t>;

constexpr double kDegree = 3.14159265358979323846 / 180.0;

// The defining property: the rotation angle between two unit quaternions (q and -q are the same
// rotation), in double precision.
double angle_between(const glm::quat& a, const glm::quat& b) {
  const glm::dquat da(a), db(b);
  const double dot = std::fabs(glm::dot(glm::normalize(da), glm::normalize(db)));
  return 2.0 * std::acos(std::min(1.0, dot));
}

CompactScheme scheme_for(std::size_t joints, AxisRange translation, AxisRange scale = {}) {
  CompactScheme s;
  s.translation.assign(joints, translation);
  s.scale.assign(joints, scale);
  return s;
}

const AxisRange kCharacterRange{glm::vec3(-5.0f), glm::vec3(10.0f)};

// Random unit quaternions and the edge cases of smallest-three: two components tied at ±1/√2,
// all four at ±1/2, near-identity, negative w, axis-aligned, exactly zero components.
std::vector<glm::quat> test_rotations() {
  std::vector<glm::quat> out;
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> tiny(-1e-3, 1e-3);
  const auto add = [&out](double x, double y, double z, double w) {
    const glm::dquat q = glm::normalize(glm::dquat(w, x, y, z));
    out.emplace_back(float(q.w), float(q.x), float(q.y), float(q.z));
  };
  for (int i = 0; i < 100000; ++i) add(n(rng), n(rng), n(rng), n(rng));
  const double h = 1.0 / std::sqrt(2.0);
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) {
      if (i == j) continue;
      for (const double si : {1.0, -1.0}) {
        for (const double sj : {1.0, -1.0}) {
          for (int k = 0; k < 200; ++k) {
            double c[4] = {tiny(rng), tiny(rng), tiny(rng), tiny(rng)};
            c[i] = si * h + tiny(rng);
            c[j] = sj * h + tiny(rng);
            add(c[0], c[1], c[2], c[3]);
          }
        }
      }
    }
  }
  for (int k = 0; k < 5000; ++k) {
    double c[4];
    for (double& v : c) v = (rng() & 1 ? 0.5 : -0.5) + tiny(rng);
    add(c[0], c[1], c[2], c[3]);
  }
  for (int k = 0; k < 2000; ++k) add(tiny(rng), tiny(rng), tiny(rng), 1.0);   // near identity
  for (int k = 0; k < 2000; ++k) add(tiny(rng), tiny(rng), tiny(rng), -1.0);  // negative w
  for (int k = 0; k < 2000; ++k) add(n(rng), n(rng), n(rng), -std::fabs(n(rng)) - 2.0);
  for (int axis = 0; axis < 4; ++axis) {
    for (const double s : {1.0, -1.0}) {
      double c[4] = {0, 0, 0, 0};
      c[axis] = s;
      add(c[0], c[1], c[2], c[3]);
    }
  }
  return out;
}

TEST(CompactRotation, ErrorStaysWithinTheBoundAndTheBoundWithin0_05Degrees) {
  const double bound = rotation_error_bound_rad(kCompactRotationBits);
  EXPECT_LE(bound, 0.05 * kDegree);
  // 12 bits would not do: the bound (and, below, a measured case) exceeds 0.05°.
  EXPECT_GT(rotation_error_bound_rad(12), 0.05 * kDegree);
  const std::vector<glm::quat> rotations = test_rotations();
  const CompactScheme scheme = scheme_for(rotations.size(), kCharacterRange);
  std::vector<inbetween::Transform> pose(rotations.size());
  for (std::size_t k = 0; k < pose.size(); ++k) pose[k].rotation = rotations[k];
  std::vector<QuantizedJoint> q(pose.size());
  quantize_pose(scheme, pose, {}, q);
  std::vector<inbetween::Transform> back(pose.size());
  dequantize_pose(scheme, q, back);
  double worst = 0.0;
  for (std::size_t k = 0; k < pose.size(); ++k) {
    const double angle = angle_between(pose[k].rotation, back[k].rotation);
    worst = std::max(worst, angle);
    // The float32 rounding of source and result adds at most a few 1e-7 radians.
    ASSERT_LE(angle, bound + 1e-6) << "rotation " << k;
    ASSERT_NEAR(glm::length(glm::dquat(back[k].rotation)), 1.0, 1e-6);
    // The dropped component is rebuilt as the positive one.
    const glm::quat& r = back[k].rotation;
    const float rebuilt[4] = {r.x, r.y, r.z, r.w};
    ASSERT_GE(rebuilt[q[k].largest], 0.0f);
  }
  std::cout << "worst rotation error over " << pose.size() << " rotations: " << worst / kDegree
            << " degrees (bound " << bound / kDegree << ")\n";
  // The bound is nearly reached: it is not loose by a factor that would hide a wrong formula.
  EXPECT_GT(worst, 0.8 * bound);

  CompactScheme twelve = scheme;
  twelve.rotation_bits = 12;
  quantize_pose(twelve, pose, {}, q);
  dequantize_pose(twelve, q, back);
  double worst12 = 0.0;
  for (std::size_t k = 0; k < pose.size(); ++k) {
    worst12 = std::max(worst12, angle_between(pose[k].rotation, back[k].rotation));
  }
  EXPECT_GT(worst12, 0.05 * kDegree);
  EXPECT_LE(worst12, rotation_error_bound_rad(12) + 1e-6);
}

TEST(CompactTranslation, ErrorStaysWithinTheBoundForAPlusMinus5MetreRange) {
  const double bound = axis_error_bound(kCharacterRange, kCompactTranslationBits);
  EXPECT_LE(bound, 0.1e-3);
  EXPECT_NEAR(bound, std::sqrt(3.0) * 10.0 / (2.0 * 131071.0), 1e-12);
  std::mt19937 rng(12);
  std::uniform_real_distribution<float> u(-5.0f, 5.0f);
  std::vector<inbetween::Transform> pose(20000);
  for (auto& t : pose) t.translation = {u(rng), u(rng), u(rng)};
  // The range's corners and centre exactly.
  pose[0].translation = glm::vec3(-5.0f);
  pose[1].translation = glm::vec3(5.0f);
  pose[2].translation = glm::vec3(0.0f);
  const CompactScheme scheme = scheme_for(pose.size(), kCharacterRange);
  std::vector<QuantizedJoint> q(pose.size());
  quantize_pose(scheme, pose, {}, q);
  std::vector<inbetween::Transform> back(pose.size());
  dequantize_pose(scheme, q, back);
  // Half a float32 ulp at 5 m, on each of three axes.
  const double float_rounding = std::sqrt(3.0) * 0.5 * std::pow(2.0, -21);
  for (std::size_t k = 0; k < pose.size(); ++k) {
    const double error =
        glm::length(glm::dvec3(back[k].translation) - glm::dvec3(pose[k].translation));
    ASSERT_LE(error, bound + float_rounding) << "translation " << k;
  }
  EXPECT_EQ(back[0].translation, glm::vec3(-5.0f));
  EXPECT_EQ(back[1].translation, glm::vec3(5.0f));
}

TEST(CompactTranslation, ValuesOutsideTheRangeClampToIt) {
  const CompactScheme scheme = scheme_for(3, {glm::vec3(-1.0f), glm::vec3(2.0f)});
  std::vector<inbetween::Transform> pose(3);
  pose[0].translation = {-7.0f, 3.0f, 0.5f};
  pose[1].translation = {1.5f, -1.25f, std::nanf("")};
  pose[2].translation = {0.25f, 0.0f, 1.0f};
  std::vector<QuantizedJoint> q(3);
  quantize_pose(scheme, pose, {}, q);
  std::vector<inbetween::Transform> back(3);
  dequantize_pose(scheme, q, back);
  EXPECT_EQ(back[0].translation.x, -1.0f);
  EXPECT_EQ(back[0].translation.y, 1.0f);
  EXPECT_NEAR(back[0].translation.z, 0.5f, axis_error_bound(scheme.translation[0], 17));
  EXPECT_EQ(back[1].translation.x, 1.0f);
  EXPECT_EQ(back[1].translation.y, -1.0f);
  EXPECT_EQ(back[1].translation.z, -1.0f);  // NaN goes to the bottom of the range
}

TEST(CompactRanges, CoverEveryPoseAddedAndZeroExtentAxesCostNothing) {
  CompactRangeBuilder ranges(2);
  std::vector<inbetween::Transform> a(3), b(3);
  a[0].translation = {0.1f, 0.95f, 0.0f};
  b[0].translation = {-0.1f, 0.92f, 0.0f};
  a[2].translation = b[2].translation = {0.0f, 0.3f, 0.0f};
  a[2].scale = {1.0f, 1.1f, 1.0f};
  const std::vector<std::uint32_t> joints{0, 2};
  ranges.add(a, joints);
  ranges.add(b, joints);
  const CompactScheme s = ranges.build();
  ASSERT_EQ(s.joint_count(), 2u);
  EXPECT_EQ(s.translation[0].min, glm::vec3(-0.1f, 0.92f, 0.0f));
  EXPECT_GE(s.translation[0].min.x + s.translation[0].extent.x, 0.1f);
  EXPECT_GE(s.translation[0].min.y + s.translation[0].extent.y, 0.95f);
  EXPECT_EQ(s.translation[0].extent.z, 0.0f);
  EXPECT_EQ(s.translation[1].extent, glm::vec3(0.0f));
  EXPECT_EQ(s.scale[1].min, glm::vec3(1.0f));
  EXPECT_GE(s.scale[1].extent.y, 0.1f - 1e-7f);
  // Both rotations are the identity in both poses: fixed, sent in the layout only.
  ASSERT_EQ(s.rotation_fixed.size(), 2u);
  EXPECT_TRUE(s.is_fixed(0) && s.is_fixed(1));
  // Joint 0: translation x and y; joint 1: scale y.
  std::vector<QuantizedJoint> q(2);
  quantize_pose(s, a, joints, q);
  EXPECT_EQ(compact_stream_bytes(s, q), std::size_t((34 + 16 + 7) / 8));
  std::vector<inbetween::Transform> back(2);
  dequantize_pose(s, q, back);
  EXPECT_EQ(back[1].translation, a[2].translation);  // sent as its range's min, exactly

  // A rotation that changes in one pose is sent: 2 + 3·13 bits more.
  b[2].rotation = glm::normalize(glm::quat(0.9f, 0.1f, 0.0f, 0.0f));
  CompactRangeBuilder moving(2);
  moving.add(a, joints);
  moving.add(b, joints);
  const CompactScheme m = moving.build();
  EXPECT_TRUE(m.is_fixed(0));
  EXPECT_FALSE(m.is_fixed(1));
  quantize_pose(m, b, joints, q);
  EXPECT_EQ(compact_stream_bytes(m, q), std::size_t((34 + 41 + 16 + 7) / 8));
  dequantize_pose(m, q, back);
  EXPECT_EQ(back[0].rotation, b[0].rotation);  // a fixed rotation decodes exactly
  EXPECT_LE(angle_between(back[1].rotation, b[2].rotation),
            rotation_error_bound_rad(kCompactRotationBits) + 1e-6);
  // Widening keeps zero extents and fixed rotations, and covers more than before on both sides.
  CompactScheme wide = m;
  widen_ranges(wide, 0.1f, 1e-3f);
  EXPECT_EQ(wide.translation[0].extent.z, 0.0f);
  EXPECT_EQ(wide.translation[0].min.z, m.translation[0].min.z);
  EXPECT_FLOAT_EQ(wide.translation[0].min.x,
                  m.translation[0].min.x - (0.1f * m.translation[0].extent.x + 1e-3f));
  EXPECT_FLOAT_EQ(wide.translation[0].extent.x, 1.2f * m.translation[0].extent.x + 2e-3f);
  EXPECT_FLOAT_EQ(wide.scale[1].extent.y, 1.2f * m.scale[1].extent.y + 2e-3f);
  EXPECT_EQ(wide.rotation_fixed, m.rotation_fixed);
  // Selecting frame joints selects every per-joint vector.
  const std::vector<std::uint32_t> second{1};
  const CompactScheme only = select_frame_joints(m, second);
  ASSERT_EQ(only.joint_count(), 1u);
  EXPECT_TRUE(only.rotation_fixed.empty());  // the one joint left is not fixed
  EXPECT_EQ(only.scale[0].extent, m.scale[1].extent);
  const std::vector<std::uint32_t> first{0, 1, 0};
  const CompactScheme again = select_frame_joints(m, first);
  EXPECT_EQ(again.rotation_fixed, (std::vector<std::uint8_t>{1, 0, 1}));
  EXPECT_EQ(again.rotation_value[2], m.rotation_value[0]);
}

std::vector<inbetween::Transform> moving_pose(std::size_t n, double t) {
  std::vector<inbetween::Transform> pose(n);
  for (std::size_t k = 0; k < n; ++k) {
    const double phase = t * (1.0 + 0.1 * double(k));
    pose[k].rotation = glm::normalize(glm::quat(float(std::cos(phase)), float(std::sin(phase)),
                                                float(0.3 * std::sin(2 * phase)), 0.2f));
    pose[k].translation = {float(std::sin(phase)), float(k) * 0.1f, 0.0f};
    pose[k].scale = {1.0f, float(1.0 + 0.05 * std::sin(phase)), 1.0f};
  }
  return pose;
}

// The PoseFrame.compact bytes of a frame encode_compact_pose_frame() builds (a delta when base
// is not empty).
Bytes compact_bits(const CompactScheme& scheme, std::span<const QuantizedJoint> q,
                   std::span<const QuantizedJoint> base = {}) {
  flatbuffers::FlatBufferBuilder fb;
  encode_compact_pose_frame(fb, {}, scheme, q, {}, {0, base});
  const auto* frame = GetSizePrefixedEnvelope(fb.GetBufferPointer())->message_as_PoseFrame();
  return Bytes(frame->compact()->begin(), frame->compact()->end());
}

TEST(CompactFrames, KeyAndDeltaFramesDecodeToExactlyTheIntegersEncoded) {
  const std::size_t n = 12;
  CompactRangeBuilder ranges(n);
  for (int i = 0; i < 100; ++i) ranges.add(moving_pose(n, i * 0.05));
  const CompactScheme scheme = ranges.build();
  std::vector<std::vector<QuantizedJoint>> sent;
  bool saw_new_largest = false, saw_unchanged = false;
  for (int i = 0; i < 100; ++i) {
    auto pose = moving_pose(n, i * 0.05);
    if (i % 10 == 3) pose[4] = moving_pose(n, (i - 1) * 0.05)[4];  // a joint that did not move
    std::vector<QuantizedJoint> q(n);
    quantize_pose(scheme, pose, {}, q);
    const bool key = i % 20 == 0;
    const std::size_t base_index = key ? 0 : std::size_t(std::max(i - 1 - i % 3, i - i % 20));
    const CompactBase base = key ? CompactBase{} : CompactBase{base_index, sent[base_index]};
    flatbuffers::FlatBufferBuilder b;
    encode_compact_pose_frame(b, {7, std::uint64_t(i), 100 + std::uint64_t(i), 5, i * 0.05}, scheme,
                              q, {}, base);
    const auto span = b.GetBufferSpan();
    const Bytes message(span.begin(), span.end());
    const auto envelope = verify_envelope(message);
    ASSERT_TRUE(envelope.ok()) << envelope.error().message;
    const PoseFrame* frame = (*envelope)->message_as_PoseFrame();
    ASSERT_NE(frame, nullptr);
    ASSERT_NE(frame->compact(), nullptr);
    EXPECT_EQ(frame->local(), nullptr);
    EXPECT_EQ(frame->compact_base().has_value(), !key);
    if (!key) {
      EXPECT_EQ(*frame->compact_base(), base_index);
      for (std::size_t k = 0; k < n; ++k) {
        saw_new_largest |= q[k].largest != sent[base_index][k].largest;
        saw_unchanged |= q[k] == sent[base_index][k];
      }
    }
    std::vector<QuantizedJoint> decoded(n);
    const Status status =
        decode_compact_joints(scheme, {frame->compact()->data(), frame->compact()->size()},
                              key ? std::span<const QuantizedJoint>() : sent[base_index], decoded);
    ASSERT_TRUE(status.ok()) << status.error().message;
    ASSERT_EQ(decoded, q) << "frame " << i;
    sent.push_back(q);
  }
  EXPECT_TRUE(saw_new_largest);
  EXPECT_TRUE(saw_unchanged);
}

TEST(CompactFrames, APatchedCompactFrameCarriesTheNewSubscriber) {
  const CompactScheme scheme = scheme_for(3, kCharacterRange);
  std::vector<QuantizedJoint> q(3);
  quantize_pose(scheme, moving_pose(3, 0.5), {}, q);
  flatbuffers::FlatBufferBuilder b;
  encode_compact_pose_frame(b, {0, 0, 9, 9, 0.5}, scheme, q, {});
  const auto span = b.GetBufferSpan();
  Bytes copy(span.begin(), span.end());
  ASSERT_TRUE(patch_frame_header(copy, 41, 1234));
  const auto envelope = verify_envelope(copy);
  ASSERT_TRUE(envelope.ok());
  EXPECT_EQ((*envelope)->message_as_PoseFrame()->subscription_id(), 41u);
  EXPECT_EQ((*envelope)->message_as_PoseFrame()->sequence(), 1234u);
}

TEST(CompactDecoder, RefusesHostileStreamsWithoutReadingOutOfBounds) {
  const std::size_t n = 5;
  const CompactScheme scheme = scheme_for(n, kCharacterRange, {glm::vec3(0.5f), glm::vec3(1.0f)});
  std::vector<QuantizedJoint> base(n), q(n);
  quantize_pose(scheme, moving_pose(n, 0.0), {}, base);
  quantize_pose(scheme, moving_pose(n, 0.3), {}, q);
  for (const bool delta : {false, true}) {
    const std::span<const QuantizedJoint> b =
        delta ? std::span<const QuantizedJoint>(base) : std::span<const QuantizedJoint>();
    const Bytes stream = compact_bits(scheme, q, b);
    EXPECT_EQ(stream.size(), compact_stream_bytes(scheme, q, b));
    std::vector<QuantizedJoint> out(n);
    ASSERT_TRUE(decode_compact_joints(scheme, stream, b, out).ok());
    // Every shorter stream (copied, so that a read past its end is a read past an allocation
    // that AddressSanitizer sees) and a longer one.
    for (std::size_t len = 0; len < stream.size(); ++len) {
      const Bytes shorter(stream.begin(), stream.begin() + std::ptrdiff_t(len));
      EXPECT_FALSE(decode_compact_joints(scheme, shorter, b, out).ok()) << len << " bytes";
    }
    Bytes longer = stream;
    longer.push_back(0);
    const Status too_long = decode_compact_joints(scheme, longer, b, out);
    ASSERT_FALSE(too_long.ok());
    EXPECT_NE(too_long.error().message.find("bytes"), std::string::npos);
    // Random bytes of plausible sizes: an error or a decoding, never a crash.
    std::mt19937 rng(delta ? 2 : 1);
    for (int trial = 0; trial < 2000; ++trial) {
      Bytes noise(rng() % (stream.size() + 8));
      for (auto& byte : noise) byte = std::uint8_t(rng());
      (void)decode_compact_joints(scheme, noise, b, out);
    }
  }
  // A wrong number of joints or of base joints.
  std::vector<QuantizedJoint> out(n - 1);
  EXPECT_FALSE(decode_compact_joints(scheme, Bytes(40), {}, out).ok());
  std::vector<QuantizedJoint> full(n);
  EXPECT_FALSE(decode_compact_joints(scheme, Bytes(40), std::span(base).first(2), full).ok());
}

TEST(CompactDecoder, RefusesADeltaThatLeavesTheIntegerRange) {
  const CompactScheme scheme = scheme_for(1, kCharacterRange);
  std::vector<QuantizedJoint> base(1), q(1);
  base[0].largest = 3;
  base[0].rotation[0] = 8191;  // the top of 13 bits
  q[0] = base[0];
  q[0].rotation[0] = 8190;
  const Bytes stream = compact_bits(scheme, q, base);
  std::vector<QuantizedJoint> out(1);
  ASSERT_TRUE(decode_compact_joints(scheme, stream, base, out).ok());
  EXPECT_EQ(out[0].rotation[0], 8190);
  // The same stream against a base at the bottom of the range: 0 - 1 is outside it.
  std::vector<QuantizedJoint> low = base;
  low[0].rotation[0] = 0;
  const Status s = decode_compact_joints(scheme, stream, low, out);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message.find("leaves the range"), std::string::npos);
}

TEST(CompactLayoutMessage, RoundTripsThroughSubscribedAndRefusesBadLayouts) {
  CompactScheme scheme = scheme_for(2, kCharacterRange, {glm::vec3(1.0f), glm::vec3(0.0f)});
  scheme.translation[1] = {glm::vec3(0.0f, 0.5f, 0.0f), glm::vec3(0.0f)};
  scheme.rotation_fixed = {0, 1};
  scheme.rotation_value = {glm::quat(1.0f, 0.0f, 0.0f, 0.0f), glm::quat(0.5f, -0.5f, 0.5f, 0.5f)};
  const std::vector<std::string> names{"a", "b"};
  const std::vector<std::int32_t> parents{-1, 0};
  const std::vector<inbetween::Transform> rest(2);
  const std::vector<std::uint32_t> joints{1, 0};
  SubscribedContent c;
  c.subscription_id = 5;
  c.clip = "x/y";
  c.joint_names = names;
  c.parents = parents;
  c.rest_pose = rest;
  c.joints = joints;
  c.encoding = Encoding::Compact;
  c.compact = &scheme;
  flatbuffers::FlatBufferBuilder b;
  encode_subscribed(b, 1, c);
  const auto span = b.GetBufferSpan();
  const Bytes message(span.begin(), span.end());
  const auto envelope = verify_envelope(message);
  ASSERT_TRUE(envelope.ok());
  const Subscribed* s = (*envelope)->message_as_Subscribed();
  EXPECT_EQ(s->encoding(), Encoding::Compact);
  const auto read = read_compact_scheme(s->compact(), s->joints()->size());
  ASSERT_TRUE(read.ok()) << read.error().message;
  EXPECT_EQ(read->rotation_bits, kCompactRotationBits);
  EXPECT_EQ(read->translation_bits, kCompactTranslationBits);
  EXPECT_EQ(read->key_interval, kCompactKeyInterval);
  EXPECT_EQ(read->translation[1].min, scheme.translation[1].min);
  EXPECT_EQ(read->translation[0].extent, scheme.translation[0].extent);
  EXPECT_EQ(read->scale[0].min, glm::vec3(1.0f));
  EXPECT_EQ(read->rotation_fixed, scheme.rotation_fixed);
  EXPECT_EQ(read->rotation_value[1], scheme.rotation_value[1]);
  // A layout for another number of joints, no layout, bad bit counts, a negative extent.
  EXPECT_FALSE(read_compact_scheme(s->compact(), 3).ok());
  EXPECT_FALSE(read_compact_scheme(nullptr, 2).ok());
  for (const auto& [r, t, e] :
       {std::tuple{1, 17, 1.0f}, std::tuple{16, 17, 1.0f}, std::tuple{13, 0, 1.0f},
        std::tuple{13, 25, 1.0f}, std::tuple{13, 17, -1.0f}}) {
    flatbuffers::FlatBufferBuilder bad;
    CompactScheme odd = scheme;
    odd.rotation_bits = r;
    odd.translation_bits = t;
    odd.translation[0].extent.x = e;
    bad.Finish(write_compact_layout(bad, odd));
    const auto* layout = flatbuffers::GetRoot<CompactLayout>(bad.GetBufferPointer());
    EXPECT_FALSE(read_compact_scheme(layout, 2).ok()) << r << " " << t << " " << e;
  }
  {
    // A fixed rotation that is not finite.
    flatbuffers::FlatBufferBuilder bad;
    CompactScheme odd = scheme;
    odd.rotation_value[1].x = std::nanf("");
    bad.Finish(write_compact_layout(bad, odd));
    const auto* layout = flatbuffers::GetRoot<CompactLayout>(bad.GetBufferPointer());
    EXPECT_FALSE(read_compact_scheme(layout, 2).ok());
  }
}

TEST(CompactLayoutMessage, EverySubscribedVerifiesWithAlignmentChecks) {
  // The verifier checks that every double and ulong is 8-byte aligned from the buffer's start:
  // try every joint count a skeleton might have, with and without fixed rotations.
  for (std::size_t n = 1; n <= 70; ++n) {
    for (const bool with_fixed : {false, true}) {
      CompactScheme scheme = scheme_for(n, kCharacterRange);
      if (with_fixed) {
        scheme.rotation_fixed.assign(n, 1);
        scheme.rotation_value.assign(n, glm::quat(1.0f, 0.0f, 0.0f, 0.0f));
      }
      const std::vector<std::string> names(n, "j");
      const std::vector<std::int32_t> parents(n, -1);
      const std::vector<inbetween::Transform> rest(n);
      std::vector<std::uint32_t> joints(n);
      for (std::size_t k = 0; k < n; ++k) joints[k] = std::uint32_t(k);
      SubscribedContent c;
      c.clip = "x/y";
      c.joint_names = names;
      c.parents = parents;
      c.rest_pose = rest;
      c.joints = joints;
      c.send_hz = 60.0;
      c.tick = 12345;
      c.encoding = Encoding::Compact;
      c.compact = &scheme;
      flatbuffers::FlatBufferBuilder b;
      encode_subscribed(b, 1, c);
      const auto span = b.GetBufferSpan();
      const Bytes message(span.begin(), span.end());
      const auto envelope = verify_envelope(message);
      ASSERT_TRUE(envelope.ok()) << n << " joints: " << envelope.error().message;
    }
  }
}

// The demo rig's walk at 60 Hz: the measured frame sizes behind schema/README.md's figures, and
// the bandwidth target (≤ 128 kbit/s at 60 Hz) with deltas against a frame two back (an
// acknowledgement that arrives a frame late) and a key frame every kCompactKeyInterval frames.
TEST(CompactFrames, DemoWalkAt60HzFitsIn128KbitPerSecond) {
  const Asset asset = demo::make_demo_asset();
  const Clip& walk = asset.clips.at(0);
  ASSERT_EQ(walk.name(), "walk");
  const std::size_t n = asset.skeleton.joint_count();
  constexpr int kFrames = 600;
  std::vector<std::vector<inbetween::Transform>> poses;
  Pose pose;
  CompactRangeBuilder ranges(n);
  for (int i = 0; i < kFrames; ++i) {
    reference::sample_clip(walk, asset.skeleton, i / 60.0, inbetween::LoopMode::kLoop, pose);
    poses.push_back(pose.local);
    ranges.add(pose.local);
  }
  const CompactScheme scheme = ranges.build();
  std::vector<std::vector<QuantizedJoint>> sent;
  std::size_t total = 0, key_bytes = 0, delta_total = 0, float32_bytes = 0;
  for (int i = 0; i < kFrames; ++i) {
    std::vector<QuantizedJoint> q(n);
    quantize_pose(scheme, poses[i], {}, q);
    const bool key = i % int(kCompactKeyInterval) < 2;  // and the next, which has no base yet
    const CompactBase base = key ? CompactBase{} : CompactBase{std::uint64_t(i - 2), sent[i - 2]};
    const FrameHeader header{3, std::uint64_t(i), 1000 + std::uint64_t(i), 123456789, i / 60.0};
    flatbuffers::FlatBufferBuilder b;
    encode_compact_pose_frame(b, header, scheme, q, {}, base);
    const std::size_t bytes = b.GetSize();
    total += bytes;
    if (i == 0) key_bytes = bytes;
    if (!key) delta_total += bytes;
    // Decoded against the source: within the bounds.
    const auto* frame = GetSizePrefixedEnvelope(b.GetBufferPointer())->message_as_PoseFrame();
    std::vector<QuantizedJoint> decoded(n);
    ASSERT_TRUE(decode_compact_joints(scheme, {frame->compact()->data(), frame->compact()->size()},
                                      base.pose, decoded)
                    .ok());
    std::vector<inbetween::Transform> back(n);
    dequantize_pose(scheme, decoded, back);
    for (std::size_t k = 0; k < n; ++k) {
      ASSERT_LE(angle_between(back[k].rotation, poses[i][k].rotation),
                rotation_error_bound_rad(scheme.rotation_bits) + 1e-6);
      ASSERT_LE(glm::length(glm::dvec3(back[k].translation) - glm::dvec3(poses[i][k].translation)),
                axis_error_bound(scheme.translation[k], scheme.translation_bits) + 1e-6);
    }
    sent.push_back(q);
    flatbuffers::FlatBufferBuilder f;
    encode_pose_frame(f, header, std::span<const inbetween::Transform>(poses[i]), {}, {});
    float32_bytes += f.GetSize();
  }
  const double kbit_s = double(total) / kFrames * 8.0 * 60.0 / 1000.0;
  const double key_kbit_s = double(key_bytes) * 8.0 * 60.0 / 1000.0;
  const double float32_kbit_s = double(float32_bytes) / kFrames * 8.0 * 60.0 / 1000.0;
  std::cout << "demo walk, " << n << " joints, 60 Hz: float32 " << float32_bytes / kFrames
            << " B/frame (" << float32_kbit_s << " kbit/s); compact key frame " << key_bytes
            << " B (" << key_kbit_s << " kbit/s if every frame were one); delta frames "
            << delta_total / (kFrames - 2 * (kFrames / kCompactKeyInterval)) << " B; mixed "
            << total / kFrames << " B/frame = " << kbit_s << " kbit/s\n";
  EXPECT_LE(kbit_s, 128.0);
  // Key frames alone (what a server that shares frames among subscribers sends) fit too: the
  // walk's 39 joints whose rotation never changes cost no bits.
  EXPECT_LE(key_kbit_s, 128.0);
  // A float32 frame is 40 bytes a joint plus the header: what the 1.2 server sent.
  EXPECT_GT(float32_kbit_s, 1000.0);
}

}  // namespace
}  // namespace inbetween::protocol

namespace inbetween::protocol {
namespace {

// A Compact PoseFrame message for history tests.
Bytes compact_frame(const CompactScheme& scheme, std::uint64_t sequence,
                    std::span<const QuantizedJoint> q, const CompactBase& base = {}) {
  flatbuffers::FlatBufferBuilder b;
  encode_compact_pose_frame(b, {4, sequence, sequence, 0, 0.0}, scheme, q, {}, base);
  const auto span = b.GetBufferSpan();
  return Bytes(span.begin(), span.end());
}

const PoseFrame& frame_in(const Bytes& message) {
  return *GetSizePrefixedEnvelope(message.data())->message_as_PoseFrame();
}

TEST(CompactHistory, DecodesDeltasAgainstKeptFramesOnlyAndForgetsOldOnes) {
  const std::size_t n = 4;
  const CompactScheme scheme = scheme_for(n, kCharacterRange);
  std::vector<std::vector<QuantizedJoint>> q;
  for (int i = 0; i < 40; ++i) {
    q.emplace_back(n);
    quantize_pose(scheme, moving_pose(n, i * 0.02), {}, q.back());
  }
  CompactHistory history;
  std::vector<inbetween::Transform> out(n), expected(n);
  // A delta before any key frame: its base is not kept.
  const Status early =
      history.decode(scheme, frame_in(compact_frame(scheme, 1, q[1], {0, q[0]})), out);
  ASSERT_FALSE(early.ok());
  EXPECT_NE(early.error().message.find("does not keep"), std::string::npos);
  // Frames 0 … 39 as keys, then a delta against each kept one: the newest kCompactBaseWindow.
  for (std::uint64_t i = 0; i < 40; ++i) {
    ASSERT_TRUE(history.decode(scheme, frame_in(compact_frame(scheme, i, q[i])), out).ok());
  }
  // 40 frames kept through a window of 32: 8 … 39 are left.
  static_assert(kCompactBaseWindow == 32);
  EXPECT_FALSE(
      history.decode(scheme, frame_in(compact_frame(scheme, 100, q[39], {7, q[7]})), out).ok());
  EXPECT_TRUE(
      history.decode(scheme, frame_in(compact_frame(scheme, 101, q[39], {8, q[8]})), out).ok());
  CompactHistory fresh;
  for (std::uint64_t i = 30; i < 35; ++i) {
    ASSERT_TRUE(fresh.decode(scheme, frame_in(compact_frame(scheme, i, q[i])), out).ok());
  }
  ASSERT_TRUE(
      fresh.decode(scheme, frame_in(compact_frame(scheme, 35, q[35], {31, q[31]})), out).ok());
  dequantize_pose(scheme, q[35], expected);
  for (std::size_t k = 0; k < n; ++k) {
    EXPECT_EQ(out[k].rotation, expected[k].rotation);
    EXPECT_EQ(out[k].translation, expected[k].translation);
  }
  fresh.clear();
  EXPECT_FALSE(
      fresh.decode(scheme, frame_in(compact_frame(scheme, 36, q[36], {35, q[35]})), out).ok());
}

}  // namespace
}  // namespace inbetween::protocol
