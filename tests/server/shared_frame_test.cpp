// A frame encoded once and shared: each subscriber's head plus the shared tail must be, byte for
// byte, the frame the 1.2 server built for that subscriber on its own (the independent reference:
// the generated CreatePoseFrame, as server.cpp called it, for ids and sequences that are not 0,
// where FlatBuffers stores every field either way), it must verify and read back with the
// subscriber's id and sequence, and the shared buffer must go back to its pool once every view
// is freed.
#include "inbetween/server/shared_frame.h"

#include <gtest/gtest.h>

#include <limits>
#include <random>

#include "inbetween/demo_rig.h"
#include "inbetween/server/frame_encoder.h"
#include "inbetween/server/tick_evaluator.h"

namespace inbetween::server {
namespace {

std::vector<std::uint8_t> concat(const Message& head, const Message& tail) {
  std::vector<std::uint8_t> out(head.data(), head.data() + head.size());
  out.insert(out.end(), tail.data(), tail.data() + tail.size());
  return out;
}

// The frame built directly for one subscriber, the way the server built every frame before.
std::vector<std::uint8_t> reference_frame(std::uint32_t id, std::uint64_t sequence,
                                          const std::vector<Transform>& pose,
                                          const std::vector<float>& floats, const FrameFields& f) {
  flatbuffers::FlatBufferBuilder b;
  protocol::Transform* wire = nullptr;
  const auto local = b.CreateUninitializedVectorOfStructs(pose.size(), &wire);
  for (std::size_t k = 0; k < pose.size(); ++k) wire[k] = protocol::to_wire(pose[k]);
  const auto float_vector = b.CreateVector(floats);
  const auto frame = protocol::CreatePoseFrame(b, id, sequence, f.tick, f.time_ns, f.clip_time_s,
                                               local, 0, float_vector);
  protocol::finish_envelope(b, 0, frame);
  const auto span = b.GetBufferSpan();
  return {span.begin(), span.end()};
}

std::vector<Transform> random_pose(std::size_t joints, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-2.0f, 2.0f);
  std::vector<Transform> pose(joints);
  for (Transform& t : pose) {
    t.translation = {u(rng), u(rng), u(rng)};
    t.rotation = glm::normalize(glm::quat(u(rng), u(rng), u(rng), u(rng)));
    t.scale = {u(rng), u(rng), u(rng)};
  }
  return pose;
}

TEST(SharedFrame, EverySubscribersHeadAndTheSharedTailAreItsOwnFrame) {
  BufferPool pool;
  BufferPool heads;
  SharedFramePool frames;
  const std::vector<Transform> pose = random_pose(58, 1);
  const std::vector<float> floats{0.25f, -1.5f, 3.0f};
  const FrameFields fields{1234, 987654321, 0.75, protocol::Space::Local, {}, true};
  SharedFrame& frame = frames.acquire();
  encode_shared_frame({pose, {}, floats}, fields, pool, {}, frame);
  EXPECT_LT(frame.patch.head_bytes, 160u);  // the pose is in the shared part
  EXPECT_GT(frame.bytes.size(), 58 * sizeof(protocol::Transform));

  struct Sub {
    std::uint32_t id;
    std::uint64_t sequence;
  };
  for (const Sub s : {Sub{1, 0}, Sub{2, 1}, Sub{70000, 123456789012ull}, Sub{0xffffffffu, ~0ull}}) {
    const Message head = frame.head_for(s.id, s.sequence, heads);
    const Message tail = frame.tail_view();
    const std::vector<std::uint8_t> bytes = concat(head, tail);
    if (s.sequence != 0) {
      EXPECT_EQ(bytes, reference_frame(s.id, s.sequence, pose, floats, fields)) << "id " << s.id;
    }
    Result<const protocol::Envelope*> envelope = protocol::verify_envelope(bytes);
    ASSERT_TRUE(envelope) << envelope.error().message;
    const protocol::PoseFrame* read = (*envelope)->message_as_PoseFrame();
    ASSERT_NE(read, nullptr);
    EXPECT_EQ(read->subscription_id(), s.id);
    EXPECT_EQ(read->sequence(), s.sequence);
    EXPECT_EQ(read->tick(), 1234u);
    EXPECT_EQ(read->clip_time(), 0.75);
    ASSERT_EQ(read->local()->size(), 58u);
    EXPECT_EQ(read->local()->Get(57)->rotation().w(), pose[57].rotation.w);
    EXPECT_EQ(read->local()->Get(3)->translation().y(), pose[3].translation.y);
  }
}

TEST(SharedFrame, ASelectionOfJointsIsEncodedInItsOrder) {
  BufferPool pool, heads;
  SharedFramePool frames;
  const std::vector<Transform> pose = random_pose(10, 2);
  const std::vector<std::uint32_t> joints{7, 2, 9};
  const FrameFields fields{5, 6, 0.5, protocol::Space::Local, joints, false};
  SharedFrame& frame = frames.acquire();
  encode_shared_frame({pose, {}, {}}, fields, pool, {}, frame);
  const std::vector<std::uint8_t> bytes = concat(frame.head_for(4, 9, heads), frame.tail_view());
  Result<const protocol::Envelope*> envelope = protocol::verify_envelope(bytes);
  ASSERT_TRUE(envelope) << envelope.error().message;
  const auto* local = (*envelope)->message_as_PoseFrame()->local();
  ASSERT_EQ(local->size(), 3u);
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(local->Get(flatbuffers::uoffset_t(k))->translation().x(),
              pose[joints[k]].translation.x);
  }
}

// The tick's fast path: the sampler writes a Float32 frame's transforms into the message itself
// (begin_shared_frame, TickEvaluator::Instance::local_out). Each in-place instance is paired in
// the same pass with one sampled into the evaluator's own buffer at the same time and encoded
// the usual way; the frames must be the same bytes, so every field was written (the message's
// transforms start as NaN) and nothing else moved.
TEST(SharedFrame, AFrameSampledIntoItsMessageIsTheFrameEncodedFromTheSampledPose) {
  const Asset demo = demo::make_demo_asset();
  ASSERT_FALSE(demo.clips.empty());
  const Clip& clip = demo.clips[0];
  Result<std::shared_ptr<const PreparedClip>> prepared = prepare_clip(clip, demo.skeleton);
  ASSERT_TRUE(prepared.ok()) << prepared.error().message;
  const std::size_t joints = demo.skeleton.joint_count();
  constexpr std::size_t kPairs = 24;  // enough that both threads take some of each kind
  std::vector<InstanceState> states(2 * kPairs);
  for (InstanceState& state : states) state.prepare(**prepared);
  BufferPool pool, heads;
  SharedFramePool frames;
  std::vector<InPlaceFrame> in_place(kPairs);
  std::vector<TickEvaluator::Instance> instances;
  for (std::size_t p = 0; p < kPairs; ++p) {
    const double t = clip.start_time() + clip.duration() * (double(p) * 0.097 + 0.013);
    instances.push_back({prepared->get(), &demo.skeleton, &states[2 * p], t, LoopMode::kLoop});
    begin_shared_frame(joints, clip.float_count(), pool, in_place[p]);
    ASSERT_EQ(in_place[p].frame.transforms.size(), joints);
    const float nan = std::numeric_limits<float>::quiet_NaN();
    for (Transform& x : in_place[p].frame.transforms) {
      x = {{nan, nan, nan}, {nan, nan, nan, nan}, {nan, nan, nan}};
    }
    TickEvaluator::Instance into_message{prepared->get(), &demo.skeleton, &states[2 * p + 1], t,
                                         LoopMode::kLoop};
    into_message.local_out = in_place[p].frame.transforms;
    instances.push_back(into_message);
  }
  TickEvaluator evaluator(2);
  evaluator.evaluate(instances);
  for (std::size_t p = 0; p < kPairs; ++p) {
    const FrameFields fields{7, 8, instances[2 * p].time_s, protocol::Space::Local, {}, true};
    SharedFrame& usual = frames.acquire();
    encode_shared_frame({evaluator.local(2 * p), {}, evaluator.floats(2 * p)}, fields, pool, {},
                        usual);
    EXPECT_EQ(evaluator.local(2 * p + 1).data(), in_place[p].frame.transforms.data());
    SharedFrame& sampled_in_place = frames.acquire();
    end_shared_frame(in_place[p], fields, evaluator.floats(2 * p + 1), sampled_in_place);
    EXPECT_EQ(concat(sampled_in_place.head_for(3, 1, heads), sampled_in_place.tail_view()),
              concat(usual.head_for(3, 1, heads), usual.tail_view()))
        << "pair " << p;
    usual.release();
    sampled_in_place.release();
  }
}

TEST(SharedFrame, TheBufferGoesBackWhenTheLastViewIsFreed) {
  BufferPool pool, heads;
  SharedFramePool frames;
  const std::vector<Transform> pose = random_pose(58, 3);
  SharedFrame& frame = frames.acquire();
  encode_shared_frame({pose, {}, {}}, {}, pool, {}, frame);
  EXPECT_EQ(frames.in_use(), 1u);
  std::vector<Message> views;
  for (int i = 0; i < 3; ++i) views.push_back(frame.tail_view());
  frame.release();  // the encoder's reference
  EXPECT_EQ(frames.in_use(), 1u);
  const std::size_t cached = pool.cached_bytes();
  views.pop_back();
  views.pop_back();
  EXPECT_EQ(frames.in_use(), 1u);
  EXPECT_EQ(pool.cached_bytes(), cached);
  views.clear();  // the last view: the frame and its buffer go back
  EXPECT_EQ(frames.in_use(), 0u);
  EXPECT_GT(pool.cached_bytes(), cached);
  // And the next acquire reuses it.
  SharedFrame& again = frames.acquire();
  EXPECT_EQ(&again, &frame);
  again.release();
}

}  // namespace
}  // namespace inbetween::server
