// Schema evolution: code generated from the frozen 1.0 copy (namespace protocol_v1_0) and from
// the live schema read each other's buffers. This is what lets an old client talk to a newer
// server and the reverse.
#include <gtest/gtest.h>

#include <vector>

#include "inbetween/protocol/wire.h"
#include "inbetween/protocol_v1_0/inbetween_generated.h"

namespace inbetween {
namespace {

namespace v1 = protocol_v1_0;
namespace now = protocol;

std::vector<std::uint8_t> message_of(const flatbuffers::FlatBufferBuilder& builder) {
  const auto span = builder.GetBufferSpan();
  return std::vector<std::uint8_t>(span.begin(), span.end());
}

// What a 1.0 client does with a received message.
const v1::Envelope* verify_as_v1(const std::vector<std::uint8_t>& message) {
  flatbuffers::Verifier verifier(message.data(), message.size());
  if (!v1::SizePrefixedEnvelopeBufferHasIdentifier(message.data()) ||
      !v1::VerifySizePrefixedEnvelopeBuffer(verifier)) {
    return nullptr;
  }
  return v1::GetSizePrefixedEnvelope(message.data());
}

TEST(SchemaEvolution, OldClientReadsANewerPongWithStats) {
  flatbuffers::FlatBufferBuilder b;
  now::ServerStatsBuilder stats(b);
  stats.add_ticks(1000);
  stats.add_tick_time_p99_us(250.0f);
  stats.add_frames_dropped(3);
  const auto stats_offset = stats.Finish();
  now::PongBuilder pong(b);
  pong.add_client_time_ns(-17);
  pong.add_clock_ns(123456789012345);
  pong.add_tick(77);
  pong.add_stats(stats_offset);
  now::finish_envelope(b, 5, pong.Finish());
  const std::vector<std::uint8_t> body = message_of(b);

  const v1::Envelope* envelope = verify_as_v1(body);
  ASSERT_NE(envelope, nullptr);
  EXPECT_EQ(envelope->request_id(), 5u);
  ASSERT_EQ(envelope->message_type(), v1::Message::Pong);
  const v1::Pong* old_pong = envelope->message_as_Pong();
  EXPECT_EQ(old_pong->client_time_ns(), -17);
  EXPECT_EQ(old_pong->clock_ns(), 123456789012345);
  EXPECT_EQ(old_pong->tick(), 77u);
}

TEST(SchemaEvolution, NewServerReadsAnOldHelloAndPing) {
  flatbuffers::FlatBufferBuilder b;
  const auto hello = v1::CreateHello(b, 1, 0, b.CreateString("old-client/1.0"));
  const auto envelope = v1::CreateEnvelope(b, 1, v1::Message::Hello, hello.Union());
  v1::FinishSizePrefixedEnvelopeBuffer(b, envelope);
  const std::vector<std::uint8_t> body = message_of(b);

  const Result<const now::Envelope*> verified = now::verify_envelope(body);
  ASSERT_TRUE(verified.ok()) << verified.error().message;
  ASSERT_EQ((*verified)->message_type(), now::Message::Hello);
  const now::Hello* h = (*verified)->message_as_Hello();
  EXPECT_EQ(h->protocol_major(), 1);
  EXPECT_EQ(h->protocol_minor(), 0);
  EXPECT_EQ(h->client_name()->str(), "old-client/1.0");

  // A 1.0 Pong read by the current code: the field 1.1 added is simply absent.
  flatbuffers::FlatBufferBuilder p;
  const auto pong = v1::CreatePong(p, 11, 22, 33);
  v1::FinishSizePrefixedEnvelopeBuffer(p,
                                       v1::CreateEnvelope(p, 2, v1::Message::Pong, pong.Union()));
  const std::vector<std::uint8_t> pong_body = message_of(p);
  const Result<const now::Envelope*> pong_envelope = now::verify_envelope(pong_body);
  ASSERT_TRUE(pong_envelope.ok()) << pong_envelope.error().message;
  const now::Pong* new_pong = (*pong_envelope)->message_as_Pong();
  EXPECT_EQ(new_pong->tick(), 33u);
  EXPECT_EQ(new_pong->stats(), nullptr);
}

TEST(SchemaEvolution, OldClientReadsNewerFramesAndSkeletons) {
  flatbuffers::FlatBufferBuilder b;
  const std::vector<now::Transform> local = {
      now::Transform(now::Vec3(1, 2, 3), now::Quat(0, 0, 0.6f, 0.8f), now::Vec3(1, 1, 2)),
      now::Transform(now::Vec3(-1, 0, 0), now::Quat(0, 0, 0, 1), now::Vec3(1, 1, 1))};
  const auto frame =
      now::CreatePoseFrame(b, 4, 9, 120, 5'000'000'000, 0.75, b.CreateVectorOfStructs(local), 0,
                           b.CreateVector(std::vector<float>{0.25f}));
  now::finish_envelope(b, 0, frame);
  const std::vector<std::uint8_t> body = message_of(b);

  const v1::Envelope* envelope = verify_as_v1(body);
  ASSERT_NE(envelope, nullptr);
  const v1::PoseFrame* f = envelope->message_as_PoseFrame();
  ASSERT_NE(f, nullptr);
  EXPECT_EQ(f->subscription_id(), 4u);
  EXPECT_EQ(f->sequence(), 9u);
  EXPECT_EQ(f->tick(), 120u);
  EXPECT_EQ(f->time_ns(), 5'000'000'000);
  EXPECT_EQ(f->clip_time(), 0.75);
  ASSERT_EQ(f->local()->size(), 2u);
  EXPECT_EQ(f->local()->Get(0)->translation().z(), 3.0f);
  EXPECT_EQ(f->local()->Get(0)->rotation().w(), 0.8f);
  EXPECT_EQ(f->local()->Get(1)->translation().x(), -1.0f);
  EXPECT_EQ(f->floats()->Get(0), 0.25f);
}

TEST(SchemaEvolution, OldClientReadsASubscribedWithAComposition) {
  // 1.4: a composition subscription's Subscribed carries its layers after every older field.
  flatbuffers::FlatBufferBuilder b;
  const auto layer = now::CreateCompositionLayerDirect(b, "Rig/walk", 0.5f,
                                                       now::BlendMode::Additive, 0.25);
  const auto composition =
      now::CreateComposition(b, b.CreateVector(std::vector<flatbuffers::Offset<now::CompositionLayer>>{layer}));
  const auto clip = b.CreateString("Rig/walk");
  now::SubscribedBuilder s(b);
  s.add_subscription_id(7);
  s.add_clip(clip);
  s.add_send_hz(60.0);
  s.add_composition(composition);
  now::finish_envelope(b, 3, s.Finish());
  const std::vector<std::uint8_t> body = message_of(b);

  const v1::Envelope* envelope = verify_as_v1(body);
  ASSERT_NE(envelope, nullptr);
  const v1::Subscribed* old = envelope->message_as_Subscribed();
  ASSERT_NE(old, nullptr);
  EXPECT_EQ(old->subscription_id(), 7u);
  EXPECT_EQ(old->clip()->str(), "Rig/walk");
  EXPECT_EQ(old->send_hz(), 60.0);

  const Result<const now::Envelope*> verified = now::verify_envelope(body);
  ASSERT_TRUE(verified.ok()) << verified.error().message;
  const now::Subscribed* fresh = (*verified)->message_as_Subscribed();
  ASSERT_NE(fresh->composition(), nullptr);
  ASSERT_EQ(fresh->composition()->layers()->size(), 1u);
  const now::CompositionLayer* l = fresh->composition()->layers()->Get(0);
  EXPECT_EQ(l->weight(), 0.5f);
  EXPECT_EQ(l->mode(), now::BlendMode::Additive);
  EXPECT_EQ(l->time_offset(), 0.25);
  EXPECT_EQ(l->rate(), 1.0f);  // the default
  EXPECT_FALSE(l->reference_time().has_value());
}

TEST(SchemaEvolution, AnOldSubscribeHasNoComposition) {
  flatbuffers::FlatBufferBuilder b;
  const auto subscribe = v1::CreateSubscribeDirect(b, "Rig/walk", 2.0f);
  v1::FinishSizePrefixedEnvelopeBuffer(
      b, v1::CreateEnvelope(b, 4, v1::Message::Subscribe, subscribe.Union()));
  const std::vector<std::uint8_t> body = message_of(b);
  const Result<const now::Envelope*> verified = now::verify_envelope(body);
  ASSERT_TRUE(verified.ok()) << verified.error().message;
  const now::Subscribe* s = (*verified)->message_as_Subscribe();
  EXPECT_EQ(s->clip()->str(), "Rig/walk");
  EXPECT_EQ(s->rate(), 2.0f);
  EXPECT_EQ(s->composition(), nullptr);
}

TEST(SchemaEvolution, EveryUnionTagAndEnumValueIsUnchanged) {
  // Appending only: the 1.0 numbering must be a prefix of today's.
  EXPECT_EQ(int(v1::Message::MAX), 14);
  for (int tag = 0; tag <= int(v1::Message::MAX); ++tag) {
    EXPECT_STREQ(v1::EnumNameMessage(static_cast<v1::Message>(tag)),
                 now::EnumNameMessage(static_cast<now::Message>(tag)));
  }
  for (int code = 0; code <= int(v1::ErrorCode::MAX); ++code) {
    EXPECT_STREQ(v1::EnumNameErrorCode(static_cast<v1::ErrorCode>(code)),
                 now::EnumNameErrorCode(static_cast<now::ErrorCode>(code)));
  }
  EXPECT_EQ(sizeof(v1::Transform), sizeof(now::Transform));
  EXPECT_EQ(sizeof(v1::Affine), sizeof(now::Affine));
}

}  // namespace
}  // namespace inbetween
