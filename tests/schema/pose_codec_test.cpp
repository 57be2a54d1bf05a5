#include "inbetween/protocol/pose_codec.h"

#include <gtest/gtest.h>

#include <glm/gtc/quaternion.hpp>
#include <random>
#include <string>
#include <vector>

#include "inbetween/protocol/wire.h"

namespace inbetween::protocol {
namespace {

using Bytes = std::vector<std::uint8_t>;

Bytes bytes_of(const flatbuffers::FlatBufferBuilder& b) {
  const auto span = b.GetBufferSpan();
  return Bytes(span.begin(), span.end());
}

std::vector<inbetween::Transform> random_pose(std::size_t n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-2.0f, 2.0f);
  std::vector<inbetween::Transform> pose(n);
  for (auto& t : pose) {
    t.translation = {u(rng), u(rng), u(rng)};
    t.rotation = glm::normalize(glm::quat(u(rng), u(rng), u(rng), u(rng)));
    t.scale = {1.0f + 0.1f * u(rng), 1.0f, 1.0f - 0.1f * u(rng)};
  }
  return pose;
}

// The reference: a PoseFrame built exactly as the 1.2 server built it (server/src/server.cpp,
// Server::Impl::send_chunk, at the commit that introduced the codec), through the generated
// CreatePoseFrame.
Bytes frame_as_1_2_server_built_it(const FrameHeader& h, std::span<const inbetween::Transform> pose,
                                   std::span<const std::uint32_t> joints,
                                   std::span<const float> floats) {
  flatbuffers::FlatBufferBuilder b;
  const std::size_t n = joints.empty() ? pose.size() : joints.size();
  protocol::Transform* out = nullptr;
  const auto local = b.CreateUninitializedVectorOfStructs(n, &out);
  for (std::size_t k = 0; k < n; ++k) out[k] = to_wire(pose[joints.empty() ? k : joints[k]]);
  flatbuffers::Offset<flatbuffers::Vector<float>> float_vector;
  if (!floats.empty()) float_vector = b.CreateVector(floats.data(), floats.size());
  const auto frame = CreatePoseFrame(b, h.subscription_id, h.sequence, h.tick, h.time_ns,
                                     h.clip_time_s, local, {}, float_vector);
  finish_envelope(b, 0, frame);
  return bytes_of(b);
}

Bytes model_frame_as_1_2_server_built_it(const FrameHeader& h, std::span<const glm::mat4> model,
                                         std::span<const std::uint32_t> joints) {
  flatbuffers::FlatBufferBuilder b;
  Affine* out = nullptr;
  const auto matrices = b.CreateUninitializedVectorOfStructs(joints.size(), &out);
  for (std::size_t k = 0; k < joints.size(); ++k) out[k] = to_wire(model[joints[k]]);
  const auto frame = CreatePoseFrame(b, h.subscription_id, h.sequence, h.tick, h.time_ns,
                                     h.clip_time_s, {}, matrices, {});
  finish_envelope(b, 0, frame);
  return bytes_of(b);
}

const FrameHeader kHeader{17, 4242, 99001, 1'650'000'000'123, 0.75};

TEST(EncodePoseFrame, EveryJointMatchesThe1_2ServerByteForByte) {
  const auto pose = random_pose(58, 1);
  const std::vector<float> floats{0.25f, 0.5f, -1.0f};
  for (const HeaderFields fields : {HeaderFields::kPatchable, HeaderFields::kOmitDefaults}) {
    flatbuffers::FlatBufferBuilder b;
    encode_pose_frame(b, kHeader, std::span<const inbetween::Transform>(pose), {}, floats, fields);
    EXPECT_EQ(bytes_of(b), frame_as_1_2_server_built_it(kHeader, pose, {}, floats));
  }
}

TEST(EncodePoseFrame, SelectedJointsAndNoFloatsMatchThe1_2Server) {
  const auto pose = random_pose(20, 2);
  const std::vector<std::uint32_t> joints{19, 0, 7, 7, 3};
  flatbuffers::FlatBufferBuilder b;
  encode_pose_frame(b, kHeader, std::span<const inbetween::Transform>(pose), joints, {});
  EXPECT_EQ(bytes_of(b), frame_as_1_2_server_built_it(kHeader, pose, joints, {}));
  // The same from transforms already in wire layout.
  std::vector<protocol::Transform> wire;
  for (const auto& t : pose) wire.push_back(to_wire(t));
  flatbuffers::FlatBufferBuilder w;
  encode_pose_frame(w, kHeader, std::span<const protocol::Transform>(wire), joints, {});
  EXPECT_EQ(bytes_of(w), bytes_of(b));
}

TEST(EncodePoseFrame, TransformsWrittenInPlaceGiveTheOneStepEncodingsBytes) {
  const FrameEventView event{"footstep", 0.5, 0};
  const FrameExtras extras{nullptr, std::span(&event, 1)};
  FrameHeader with_event = kHeader;
  with_event.extras = &extras;
  for (const std::size_t n : {std::size_t(1), std::size_t(58)}) {
    const auto pose = random_pose(n, std::uint32_t(10 + n));
    const std::vector<float> no_floats, two_floats{0.5f, 2.0f};
    for (const std::vector<float>& floats : {no_floats, two_floats}) {
      for (const FrameHeader& header : {kHeader, with_event}) {
        flatbuffers::FlatBufferBuilder one_step;
        encode_pose_frame(one_step, header, std::span<const inbetween::Transform>(pose), {},
                          floats);
        flatbuffers::FlatBufferBuilder in_place(n * sizeof(Transform) + 512);
        const PoseFrameInPlace frame = begin_pose_frame(in_place, n);
        ASSERT_EQ(frame.transforms.size(), n);
        // As a sampler would: each joint's fields written where the message keeps them.
        for (std::size_t k = 0; k < n; ++k) {
          frame.transforms[k].translation = pose[k].translation;
          frame.transforms[k].rotation = pose[k].rotation;
          frame.transforms[k].scale = pose[k].scale;
        }
        end_pose_frame(in_place, header, frame, floats);
        EXPECT_EQ(bytes_of(in_place), bytes_of(one_step)) << n << " joints";
        if (header.extras == nullptr) {
          EXPECT_EQ(bytes_of(in_place), frame_as_1_2_server_built_it(header, pose, {}, floats));
        }
        const Bytes message = bytes_of(in_place);
        const auto envelope = verify_envelope(message);
        ASSERT_TRUE(envelope.ok()) << envelope.error().message;
        const PoseFrame* decoded = (*envelope)->message_as_PoseFrame();
        ASSERT_NE(decoded, nullptr);
        ASSERT_EQ(decoded->local()->size(), n);
        const inbetween::Transform last = from_wire(*decoded->local()->Get(std::uint32_t(n - 1)));
        EXPECT_EQ(last.translation, pose[n - 1].translation);
        EXPECT_EQ(last.rotation, pose[n - 1].rotation);
        EXPECT_EQ(last.scale, pose[n - 1].scale);
      }
    }
  }
}

TEST(EncodePoseFrame, ModelSpaceMatchesThe1_2Server) {
  std::vector<glm::mat4> model;
  for (const auto& t : random_pose(12, 3)) model.push_back(to_matrix(t));
  const std::vector<std::uint32_t> joints{0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11};
  flatbuffers::FlatBufferBuilder b;
  encode_pose_frame(b, kHeader, std::span<const glm::mat4>(model), joints, {});
  EXPECT_EQ(bytes_of(b), model_frame_as_1_2_server_built_it(kHeader, model, joints));
  const Bytes message = bytes_of(b);
  const auto envelope = verify_envelope(message);
  ASSERT_TRUE(envelope.ok()) << envelope.error().message;
  const PoseFrame* frame = (*envelope)->message_as_PoseFrame();
  ASSERT_NE(frame, nullptr);
  ASSERT_EQ(frame->model()->size(), 12u);
  const glm::mat4 back = from_wire(*frame->model()->Get(5));
  for (int c = 0; c < 4; ++c) {
    for (int r = 0; r < 4; ++r) EXPECT_EQ(back[c][r], model[5][c][r]);
  }
}

TEST(EncodePoseFrame, ZeroIdAndSequenceAreLeftOutOnlyWhenAsked) {
  const auto pose = random_pose(4, 4);
  const FrameHeader first{0, 0, 5, 6, 0.0};
  flatbuffers::FlatBufferBuilder omit;
  encode_pose_frame(omit, first, std::span<const inbetween::Transform>(pose), {}, {},
                    HeaderFields::kOmitDefaults);
  EXPECT_EQ(bytes_of(omit), frame_as_1_2_server_built_it(first, pose, {}, {}));
  EXPECT_FALSE(locate_frame_header(bytes_of(omit)).has_value());

  flatbuffers::FlatBufferBuilder patchable;
  encode_pose_frame(patchable, first, std::span<const inbetween::Transform>(pose), {}, {});
  // 12 bytes of fields, and their vtable entries and alignment, more.
  EXPECT_GT(bytes_of(patchable).size(), bytes_of(omit).size());
  EXPECT_TRUE(locate_frame_header(bytes_of(patchable)).has_value());
}

TEST(PatchFrameHeader, APatchedCopyEqualsTheFrameEncodedForThatSubscriber) {
  const auto pose = random_pose(58, 5);
  const std::vector<float> floats{1.0f, 2.0f};
  FrameHeader shared = kHeader;
  shared.subscription_id = 0;
  shared.sequence = 0;
  flatbuffers::FlatBufferBuilder b;
  encode_pose_frame(b, shared, std::span<const inbetween::Transform>(pose), {}, floats);
  const Bytes encoded_once = bytes_of(b);
  const auto offsets = locate_frame_header(encoded_once);
  ASSERT_TRUE(offsets.has_value());

  for (const auto& [id, sequence] : std::vector<std::pair<std::uint32_t, std::uint64_t>>{
           {1, 1}, {0xFFFFFFFFu, 0xFFFFFFFFFFFFFFFFull}, {20000, 123456789012ull}, {3, 0}}) {
    Bytes copy = encoded_once;
    patch_frame_header(copy, *offsets, id, sequence);
    FrameHeader mine = kHeader;
    mine.subscription_id = id;
    mine.sequence = sequence;
    flatbuffers::FlatBufferBuilder direct;
    encode_pose_frame(direct, mine, std::span<const inbetween::Transform>(pose), {}, floats);
    EXPECT_EQ(copy, bytes_of(direct)) << "id " << id << " sequence " << sequence;
    const auto envelope = verify_envelope(copy);
    ASSERT_TRUE(envelope.ok()) << envelope.error().message;
    const PoseFrame* frame = (*envelope)->message_as_PoseFrame();
    EXPECT_EQ(frame->subscription_id(), id);
    EXPECT_EQ(frame->sequence(), sequence);
    EXPECT_EQ(frame->tick(), kHeader.tick);
  }
  Bytes again = encoded_once;
  ASSERT_TRUE(patch_frame_header(again, 8, 9));
  EXPECT_EQ(GetSizePrefixedEnvelope(again.data())->message_as_PoseFrame()->sequence(), 9u);
}

TEST(PatchFrameHeader, RefusesMessagesThatAreNotFrames) {
  flatbuffers::FlatBufferBuilder b;
  finish_envelope(b, 7, CreatePing(b, 5));
  Bytes ping = bytes_of(b);
  const Bytes before = ping;
  EXPECT_FALSE(locate_frame_header(ping).has_value());
  EXPECT_FALSE(patch_frame_header(ping, 1, 2));
  EXPECT_EQ(ping, before);
  EXPECT_FALSE(locate_frame_header(Bytes(4, 0)).has_value());
}

// The reference: Subscribed as Connection::send_subscribed built it in the 1.2 server.
Bytes subscribed_as_1_2_server_built_it(std::uint32_t rid, const SubscribedContent& c) {
  flatbuffers::FlatBufferBuilder b;
  std::vector<protocol::Transform> rest;
  for (const inbetween::Transform& t : c.rest_pose) rest.push_back(to_wire(t));
  const auto names =
      b.CreateVectorOfStrings(std::vector<std::string>(c.joint_names.begin(), c.joint_names.end()));
  const auto parents = b.CreateVector(c.parents.data(), c.parents.size());
  const auto rest_pose = b.CreateVectorOfStructs(rest);
  const auto joints = b.CreateVector(std::vector<std::uint32_t>(c.joints.begin(), c.joints.end()));
  const auto float_names =
      b.CreateVectorOfStrings(std::vector<std::string>(c.float_names.begin(), c.float_names.end()));
  const auto clip_name = b.CreateString(std::string(c.clip));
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
  finish_envelope(b, rid, s.Finish());
  return bytes_of(b);
}

TEST(EncodeSubscribed, MatchesThe1_2ServerByteForByte) {
  const std::vector<std::string> names{"Hips", "Spine", "Head", "LeftHand"};
  const std::vector<std::int32_t> parents{-1, 0, 1, 1};
  const auto rest = random_pose(4, 6);
  const std::vector<std::uint32_t> joints{3, 0};
  const std::vector<std::string> float_names{"Head/weights/0", "blink"};
  SubscribedContent c;
  c.subscription_id = 12;
  c.reason = SubscribedReason::Reloaded;
  c.clip = "DemoRig/walk";
  c.duration_s = 1.25f;
  c.start_time_s = 0.04f;
  c.loop_mode = LoopMode::PingPong;
  c.space = Space::Model;
  c.joint_names = names;
  c.parents = parents;
  c.rest_pose = rest;
  c.joints = joints;
  c.float_names = float_names;
  c.send_hz = 30.0;
  c.rate = -0.5f;
  c.paused = true;
  c.tick = 777;
  flatbuffers::FlatBufferBuilder b;
  encode_subscribed(b, 3, c);
  const Bytes message = bytes_of(b);
  EXPECT_EQ(message, subscribed_as_1_2_server_built_it(3, c));
  const auto envelope = verify_envelope(message);
  ASSERT_TRUE(envelope.ok()) << envelope.error().message;
  const Subscribed* s = (*envelope)->message_as_Subscribed();
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(s->joint_names()->Get(3)->str(), "LeftHand");
  EXPECT_EQ(s->parents()->Get(2), 1);
  EXPECT_EQ(s->joints()->Get(0), 3u);
  EXPECT_EQ(s->rest_pose()->Get(1)->rotation().w(), rest[1].rotation.w);
  EXPECT_EQ(s->tick(), 777u);
}

}  // namespace
}  // namespace inbetween::protocol
